//! Helpers for the tests that run the real window under Xvfb.

use std::process::{Command, Output};

/// Xvfb's screen for every window test.
const SCREEN: &str = "-screen 0 1280x720x24";

/// Checks that `tool` runs (probed with `arg`): the build found it (see
/// `build.rs`), or these tests would be ignored.
fn have(tool: &str, arg: &str) {
    if let Err(e) = Command::new(tool).arg(arg).output() {
        panic!("{tool} does not run ({e}); the build found it or CI requires it");
    }
}

/// Runs the binary with `args` under `xvfb-run`.
pub fn under_xvfb(args: &[&str]) -> Output {
    have("xvfb-run", "--help");
    Command::new("xvfb-run")
        .args(["-a", "-s", SCREEN])
        .arg(env!("CARGO_BIN_EXE_rutsubo"))
        .args(args)
        .output()
        .expect("xvfb-run runs")
}

/// Runs a bash `script` under `xvfb-run`.
pub fn under_xvfb_script(script: &str) -> Output {
    under_xvfb_screens(SCREEN, script)
}

/// Runs a bash `script` under `xvfb-run` with Xvfb's `screens` (e.g.
/// `-screen 0 1280x720x24 -screen 1 800x600x24`); `$RUTSUBO` is the binary.
pub fn under_xvfb_screens(screens: &str, script: &str) -> Output {
    have("xvfb-run", "--help");
    Command::new("xvfb-run")
        .args(["-a", "-s", screens, "bash", "-c", script])
        .env("RUTSUBO", env!("CARGO_BIN_EXE_rutsubo"))
        .output()
        .expect("xvfb-run runs")
}

/// The `window: key=value ...` report line as numbers.
pub fn report(out: &Output) -> std::collections::HashMap<String, u64> {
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

/// A bash function for a script run under Xvfb: `wait_for PATTERN FILE
/// [COUNT]` returns once FILE holds COUNT (default 1) lines matching
/// PATTERN, or fails after 60 s. The show prints what the tests wait on to
/// stderr when `RUTSUBO_WINDOW_PROBE` is set (`src/run/window/probe.rs`).
pub const WAIT_FOR: &str = r#"wait_for() {
  for i in $(seq 1 600); do
    [ "$(grep -c -- "$1" "$2" 2>/dev/null)" -ge "${3:-1}" ] && return 0; sleep 0.1
  done
  echo "never saw: $1"; return 1
}"#;

/// Runs the show under Xvfb and drives it with xdotool (real X input
/// events): `action` is the xdotool command line that should end it, with
/// `WID` standing for the window; it may wait for what the show prints
/// (`wait_for PATTERN "$err"`, see [`WAIT_FOR`]). The action starts once
/// the window presents frames and has the keyboard.
pub fn quit_by(action: &str) -> Output {
    have("xdotool", "version");
    let script = format!(
        r#"{wait_for}
err=$(mktemp)
RUTSUBO_WINDOW_PROBE=1 {exe} --source demo 2>"$err" & pid=$!
wid=$(xdotool search --sync --name '^Rutsubo' | head -1)
wait_for 'window: presenting' "$err"
xdotool windowfocus --sync "$wid"
wait_for 'window: focused' "$err"
{action}
for i in $(seq 1 200); do kill -0 $pid 2>/dev/null || break; sleep 0.1; done
if kill -0 $pid 2>/dev/null; then echo "still running"; kill -9 $pid; fi
wait $pid; status=$?
cat "$err" >&2; rm -f "$err"
exit $status"#,
        wait_for = WAIT_FOR,
        exe = env!("CARGO_BIN_EXE_rutsubo"),
        action = action.replace("WID", "\"$wid\""),
    );
    under_xvfb_script(&script)
}
