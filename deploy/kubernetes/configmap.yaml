# The cameras file and the config files it names, mounted at /etc/roadwatch in every worker.
apiVersion: v1
kind: ConfigMap
metadata:
  name: roadwatch-cameras
data:
  cameras.toml: |
    # One [[cameras]] table per camera: id (also its Deployment's name), input (stream URL,
    # device or file), config (relative to this file), lines (optional: replace the config's).
    [[cameras]]
    id = "north"
    input = "rtsp://camera-north.example/stream1"
    config = "north.toml"

    [[cameras]]
    id = "south"
    input = "rtsp://camera-south.example/stream1"
    config = "south.toml"
    lines = [{ name = "gate", start = [0.0, 300.0], end = [640.0, 300.0] }]
  north.toml: |
    # `roadwatch config` prints every key with its default.
    [[counting.lines]]
    name = "main"
    start = [0.0, 240.0]
    end = [640.0, 240.0]
  south.toml: |
    # The defaults; its counting lines come from the cameras file.
