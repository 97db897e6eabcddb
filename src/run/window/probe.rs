//! What the window test watches, printed on stderr so that it waits on
//! events instead of a set time. Installed only where the test asks for it
//! ([`PROBE_ENV`]); the window itself knows nothing of the test.

use crate::run::panel::Panel;

/// Set, the window prints to stderr: `window: presenting` after the first
/// frame shown, `window: style NAME shown` when a style first reaches the
/// screen, `window: focused` when it gets the keyboard, where the
/// panel's touch switch and save button are (physical pixels) at each
/// change, `panel: settled ...` once they have stayed put for
/// [`SETTLED_FRAMES`] frames, `panel: pointer at X Y` as the pointer moves,
/// and how many edits the panel has applied.
pub const PROBE_ENV: &str = "RUTSUBO_WINDOW_PROBE";

/// Frames the panel's layout stays the same before the probe calls it
/// settled.
const SETTLED_FRAMES: u32 = 10;

/// The window test's view of a window.
#[derive(Debug, Default)]
pub(super) struct Probe {
    /// The panel's widget places, as last printed, and for how many frames
    /// they have stayed there.
    layout: Option<[(i32, i32); 2]>,
    layout_frames: u32,
    /// The panel's edits last printed.
    edits_shown: u64,
}

impl Probe {
    /// A probe when the test asked for one ([`PROBE_ENV`]).
    pub(super) fn installed() -> Option<Self> {
        std::env::var_os(PROBE_ENV).map(|_| Self::default())
    }

    /// The first frame reached the screen.
    pub(super) fn presenting(&self) {
        eprintln!("window: presenting");
    }

    /// A style reached the screen for the first time.
    pub(super) fn style_shown(&self, name: &str) {
        eprintln!("window: style {name} shown");
    }

    /// The window got the keyboard.
    pub(super) fn focused(&self) {
        eprintln!("window: focused");
    }

    /// The pointer moved to (`x`, `y`) physical pixels.
    pub(super) fn pointer(&self, x: f64, y: f64) {
        eprintln!("panel: pointer at {} {}", x as i32, y as i32);
    }

    /// The panel after its frame: where its widgets are, and its edits.
    pub(super) fn panel(&mut self, panel: &Panel) {
        if !panel.is_open() {
            self.layout = None;
        }
        if let Some([a, b]) = panel.layout() {
            let now = [(a.0 as i32, a.1 as i32), (b.0 as i32, b.1 as i32)];
            let places = format!(
                "touch at {} {} save at {} {}",
                now[0].0, now[0].1, now[1].0, now[1].1
            );
            if self.layout != Some(now) {
                self.layout = Some(now);
                self.layout_frames = 0;
                eprintln!("panel: {places}");
            }
            self.layout_frames += 1;
            if self.layout_frames == SETTLED_FRAMES {
                eprintln!("panel: settled {places}");
            }
        }
        if panel.applied > self.edits_shown {
            self.edits_shown = panel.applied;
            eprintln!("panel: edits {}", panel.applied);
        }
    }
}
