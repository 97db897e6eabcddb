//! Which display the show goes fullscreen on (`--display NAME|INDEX`): by
//! name first, so a choice made by name survives the monitors coming up in
//! another order; by index otherwise. Pure: the window hands in the
//! displays the system lists (`rutsubo list-displays` prints them).

use std::fmt::Write;

/// A display the system offers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Display {
    /// Its place in the system's list (what `--display N` takes).
    pub index: usize,
    /// Its name (what `--display NAME` matches), e.g. `HDMI-1`.
    pub name: String,
    /// Its size in physical pixels.
    pub size: (u32, u32),
    /// Its top-left corner on the desktop, in physical pixels.
    pub position: (i32, i32),
}

impl std::fmt::Display for Display {
    /// `display:1  HDMI-1  1920x1080 at 1920,0`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "display:{}  {}  {}x{} at {},{}",
            self.index, self.name, self.size.0, self.size.1, self.position.0, self.position.1
        )
    }
}

/// What `--display` asked for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DisplayChoice {
    /// The Nth display of the system's list.
    Index(usize),
    /// The display of this name (or, failing that, the first whose name
    /// contains it).
    Name(String),
}

impl DisplayChoice {
    /// `2` is an index, anything else a name.
    pub fn parse(spec: &str) -> Self {
        let spec = spec.trim();
        match spec.parse() {
            Ok(i) => DisplayChoice::Index(i),
            Err(_) => DisplayChoice::Name(spec.to_string()),
        }
    }
}

/// The index in `displays` of the one `choice` names, or why none is.
/// A name matches exactly first, then as a part of a display's name.
pub fn choose(displays: &[Display], choice: &DisplayChoice) -> Result<usize, String> {
    let found = match choice {
        DisplayChoice::Index(i) => (*i < displays.len()).then_some(*i),
        DisplayChoice::Name(name) => displays
            .iter()
            .position(|d| d.name == *name)
            .or_else(|| displays.iter().position(|d| d.name.contains(name.as_str()))),
    };
    found.ok_or_else(|| {
        let asked = match choice {
            DisplayChoice::Index(i) => format!("no display {i}"),
            DisplayChoice::Name(n) => format!("no display named like {n:?}"),
        };
        if displays.is_empty() {
            format!("{asked}: the system lists no display")
        } else {
            let names: Vec<String> = displays
                .iter()
                .map(|d| format!("{} {}", d.index, d.name))
                .collect();
            format!("{asked} (there are: {})", names.join(", "))
        }
    })
}

/// `rutsubo list-displays`'s text: one line a display.
pub fn listing(displays: &[Display]) -> String {
    if displays.is_empty() {
        return "no displays found\n".into();
    }
    let mut out = String::new();
    for d in displays {
        let _ = writeln!(out, "{d}");
    }
    out
}
