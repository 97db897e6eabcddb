//! Regression: a window destroyed from outside (`xdotool windowclose`, a
//! crashed compositor) made winit panic in `Window::inner_size` (an X11
//! `GetGeometry` on a dead drawable, unwrapped inside winit) and took the
//! show down. Rendering panics are now caught, the window is dropped, and the
//! `Destroyed` event ends the show cleanly with code 0.

#[test]
#[cfg_attr(
    rutsubo_no_xdotool,
    ignore = "needs xdotool, xvfb-run and a graphics driver"
)]
fn a_window_destroyed_from_outside_ends_the_show_with_code_0() {
    let out = crate::common::quit_by("xdotool windowclose WID");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && !stdout.contains("still running"),
        "{:?}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let r = crate::common::report(&out);
    assert!(r["frames"] > 0 && r["gpu_errors"] == 0, "{r:?}");
}
