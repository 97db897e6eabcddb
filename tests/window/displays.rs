//! The choice of display: `rutsubo list-displays` under Xvfb with two
//! screens (winit lists the displays of the screen it is started on, one
//! each under Xvfb, so each screen is asked in turn), fullscreen on a
//! display named or numbered, and a name that is not there falling back to
//! the first display with a warning naming the ones there are. The choice
//! among several displays at once, and its surviving a change of order,
//! is tested on lists (`display.rs`'s own tests), as Xvfb gives a screen
//! one display only.

use crate::common::{WAIT_FOR, report, under_xvfb_screens, under_xvfb_script};
use rutsubo::run::display::{Display, DisplayChoice, choose, listing};

// -noreset: the server stays up between the script's clients.
const TWO_SCREENS: &str = "-noreset -screen 0 1280x720x24 -screen 1 800x600x24";

/// `display:N  NAME  WxH at X,Y` lines of `text`, as (name, size, position).
fn parsed(text: &str) -> Vec<(String, String, String)> {
    text.lines()
        .filter(|l| l.starts_with("display:"))
        .map(|l| {
            let parts: Vec<&str> = l.split("  ").collect();
            let (size, at) = parts[2].split_once(" at ").expect("size at position");
            (parts[1].to_string(), size.to_string(), at.to_string())
        })
        .collect()
}

#[test]
#[cfg_attr(rutsubo_no_xvfb, ignore = "needs xvfb-run (Debian: xvfb, xauth)")]
fn list_displays_names_each_screens_display_with_its_size_and_place() {
    let out = under_xvfb_screens(
        TWO_SCREENS,
        r#"base=${DISPLAY%.*}; for s in 0 1; do DISPLAY=$base.$s "$RUTSUBO" list-displays || exit 1; echo ---; done"#,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let screens: Vec<_> = text.split("---").map(parsed).collect();
    assert_eq!(screens[0].len(), 1, "{text}");
    assert_eq!(screens[1].len(), 1, "{text}");
    assert_eq!(
        (screens[0][0].1.as_str(), screens[0][0].2.as_str()),
        ("1280x720", "0,0"),
        "{text}"
    );
    assert_eq!(screens[1][0].1, "800x600", "{text}");
    assert!(!screens[0][0].0.is_empty(), "{text}");
}

#[test]
#[cfg_attr(
    rutsubo_no_xvfb,
    ignore = "needs xvfb-run (Debian: xvfb, xauth) and a graphics driver"
)]
fn fullscreen_goes_on_the_display_named_by_flag_or_config_and_a_missing_one_falls_back_to_the_first()
 {
    // The second screen's display, by the name list-displays gives it.
    let script = r#"base=${DISPLAY%.*}; export DISPLAY=$base.1
        name=$("$RUTSUBO" list-displays | head -1 | awk -F'  ' '{print $2}')
        echo "name=$name"
        "$RUTSUBO" --source demo --fullscreen --display "$name" --frames 30 || exit 1
        "$RUTSUBO" --source demo --fullscreen --display "no such display" --frames 30 || exit 1
        "$RUTSUBO" --source demo --fullscreen --display 0 --frames 30 || exit 1
        "$RUTSUBO" --source demo --set show.fullscreen=true --set "show.display=\"$name\"" --frames 30"#;
    let out = under_xvfb_screens(TWO_SCREENS, script);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}{stderr}");
    assert_eq!(report(&out)["frames"], 30);
    let name = stdout
        .lines()
        .find_map(|l| l.strip_prefix("name="))
        .expect("a name");
    let chosen = format!("rutsubo: fullscreen on display:0  {name}  800x600 at 0,0");
    // By flag twice, by index, and by the config's show.display.
    assert_eq!(stderr.matches(&chosen).count(), 4, "{stderr}");
    assert!(
        stderr.contains(&format!(
            "no display named like \"no such display\" (there are: 0 {name}); fullscreen on the first display"
        )),
        "{stderr}"
    );
    assert_eq!(stdout.matches("window: frames=30 ").count(), 4, "{stdout}");
}

fn display(index: usize, name: &str, x: i32) -> Display {
    Display {
        index,
        name: name.into(),
        size: (1920, 1080),
        position: (x, 0),
    }
}

#[test]
fn a_display_named_is_found_in_any_order_and_an_index_is_a_place() {
    let before = [display(0, "eDP-1", 0), display(1, "HDMI-1", 1920)];
    // The projector came up first after a reboot.
    let after = [display(0, "HDMI-1", 0), display(1, "eDP-1", 1920)];
    let hdmi = DisplayChoice::parse("HDMI-1");
    assert_eq!(choose(&before, &hdmi), Ok(1));
    assert_eq!(choose(&after, &hdmi), Ok(0));
    // A part of a name, when no name is exactly it.
    assert_eq!(choose(&before, &DisplayChoice::parse("HDMI")), Ok(1));
    assert_eq!(choose(&before, &DisplayChoice::parse("1")), Ok(1));
    assert_eq!(DisplayChoice::parse(" 2 "), DisplayChoice::Index(2));
    assert_eq!(
        choose(&before, &DisplayChoice::parse("2")),
        Err("no display 2 (there are: 0 eDP-1, 1 HDMI-1)".into())
    );
    assert_eq!(
        choose(&[], &DisplayChoice::parse("DP-2")),
        Err("no display named like \"DP-2\": the system lists no display".into())
    );
    assert_eq!(
        listing(&before),
        "display:0  eDP-1  1920x1080 at 0,0\ndisplay:1  HDMI-1  1920x1080 at 1920,0\n"
    );
    assert_eq!(listing(&[]), "no displays found\n");
}

/// What the pointer looks like where it is: `cursor WxH visible_pixels=N`,
/// read with XFixes (Debian's python3-xlib, for the system's python).
const READ_CURSOR: &str = r#"/usr/bin/python3 -c '
from Xlib import display
d = display.Display()
d.xfixes_query_version()
c = d.xfixes_get_cursor_image(d.screen().root)
print("cursor %dx%d visible_pixels=%d" % (c.width, c.height, sum(1 for p in c.cursor_image if p >> 24)))
'"#;

#[test]
#[cfg_attr(
    rutsubo_no_xlib,
    ignore = "needs xvfb-run, xdotool, a graphics driver and python3-xlib (Debian)"
)]
fn the_pointer_is_hidden_over_the_fullscreen_show_and_shown_over_a_window() {
    let script = format!(
        r#"{WAIT_FOR}
        for mode in --fullscreen --no-vsync; do
            err=$(mktemp)
            RUTSUBO_WINDOW_PROBE=1 "$RUTSUBO" --source demo $mode --frames 400 > /dev/null 2>"$err" &
            wait_for 'window: presenting' "$err" || exit 1
            xdotool mousemove 300 200; wait_for 'panel: pointer at' "$err" 1 || exit 1
            xdotool mousemove 320 220; wait_for 'panel: pointer at' "$err" 2 || exit 1
            echo "$mode $({READ_CURSOR})"
            wait || exit 1
            rm -f "$err"
        done"#
    );
    let out = under_xvfb_script(&script);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let seen = |mode: &str| -> u64 {
        let line = stdout
            .lines()
            .find(|l| l.starts_with(mode))
            .unwrap_or_else(|| panic!("no cursor line for {mode}: {stdout}"));
        line.rsplit_once("visible_pixels=")
            .and_then(|(_, n)| n.trim().parse().ok())
            .unwrap_or_else(|| panic!("{line}"))
    };
    assert_eq!(
        seen("--fullscreen"),
        0,
        "a visible pointer over the fullscreen show: {stdout}"
    );
    assert!(
        seen("--no-vsync") > 0,
        "no pointer over the window: {stdout}"
    );
}
