//! The tuning panel under a real X server (Xvfb) with real X input
//! (xdotool): T opens it, a click on a switch changes the running show, a
//! click on "save" writes the config file, and the keys of the show still
//! work.

use crate::common::{report, under_xvfb_script};

#[test]
#[cfg_attr(
    rutsubo_no_xdotool,
    ignore = "needs xdotool, xvfb-run and a graphics driver"
)]
fn a_click_on_the_panel_changes_the_show_and_save_writes_the_file() {
    let dir = std::env::temp_dir().join(format!("rutsubo-panel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("show.toml");
    let err = dir.join("stderr.txt");
    let defaults = rutsubo::Config::default();
    std::fs::write(&cfg, defaults.to_toml()).unwrap();
    assert!(defaults.show.touch, "touch is on by default");
    let script = format!(
        r#"RUTSUBO_WINDOW_PROBE=1 {exe} --source demo --config {cfg} 2>{err} & pid=$!
wid=$(xdotool search --sync --name '^Rutsubo' | head -1)
# wait_for PATTERN: until the show has printed it (or 60 s have passed).
wait_for() {{
  for i in $(seq 1 600); do grep -q "$1" {err} && return 0; sleep 0.1; done
  echo "never saw: $1"; return 1
}}
wait_for 'window: presenting'
xdotool windowfocus --sync "$wid"
wait_for 'window: focused'
# T opens the panel (pressed again only if no layout came in 20 s); its
# widgets may still move in its first frames, so their places are read
# once they have stayed put.
for try in 1 2; do
  xdotool key --clearmodifiers t
  for i in $(seq 1 200); do grep -q 'panel: touch at' {err} && break 2; sleep 0.1; done
done
wait_for 'panel: settled'
# click SKIP PATTERN: moves the pointer onto the widget whose x and y come
# after the first SKIP words of the settled layout line, waits until the
# show has seen the pointer there, clicks once and waits for PATTERN.
click() {{
  at=$(grep 'panel: settled' {err} | tail -1 | cut -d' ' -f$(($1 + 1))-$(($1 + 2)))
  xdotool mousemove --window "$wid" $at
  wait_for "panel: pointer at $at\$"
  xdotool click 1
  wait_for "$2"
}}
click 4 'panel: edits'
click 8 'saved to'
xdotool key --clearmodifiers q
for i in $(seq 1 100); do kill -0 $pid 2>/dev/null || break; sleep 0.1; done
if kill -0 $pid 2>/dev/null; then echo "still running"; kill -9 $pid; fi
wait $pid
cat {err} >&2"#,
        exe = env!("CARGO_BIN_EXE_rutsubo"),
        cfg = cfg.display(),
        err = err.display(),
    );
    let out = under_xvfb_script(&script);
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
