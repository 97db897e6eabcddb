//! The real window under a real X server (Xvfb, installed by CI): the show
//! opens, presents frames, survives the window drill (1 x 1, minimised,
//! zero size, lost surface, grown again) and quits with code 0.

use std::process::Command;

/// Runs the binary under `xvfb-run`, or `None` (skipped) where Xvfb is not
/// installed and CI did not ask for a display.
fn under_xvfb(args: &[&str]) -> Option<std::process::Output> {
    let found = Command::new("xvfb-run").arg("--help").output().is_ok();
    if !found {
        assert!(
            std::env::var_os(render::REQUIRE_GPU_ENV).is_none(),
            "{} is set but xvfb-run is not installed",
            render::REQUIRE_GPU_ENV
        );
        eprintln!("skipping: xvfb-run is not installed");
        return None;
    }
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x720x24"])
        .arg(env!("CARGO_BIN_EXE_rutsubo"))
        .args(args)
        .output()
        .expect("xvfb-run runs");
    Some(out)
}

/// The `window: key=value ...` report line as numbers.
fn report(out: &std::process::Output) -> std::collections::HashMap<String, u64> {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("window:"))
        .unwrap_or_else(|| {
            panic!(
                "no report; stdout {stdout}\nstderr {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    line["window:".len()..]
        .split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.parse().expect("a number")))
        .collect()
}

#[test]
fn the_window_survives_the_drill_and_quits_cleanly() {
    let Some(out) = under_xvfb(&["--source", "demo", "--frames", "200", "--drill"]) else {
        return;
    };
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
        stderr.contains("cannot open a window") && stderr.contains("--headless"),
        "{stderr}"
    );
}

/// Runs the show under Xvfb and drives it with xdotool (real X input
/// events): `action` is the xdotool command line that should end it.
fn quit_by(action: &str) -> Option<std::process::Output> {
    let have = Command::new("xdotool").arg("version").output().is_ok();
    if !have {
        assert!(
            std::env::var_os(render::REQUIRE_GPU_ENV).is_none(),
            "{} is set but xdotool is not installed",
            render::REQUIRE_GPU_ENV
        );
        eprintln!("skipping: xdotool is not installed");
        return None;
    }
    let script = format!(
        r#"{exe} --source demo & pid=$!
wid=$(xdotool search --sync --name '^Rutsubo' | head -1)
sleep 1
xdotool windowfocus --sync "$wid"
{action}
for i in $(seq 1 200); do kill -0 $pid 2>/dev/null || break; sleep 0.1; done
if kill -0 $pid 2>/dev/null; then echo "still running"; kill -9 $pid; fi
wait $pid"#,
        exe = env!("CARGO_BIN_EXE_rutsubo"),
        action = action.replace("WID", "\"$wid\""),
    );
    under_xvfb_script(&script)
}

fn under_xvfb_script(script: &str) -> Option<std::process::Output> {
    Command::new("xvfb-run").arg("--help").output().ok()?;
    Some(
        Command::new("xvfb-run")
            .args(["-a", "-s", "-screen 0 1280x720x24", "bash", "-c", script])
            .output()
            .expect("xvfb-run runs"),
    )
}

#[test]
fn q_escape_and_closing_the_window_quit_with_code_0() {
    for action in [
        "xdotool key --clearmodifiers q",
        "xdotool key --clearmodifiers Escape",
        "xdotool windowclose WID",
    ] {
        let Some(out) = quit_by(action) else { return };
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
