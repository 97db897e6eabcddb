//! The quit flag every running loop (window, headless, soak, simulate)
//! checks once a frame: what Ctrl-C sets.

static QUIT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Asks every running loop (window, headless, soak, simulate) to finish its
/// frame and exit cleanly: what Ctrl-C does. A second request, when the first
/// was not heard, exits at once with code 130.
pub fn request_quit() {
    if QUIT.swap(true, std::sync::atomic::Ordering::Relaxed) {
        eprintln!("rutsubo: interrupted twice; exiting now");
        std::process::exit(130);
    }
}

/// Whether [`request_quit`] was called.
pub fn quit_requested() -> bool {
    QUIT.load(std::sync::atomic::Ordering::Relaxed)
}
