//! The tuning panel under a real X server (Xvfb) with real X input
//! (xdotool): T opens it, a click on a switch changes the running show, a
//! click on "save" writes the config file, and the keys of the show still
//! work. Skipped where Xvfb or xdotool is missing, unless CI requires all.

mod common;

use common::{report, under_xvfb_script};

#[test]
fn a_click_on_the_panel_changes_the_show_and_save_writes_the_file() {
    if std::process::Command::new("xdotool")
        .arg("version")
        .output()
        .is_err()
    {
        assert!(
            std::env::var_os(render::REQUIRE_GPU_ENV).is_none(),
            "xdotool is required"
        );
        return eprintln!("skipping: xdotool is not installed");
    }
    let dir = std::env::temp_dir().join(format!("rutsubo-panel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("show.toml");
    let err = dir.join("stderr.txt");
    let defaults = rutsubo::Config::default();
    std::fs::write(&cfg, defaults.to_toml()).unwrap();
    assert!(defaults.show.touch, "touch is on by default");
    let script = format!(
        r#"RUTSUBO_PANEL_LAYOUT=1 {exe} --source demo --config {cfg} 2>{err} & pid=$!
wid=$(xdotool search --sync --name '^Rutsubo' | head -1)
sleep 2
xdotool windowfocus --sync "$wid"
# T opens the panel; a press lost while the window starts is pressed again.
for try in 1 2 3 4; do
  xdotool key --clearmodifiers t
  for i in $(seq 1 30); do grep -q 'panel: touch at' {err} && break 2; sleep 0.1; done
done
# The panel's first frames may still move its widgets (the window prints
# each new layout): read the layout once it has settled, and again before
# each try. A click lost on a slow machine is clicked again, but only once
# no edit has shown within three seconds (a second click would undo it).
# click_until X_FIELD Y_FIELD PATTERN: clicks the widget at fields X_FIELD
# and Y_FIELD of the last layout line until PATTERN shows.
click_until() {{
  for try in 1 2 3; do
    at=$(grep 'panel: touch at' {err} | tail -1 | awk -v a="$1" -v b="$2" '{{print $a, $b}}')
    xdotool mousemove --window "$wid" $at
    sleep 0.2
    xdotool click 1
    for i in $(seq 1 30); do grep -q "$3" {err} && return; sleep 0.1; done
  done
}}
sleep 0.5
click_until 4 5 'panel: edits'
click_until 8 9 'saved to'
xdotool key --clearmodifiers q
for i in $(seq 1 100); do kill -0 $pid 2>/dev/null || break; sleep 0.1; done
if kill -0 $pid 2>/dev/null; then echo "still running"; kill -9 $pid; fi
wait $pid
cat {err} >&2"#,
        exe = env!("CARGO_BIN_EXE_rutsubo"),
        cfg = cfg.display(),
        err = err.display(),
    );
    let Some(out) = under_xvfb_script(&script) else {
        return;
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && !stdout.contains("still running"),
        "{stdout}\n{stderr}"
    );
    assert!(
        stderr.contains("panel: touch at"),
        "the panel never opened: {stderr}"
    );
    let r = report(&out);
    assert!(
        r["panel_edits"] >= 1,
        "the click changed nothing: {r:?}\n{stderr}"
    );
    let saved: rutsubo::Config = toml::from_str(&std::fs::read_to_string(&cfg).unwrap()).unwrap();
    assert!(
        !saved.show.touch,
        "the saved file still has touch on\n{stderr}"
    );
    assert!(stderr.contains("saved to"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}
