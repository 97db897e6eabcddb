//! The window drill (`--drill`): what an exhibition window lives through,
//! acted out on the window itself.

use super::Target;

/// The window drill, one step per frame number: what an exhibition window
/// lives through (a technician shrinking or minimising it, a display that
/// goes away), each followed by frames that must reach the screen again.
pub(super) fn drill_step(t: &mut Target, frame: u64) {
    let window = &t.window.window;
    let size = |w, h| {
        let _ = window.request_inner_size(winit::dpi::PhysicalSize::new(w, h));
    };
    match frame {
        20 => size(1, 1),
        40 => window.set_minimized(true),
        60 => window.set_minimized(false),
        // What a zero-sized window reports, then a surface that was lost.
        80 => t.window.resize(&t.gpu, 0, 0),
        90 => t.window.reconfigure(&t.gpu),
        100 => size(640, 360),
        120 => size(1280, 720),
        _ => {}
    }
}
