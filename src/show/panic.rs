//! Caught panics: their text, for the log line that reports them (the
//! capture link, the frame guard and the window each catch their own).

/// The text of a caught panic.
pub fn message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}
