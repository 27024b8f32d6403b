//! ROADWATCH_FFMPEG pointing to a missing program: an .avi gives FfmpegMissing naming the file and
//! saying how to install ffmpeg. Alone in its test binary because it sets an environment variable.

use roadwatch_io::source::{DecodeError, ENV_FFMPEG, open_source};

#[test]
fn avi_without_ffmpeg_is_ffmpeg_missing() {
    // SAFETY: the only test in this binary, so no other thread reads the environment meanwhile.
    #[allow(unsafe_code)]
    unsafe {
        std::env::set_var(ENV_FFMPEG, "/nonexistent/bin/ffmpeg-roadwatch-test");
    }
    let dir = tempfile::tempdir().unwrap();
    let avi = dir.path().join("clip.avi");
    std::fs::write(&avi, b"RIFF....AVI ").unwrap();
    let path = avi.to_string_lossy().into_owned();
    match open_source(&path) {
        Err(e @ DecodeError::FfmpegMissing { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains(&path), "{msg}");
            assert!(msg.contains("ffmpeg-roadwatch-test"), "{msg}");
            assert!(msg.contains("apt-get install ffmpeg"), "{msg}");
            assert!(!e.is_recoverable());
        }
        other => panic!(
            "expected FfmpegMissing, got {:?}",
            other.map(|s| s.info().clone())
        ),
    }
}
