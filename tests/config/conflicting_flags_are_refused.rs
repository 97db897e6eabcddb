//! Flags that cannot go together are refused with a message naming both,
//! instead of one silently winning (`--list-cameras` over `simulate`,
//! `--headless` ignoring `--fullscreen` and `--panel`).

use crate::run_binary as rutsubo;

#[test]
fn window_flags_with_headless_are_refused_by_name() {
    for flag in ["--fullscreen", "--panel", "--no-vsync"] {
        let (code, err) = rutsubo(&["--source", "demo", "--headless", "--out", "/tmp/x", flag]);
        assert_eq!(code, Some(2), "{flag}: {err}");
        assert!(
            err.contains("--headless") && err.contains(flag) && err.contains("cannot be used with"),
            "{flag}: {err}"
        );
    }
}

#[test]
fn list_cameras_goes_alone() {
    for args in [
        &["--list-cameras", "--headless", "--out", "/tmp/x"][..],
        &["--list-cameras", "simulate", "--out", "/tmp/x"][..],
        &["--print-config", "soak"][..],
        &["--list-cameras", "--print-config"][..],
    ] {
        let (code, err) = rutsubo(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(args[0]), "{args:?}: {err}");
    }
}

#[test]
fn print_config_with_a_run_is_refused() {
    let (code, err) = rutsubo(&["--print-config", "--headless", "--out", "/tmp/x"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--print-config") && err.contains("--headless"),
        "{err}"
    );
}
