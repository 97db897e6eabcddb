//! The real window under a real X server (Xvfb, installed by CI): the show
//! opens, presents frames, survives the window drill (1 x 1, minimised,
//! zero size, lost surface, grown again), quits with code 0 on Q, Escape
//! and after `--frames`, switches its style on V, and without a display
//! says to use `rutsubo render`.

use crate::common::{quit_by, report, under_xvfb};
use std::process::Command;

#[test]
#[cfg_attr(
    rutsubo_no_xvfb,
    ignore = "needs xvfb-run (Debian: xvfb, xauth) and a graphics driver"
)]
fn the_window_survives_the_drill_and_quits_cleanly() {
    let out = under_xvfb(&["--source", "demo", "--frames", "200", "--drill"]);
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let r = report(&out);
    assert_eq!(r["frames"], 200);
    // Frames go on being stepped while nothing can be shown; after the last
    // drill step (frame 120) every frame must reach the screen again.
    assert_eq!(r["last_presented"], 200, "{r:?}");
    assert!(r["presented"] >= 80, "{r:?}");
    assert_eq!(r["gpu_errors"], 0, "{r:?}");
    // The show ran: the demo's first visitor arrives within 200 frames.
    assert!(r["spawns"] >= 1 && r["particles"] > 0, "{r:?}");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("source: built-in demo"),
        "the source is named"
    );
}

#[test]
fn without_a_display_the_message_suggests_headless() {
    let out = Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .args(["--source", "demo", "--frames", "10"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .output()
        .expect("the binary runs");
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("cannot open a window") && stderr.contains("rutsubo render"),
        "{stderr}"
    );
}

#[test]
#[cfg_attr(
    rutsubo_no_xdotool,
    ignore = "needs xdotool, xvfb-run and a graphics driver"
)]
fn q_and_escape_quit_with_code_0() {
    for action in [
        "xdotool key --clearmodifiers q",
        "xdotool key --clearmodifiers Escape",
    ] {
        let out = quit_by(action);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && !stdout.contains("still running"),
            "{action}: {:?}\n{stdout}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        let r = report(&out);
        assert!(r["frames"] > 0 && r["gpu_errors"] == 0, "{action}: {r:?}");
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_xdotool,
    ignore = "needs xdotool, xvfb-run and a graphics driver"
)]
fn v_switches_the_style_in_the_running_window() {
    let out = quit_by(
        "xdotool key --clearmodifiers v; wait_for 'window: style hexagons shown' \"$err\"; \
         xdotool key --clearmodifiers v; wait_for 'window: style liquid shown' \"$err\"; \
         xdotool key --clearmodifiers q",
    );
    let r = report(&out);
    assert!(out.status.success(), "{:?}: {r:?}", out.status);
    // All three styles reached the screen, without a graphics error.
    assert_eq!(r["styles"], 3, "{r:?}");
    assert_eq!(r["gpu_errors"], 0, "{r:?}");
}
