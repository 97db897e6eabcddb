//! Camera choice on the command line: `--source camera[:N|:NAME]`,
//! `--camera-size`, `--camera-fps`, `list-cameras`, in the default build
//! (which has the camera). No camera here: the parsing, the refusals, the
//! listing and the fallback to the demo are what is checked.

use rutsubo::io::source::CameraRequest;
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

#[test]
fn listing_cameras_works_in_the_default_build() {
    let out = Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .arg("list-cameras")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}{err}");
    // This machine has no camera; one with cameras lists each by index.
    assert!(
        text.starts_with("no cameras found (") || text.starts_with("camera:"),
        "{text}"
    );
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_camera_that_is_not_there_says_which_and_the_show_runs_the_demo() {
    let dir = std::env::temp_dir().join(format!("rutsubo-nocam-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .args(["render", "--source", "camera:99", "--frames", "1", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("camera 99 unavailable") && err.contains("running on the built-in demo"),
        "{err}"
    );
    assert!(err.contains("source: built-in demo"), "{err}");
}
