//! Helpers for the tests that run the real window under Xvfb.

#![allow(dead_code)]

use std::process::Command;

/// Runs the binary under `xvfb-run`, or `None` (skipped) where Xvfb is not
/// installed and CI did not ask for a display.
pub fn under_xvfb(args: &[&str]) -> Option<std::process::Output> {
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
pub fn report(out: &std::process::Output) -> std::collections::HashMap<String, u64> {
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

/// Runs the show under Xvfb and drives it with xdotool (real X input
/// events): `action` is the xdotool command line that should end it.
pub fn quit_by(action: &str) -> Option<std::process::Output> {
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

pub fn under_xvfb_script(script: &str) -> Option<std::process::Output> {
    if Command::new("xvfb-run").arg("--help").output().is_err() {
        assert!(
            std::env::var_os(render::REQUIRE_GPU_ENV).is_none(),
            "{} is set but xvfb-run is not installed",
            render::REQUIRE_GPU_ENV
        );
        eprintln!("skipping: xvfb-run is not installed");
        return None;
    }
    Some(
        Command::new("xvfb-run")
            .args(["-a", "-s", "-screen 0 1280x720x24", "bash", "-c", script])
            .output()
            .expect("xvfb-run runs"),
    )
}
