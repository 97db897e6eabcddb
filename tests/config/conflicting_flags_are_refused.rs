//! Each mode is a subcommand, and flags that do not go with it are refused
//! with a message naming them, instead of one silently winning or being
//! ignored (the window's `--fullscreen` with a headless render, a listing
//! with a run).

use crate::run_binary as rutsubo;

#[test]
fn window_flags_with_a_headless_mode_are_refused_by_name() {
    for flag in ["--fullscreen", "--panel", "--no-vsync"] {
        // Before the subcommand: the exhibition's flag with another mode.
        let (code, err) = rutsubo(&[flag, "render", "--source", "demo", "--out", "/tmp/x"]);
        assert_eq!(code, Some(2), "{flag}: {err}");
        assert!(
            err.contains(flag) && err.contains("'render'"),
            "{flag}: {err}"
        );
        // After it: not a flag of `render` at all.
        let (code, err) = rutsubo(&["render", "--source", "demo", "--out", "/tmp/x", flag]);
        assert_eq!(code, Some(2), "{flag}: {err}");
        assert!(err.contains(flag), "{flag}: {err}");
    }
}

#[test]
fn a_replay_written_to_files_takes_no_window_flags() {
    let (code, err) = rutsubo(&["replay", "/tmp/rec", "--out", "/tmp/x", "--fullscreen"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--out")
            && err.contains("--fullscreen")
            && err.contains("cannot be used with"),
        "{err}"
    );
}

#[test]
fn listing_and_printing_take_no_run_flags() {
    for args in [
        &["list-cameras", "--out", "/tmp/x"][..],
        &["list-cameras", "--source", "demo"][..],
        &["print-config", "--frames", "3"][..],
        &["--source", "demo", "print-config"][..],
    ] {
        let (code, err) = rutsubo(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(
            err.contains(args[1]) || err.contains(args[0]),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn the_flags_that_became_subcommands_say_what_to_type() {
    for (flag, instead) in [
        ("--headless", "rutsubo render"),
        ("--replay", "rutsubo replay"),
        ("--list-cameras", "rutsubo list-cameras"),
        ("--print-config", "rutsubo print-config"),
    ] {
        let (code, err) = rutsubo(&["--source", "demo", flag]);
        assert_eq!(code, Some(2), "{flag}: {err}");
        assert!(err.contains(flag) && err.contains(instead), "{flag}: {err}");
    }
}

#[test]
fn the_config_goes_before_or_after_a_subcommand() {
    let (code, out) = rutsubo(&["--set", "show.particle_cap=1234", "print-config"]);
    assert_eq!(code, Some(0), "{out}");
    let (code, out) = rutsubo(&["print-config", "--set", "show.particle_cap=1234"]);
    assert_eq!(code, Some(0), "{out}");
}
