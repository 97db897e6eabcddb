//! Camera choice on the command line: `--source camera[:N|:NAME]`,
//! `--camera-size`, `--camera-fps`, `list-cameras`. No camera here: the
//! parsing, the refusals and the fallback to the demo are what is checked.

use rutsubo::CameraRequest;
use std::process::Command;

#[test]
fn camera_sources_parse_by_index_or_name_and_bad_ones_are_named() {
    let r = CameraRequest::parse("camera", (1280, 720), 30).unwrap();
    assert_eq!(
        (r.index, r.name.as_deref(), r.size, r.fps),
        (0, None, (1280, 720), 30)
    );
    assert_eq!(
        CameraRequest::parse("camera:2", (640, 480), 30)
            .unwrap()
            .index,
        2
    );
    let named = CameraRequest::parse("camera:HD Pro Webcam C920", (640, 480), 30).unwrap();
    assert_eq!(named.name.as_deref(), Some("HD Pro Webcam C920"));
    for bad in ["camera:", "cameraman"] {
        let e = CameraRequest::parse(bad, (640, 480), 30)
            .unwrap_err()
            .to_string();
        assert!(e.contains(bad) && e.contains("camera:NAME"), "{e}");
    }
    let e = CameraRequest::parse("camera", (0, 480), 30)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--camera-size 0x480"), "{e}");
    let e = CameraRequest::parse("camera", (640, 480), 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("--camera-fps 0"), "{e}");
}

#[test]
fn the_command_line_refuses_bad_camera_formats_before_starting() {
    let exe = env!("CARGO_BIN_EXE_rutsubo");
    let out = Command::new(exe)
        .args([
            "render",
            "--source",
            "camera",
            "--camera-size",
            "wide",
            "--out",
            "/nonexistent",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--camera-size wide"), "{err}");
}

#[cfg(not(feature = "camera"))]
#[test]
fn listing_cameras_in_a_build_without_them_says_so() {
    let out = Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .arg("list-cameras")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--features camera"), "{err}");
}
