#!/usr/bin/python3
"""A local RTSP server for roadwatch's live tests (crates/roadwatch-cli/tests/live.rs).

Usage: rtsp_server.py CLIP.mkv PORT

Serves the MJPEG Matroska CLIP at rtsp://127.0.0.1:PORT/cam with GStreamer's RTSP server
(Debian: python3-gi gir1.2-gst-rtsp-server-1.0 gstreamer1.0-plugins-good), one RTP/JPEG stream
paced by the clip's timestamps (`identity sync=true`). The JPEG bytes go out as they are in the
clip, so a client decodes the same pixels as from the file. Prints `listening` once it accepts
connections, and runs until killed.
"""
import sys

import gi

gi.require_version("Gst", "1.0")
gi.require_version("GstRtspServer", "1.0")
from gi.repository import GLib, Gst, GstRtspServer  # noqa: E402


def main():
    clip, port = sys.argv[1], sys.argv[2]
    Gst.init(None)
    server = GstRtspServer.RTSPServer()
    server.set_address("127.0.0.1")
    server.set_service(port)
    factory = GstRtspServer.RTSPMediaFactory()
    factory.set_launch(
        f'( filesrc location="{clip}" ! matroskademux ! identity sync=true '
        "! rtpjpegpay name=pay0 pt=26 )"
    )
    factory.set_shared(True)
    server.get_mount_points().add_factory("/cam", factory)
    if server.attach(None) == 0:
        sys.exit(f"rtsp_server.py: cannot listen on 127.0.0.1:{port}")
    print("listening", flush=True)
    GLib.MainLoop().run()


main()
