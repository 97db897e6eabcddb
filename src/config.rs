//! The effective configuration: every parameter of every crate, loaded from
//! TOML, overridden by `--set section.key=value`, and validated before
//! anything starts. Errors name the key and what it may be. The show's own
//! parameters (`ShowParams`, `Mode`, `SpawnPolicy`) live here too, so the
//! app's modules depend one way: runners -> frame -> config.

use serde::{Deserialize, Serialize};
use sph_core::ParamError;
use sph_core::params::check;
use std::path::Path;

/// What spawned bodies are made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Every body is water (the paper's demo 1).
    Water,
    /// Every body is jelly (demo 2).
    #[default]
    Jelly,
    /// Bodies alternate between water and jelly.
    Mixed,
}

/// When bodies are spawned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SpawnPolicy {
    /// Every `spawn_interval` seconds while someone is present.
    #[default]
    Interval,
    /// When someone arrives (the scene goes from empty to present).
    Arrival,
    /// Only on the spawn key.
    Key,
}

/// Most simulation threads `show.threads` takes.
const MAX_THREADS: usize = 256;

/// Parameters of the show.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShowParams {
    /// Material of new bodies.
    pub mode: Mode,
    /// When to spawn.
    pub spawn: SpawnPolicy,
    /// Seconds between spawns with the interval policy.
    pub spawn_interval: f32,
    /// Top of a spawned body below the tank's top [m].
    pub spawn_margin: f32,
    /// Clear the tank when the frame rate stays below this [fps] (the paper: 10).
    pub reset_fps: f32,
    /// ... for this long [s].
    pub reset_after: f32,
    /// Most particles in the tank: a spawn that would exceed it clears first.
    pub particle_cap: usize,
    /// Simulated time per frame [s].
    pub frame_dt: f32,
    /// Capture frames no newer than this are kept; after this long without a
    /// good frame the show falls back to the demo source [s].
    pub source_timeout: f32,
    /// Drawn hexagon radius in particle spacings.
    pub particle_radius: f32,
    /// The visitor's live shadow pushes the water (settings in `[touch]`).
    pub touch: bool,
    /// Threads the simulation runs on, a pool of its own beside capture's
    /// (0: one a core, or `RAYON_NUM_THREADS` where set).
    pub threads: usize,
    /// The display the window goes fullscreen on (`--fullscreen`): its name
    /// as `rutsubo list-displays` prints it (found again when the displays
    /// come up in another order) or its index; empty: the first.
    /// `--display` overrides it.
    pub display: String,
    /// Open fullscreen (on `display`) without `--fullscreen`: what a venue's
    /// config sets.
    pub fullscreen: bool,
}

impl Default for ShowParams {
    fn default() -> Self {
        Self {
            mode: Mode::Jelly,
            spawn: SpawnPolicy::Interval,
            spawn_interval: 4.0,
            spawn_margin: 0.05,
            reset_fps: 10.0,
            reset_after: 2.0,
            particle_cap: 40_000,
            frame_dt: 1.0 / 60.0,
            source_timeout: 5.0,
            particle_radius: 0.62,
            touch: true,
            threads: 0,
            display: String::new(),
            fullscreen: false,
        }
    }
}

impl ShowParams {
    /// Checks every value; the first bad one is named with its full key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive = "must be positive";
        check(
            "show.spawn_interval",
            self.spawn_interval,
            self.spawn_interval > 0.0,
            positive,
        )?;
        check(
            "show.frame_dt",
            self.frame_dt,
            self.frame_dt > 0.0 && self.frame_dt <= 0.1,
            "must lie in (0, 0.1] seconds",
        )?;
        check(
            "show.reset_after",
            self.reset_after,
            self.reset_after > 0.0,
            positive,
        )?;
        check(
            "show.source_timeout",
            self.source_timeout,
            self.source_timeout > 0.0,
            positive,
        )?;
        check(
            "show.particle_radius",
            self.particle_radius,
            self.particle_radius > 0.0,
            positive,
        )?;
        check(
            "show.reset_fps",
            self.reset_fps,
            self.reset_fps >= 0.0,
            "must be zero (off) or positive",
        )?;
        check(
            "show.spawn_margin",
            self.spawn_margin,
            self.spawn_margin >= 0.0,
            "must be zero or positive",
        )?;
        if !(1..=2_000_000).contains(&self.particle_cap) {
            return Err(ParamError {
                key: "show.particle_cap",
                value: self.particle_cap.to_string(),
                reason: "must lie in 1..=2000000",
            });
        }
        if self.threads > MAX_THREADS {
            return Err(ParamError {
                key: "show.threads",
                value: self.threads.to_string(),
                reason: "must lie in 0..=256 (0: one a core)",
            });
        }
        Ok(())
    }
}

/// How the live shadow is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ShadowStyle {
    /// Not drawn.
    Off,
    /// Filled, faintly (`touch.shadow_opacity` over the background).
    #[default]
    Faint,
    /// Its outline only.
    Outline,
}

/// The live shadow as a moving solid in the tank (`show.touch` turns it on).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TouchParams {
    /// How much of the shadow's own speed the water takes (0: a still
    /// wall that only displaces, 1: the shadow's speed).
    pub strength: f32,
    /// How far up the shadow stands: the camera frame's bottom row this
    /// high above the tank floor [m] (0: the visitor stands on the floor of
    /// the tank, so the water reaches their knees, waist or chest as the
    /// tank fills).
    pub base: f32,
    /// Time constant of the shadow's velocity estimate [s] (0: none).
    pub smoothing: f32,
    /// Fastest the shadow is taken to move [m/s]; a visitor who appears or
    /// jumps across the frame moves no faster than this.
    pub max_speed: f32,
    /// How the shadow is drawn.
    pub shadow: ShadowStyle,
    /// Opacity of the drawn shadow over the background, 0..1.
    pub shadow_opacity: f32,
    /// Colour of the drawn shadow, RGB 0..1.
    pub shadow_color: [f32; 3],
}

impl Default for TouchParams {
    fn default() -> Self {
        Self {
            strength: 1.0,
            base: 0.0,
            smoothing: 0.08,
            max_speed: 4.0,
            shadow: ShadowStyle::Faint,
            shadow_opacity: 0.22,
            shadow_color: [0.75, 0.8, 0.95],
        }
    }
}

impl TouchParams {
    /// Checks every value; the first bad one is named with its full key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let within = |v: f32, lo: f32, hi: f32| (lo..=hi).contains(&v);
        check(
            "touch.strength",
            self.strength,
            within(self.strength, 0.0, 4.0),
            "must lie in 0..=4",
        )?;
        check(
            "touch.base",
            self.base,
            within(self.base, -10.0, 10.0),
            "must lie in -10..=10 m",
        )?;
        check(
            "touch.smoothing",
            self.smoothing,
            within(self.smoothing, 0.0, 5.0),
            "must lie in 0..=5 s",
        )?;
        check(
            "touch.max_speed",
            self.max_speed,
            within(self.max_speed, 0.0, 50.0),
            "must lie in 0..=50 m/s",
        )?;
        check(
            "touch.shadow_opacity",
            self.shadow_opacity,
            within(self.shadow_opacity, 0.0, 1.0),
            "must lie in 0..=1",
        )?;
        for c in self.shadow_color {
            check(
                "touch.shadow_color",
                c,
                within(c, 0.0, 1.0),
                "each channel must lie in 0..=1",
            )?;
        }
        Ok(())
    }
}

/// Everything the app can be told.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// SPH solver.
    pub sph: sph_core::Params,
    /// Jelly springs.
    pub springs: springs::SpringParams,
    /// Pixelizer and segmentation.
    pub capture: capture::PixelizeParams,
    /// Colours of the picture.
    pub view: render::ViewStyle,
    /// The show: modes, spawning, reset, cap.
    pub show: ShowParams,
    /// The live shadow touching the water.
    pub touch: TouchParams,
    /// `rutsubo simulate` scenarios.
    pub scenario: sph_core::Scenario,
}

/// Checks the view's numbers (its colours are clamped when drawn; its
/// style is one of the names or the file is refused as it is read).
fn validate_view(view: &render::ViewStyle) -> Result<(), ParamError> {
    check(
        "view.outline_width",
        view.outline_width,
        view.outline_width >= 0.0,
        "must be zero (none) or positive",
    )?;
    check(
        "view.highlight",
        view.highlight,
        (0.0..=1.0).contains(&view.highlight),
        "must lie in 0..=1",
    )
}

/// A configuration problem, with where it came from.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

impl Config {
    /// Reads `path` (when given), applies `sets`, validates.
    pub fn load(path: Option<&Path>, sets: &[String]) -> Result<Self, ConfigError> {
        let mut value = match path {
            Some(p) => {
                let named = |e: ConfigError| ConfigError(format!("{}: {e}", p.display()));
                let text = std::fs::read_to_string(p)
                    .map_err(|e| ConfigError(format!("{}: {e}", p.display())))?;
                // The file's own values, named with the file (a bad --set
                // below is named with --set).
                let config = Self::from_file_text(&text).map_err(named)?;
                toml::Table::try_from(config).map_err(|e| ConfigError(e.to_string()))?
            }
            None => {
                toml::Table::try_from(Config::default()).map_err(|e| ConfigError(e.to_string()))?
            }
        };
        for set in sets {
            apply_set(&mut value, set)?;
        }
        let config: Config = value
            .try_into()
            .map_err(|e| ConfigError(format!("--set: {e}")))?;
        config.validate()?;
        Ok(config)
    }

    /// A config file's text as [`Self::load`] takes it, without `--set`:
    /// parsed, refused with a hint if it names a key that moved, validated.
    pub fn from_file_text(text: &str) -> Result<Self, ConfigError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| ConfigError(e.to_string()))?;
        if let Some(key) = first_moved_key(&table) {
            return Err(ConfigError(format!("unknown key `{key}`{}", moved(key))));
        }
        let config: Config = table
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError(e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.sph
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.springs
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.capture
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.show
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.touch
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.scenario
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        validate_view(&self.view).map_err(|e| ConfigError(e.to_string()))?;
        Ok(())
    }

    /// This configuration with one `key=value` applied as `--set` applies
    /// it, and validated (the OSC `/rutsubo/set` and the panel use it).
    pub fn with_set(&self, set: &str) -> Result<Config, ConfigError> {
        let mut value = toml::Table::try_from(self).map_err(|e| ConfigError(e.to_string()))?;
        apply_set(&mut value, set)?;
        let config: Config = value
            .try_into()
            .map_err(|e| ConfigError(format!("{set}: {e}")))?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print config: {e}"))
    }
}

/// Where one configuration differs from another: each differing key,
/// dotted (`sph.flip.flip_ratio`), with its value in the second. Values
/// compare bit for bit (0.0 and -0.0 differ); a table whose keys differ (an
/// enum that changed its kind, as `springs.stiffness`) is one entry, the
/// whole table. What the journal keeps of a new configuration, and what the
/// panel saves.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ConfigChanges(toml::Table);

impl ConfigChanges {
    /// The keys where `new` differs from `old`, with `new`'s values.
    pub fn between(old: &Config, new: &Config) -> Result<Self, ConfigError> {
        let table = |c: &Config| toml::Table::try_from(c).map_err(|e| ConfigError(e.to_string()));
        let mut out = toml::Table::new();
        differences("", &table(old)?, &table(new)?, &mut out);
        Ok(Self(out))
    }

    /// Whether nothing differs.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The differing keys, dotted, in order, with their new values.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &toml::Value)> {
        self.0.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Adds the keys of `other` not here yet (the value here, the earlier
    /// one, stays).
    pub fn extend_missing(&mut self, other: &ConfigChanges) {
        for (key, value) in &other.0 {
            if !self.0.contains_key(key) {
                self.0.insert(key.clone(), value.clone());
            }
        }
    }

    /// `base` with these keys set to their values.
    pub fn applied_to(&self, base: &Config) -> Result<Config, ConfigError> {
        let mut table = toml::Table::try_from(base).map_err(|e| ConfigError(e.to_string()))?;
        for (key, value) in &self.0 {
            let (node, last) = parent_of(&mut table, key)
                .map_err(|part| ConfigError(format!("{key}: unknown section `{part}`")))?;
            node.insert(last.to_string(), value.clone());
        }
        table
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError(e.to_string()))
    }

    /// As TOML: one quoted dotted key a line (tables as tables), every
    /// number exact.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.0).unwrap_or_default()
    }

    /// Reads what [`Self::to_toml`] wrote.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text)
            .map(Self)
            .map_err(|e| ConfigError(e.to_string()))
    }
}

/// Adds to `out` the keys under `prefix` where `new` differs from `old`.
fn differences(prefix: &str, old: &toml::Table, new: &toml::Table, out: &mut toml::Table) {
    for (key, value) in new {
        let dotted = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match (old.get(key), value) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b))
                if a.len() == b.len() && a.keys().all(|k| b.contains_key(k)) =>
            {
                differences(&dotted, a, b, out);
            }
            (Some(a), b) if same(a, b) => {}
            _ => {
                out.insert(dotted, value.clone());
            }
        }
    }
}

/// Equal, floats bit for bit.
fn same(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value as V;
    match (a, b) {
        (V::Float(x), V::Float(y)) => x.to_bits() == y.to_bits(),
        (V::Array(x), V::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
        }
        (V::Table(x), V::Table(y)) => {
            x.len() == y.len() && x.iter().all(|(k, a)| y.get(k).is_some_and(|b| same(a, b)))
        }
        _ => a == b,
    }
}

/// `new` in the shape of `old`: integers become floats where floats are
/// expected (also inside arrays, as for vectors); any other change of kind is
/// refused with what was expected.
fn same_kind(old: &toml::Value, new: toml::Value) -> Result<toml::Value, &'static str> {
    use toml::Value as V;
    match (old, new) {
        (V::Float(_), V::Integer(i)) => Ok(V::Float(i as f64)),
        (V::Float(_), v @ V::Float(_)) => Ok(v),
        (V::Float(_), _) => Err("a number"),
        (V::Integer(_), v @ V::Integer(_)) => Ok(v),
        (V::Integer(_), _) => Err("a whole number"),
        (V::Boolean(_), v @ V::Boolean(_)) => Ok(v),
        (V::Boolean(_), _) => Err("true or false"),
        (V::String(_), v @ V::String(_)) => Ok(v),
        (V::String(_), _) => Err("a name"),
        (V::Array(old), V::Array(new)) => {
            if new.len() != old.len() {
                return Err("an array of the same length");
            }
            old.iter()
                .zip(new)
                .map(|(o, n)| same_kind(o, n))
                .collect::<Result<Vec<_>, _>>()
                .map(V::Array)
        }
        (V::Array(_), _) => Err("an array"),
        (V::Table(_), _) => Err("a key inside this section"),
        (_, v) => Ok(v),
    }
}

/// Keys of an earlier version that live elsewhere now (the solver seam
/// split `[sph]`; each method's own parameters are in its section), and
/// where.
const MOVED_KEYS: [(&str, &str); 7] = [
    ("sph.pressure_stiffness", "sph.wcsph.pressure_stiffness"),
    (
        "sph.clamp_negative_pressure",
        "sph.wcsph.clamp_negative_pressure",
    ),
    ("sph.pressure_form", "sph.wcsph.pressure_form"),
    ("sph.wall_compensation", "sph.wcsph.wall_compensation"),
    ("sph.viscosity", "sph.wcsph.viscosity"),
    ("sph.jelly_density", "sph.flip.jelly_density"),
    (
        "sph.time_stepping.cfl",
        "sph.wcsph.cfl (sound) or sph.flip.cfl (flow)",
    ),
];

/// Where a key of an earlier version lives now, as a hint after "unknown
/// key".
fn moved(key: &str) -> String {
    MOVED_KEYS
        .iter()
        .find(|(old, _)| *old == key)
        .map_or_else(String::new, |(_, now)| format!(" (moved to {now})"))
}

/// The first key of [`MOVED_KEYS`] that `table` (a config file) sets.
fn first_moved_key(table: &toml::Table) -> Option<&'static str> {
    MOVED_KEYS.into_iter().map(|(key, _)| key).find(|key| {
        let mut parts = key.split('.');
        let mut at = table.get(parts.next().unwrap_or_default());
        for part in parts {
            at = at.and_then(|v| v.as_table()).and_then(|t| t.get(part));
        }
        at.is_some()
    })
}

/// Applies one `a.b.c=value` to the table. The value is read as TOML (a
/// number, a boolean, an array, a quoted string) or else as a bare string.
fn apply_set(table: &mut toml::Table, set: &str) -> Result<(), ConfigError> {
    let (key, raw) = set
        .split_once('=')
        .ok_or_else(|| ConfigError(format!("--set {set:?}: expected key=value")))?;
    let key = key.trim();
    if key.split('.').any(str::is_empty) {
        return Err(ConfigError(format!(
            "--set {set:?}: expected key=value with a dotted key, e.g. show.mode=\"water\""
        )));
    }
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.trim().to_string()));
    let (node, part) = parent_of(table, key)
        .map_err(|part| ConfigError(format!("--set {key}: unknown section `{part}`")))?;
    let old = node
        .get(part)
        .ok_or_else(|| ConfigError(format!("--set {key}: unknown key `{part}`{}", moved(key))))?;
    let value = same_kind(old, value)
        .map_err(|want| ConfigError(format!("--set {key}={}: expected {want}", raw.trim())))?;
    node.insert(part.to_string(), value);
    Ok(())
}

/// The table that holds the dotted `key`'s last part, and that part; the
/// error is the first section on the way that is not there.
fn parent_of<'t, 'k>(
    table: &'t mut toml::Table,
    key: &'k str,
) -> Result<(&'t mut toml::Table, &'k str), &'k str> {
    let (path, last) = key.rsplit_once('.').unwrap_or(("", key));
    let mut node = table;
    for part in path.split('.').filter(|p| !p.is_empty()) {
        node = node
            .get_mut(part)
            .and_then(toml::Value::as_table_mut)
            .ok_or(part)?;
    }
    Ok((node, last))
}

/// Watches a config file so a running show can take the technician's edits:
/// each [`ConfigWatch::poll`] at most every `interval` looks at the file's
/// modification time and, when it changed, loads it again (with the same
/// `--set` overrides on top).
#[derive(Debug)]
pub struct ConfigWatch {
    path: std::path::PathBuf,
    sets: Vec<String>,
    modified: Option<std::time::SystemTime>,
    interval: std::time::Duration,
    last_check: Option<std::time::Instant>,
}

impl ConfigWatch {
    /// Watches `path`, taking its present state as already loaded.
    pub fn new(path: &Path, sets: &[String], interval: std::time::Duration) -> Self {
        Self {
            modified: Self::modified(path),
            path: path.to_path_buf(),
            sets: sets.to_vec(),
            interval,
            last_check: None,
        }
    }

    fn modified(path: &Path) -> Option<std::time::SystemTime> {
        std::fs::metadata(path).and_then(|m| m.modified()).ok()
    }

    /// The file watched.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file loaded again, if it changed since the last look; a file
    /// that is being saved (gone for a moment) is looked at again later.
    pub fn poll(&mut self) -> Option<Result<Config, ConfigError>> {
        let now = std::time::Instant::now();
        if self.last_check.is_some_and(|t| now - t < self.interval) {
            return None;
        }
        self.last_check = Some(now);
        let modified = Self::modified(&self.path)?;
        if Some(modified) == self.modified {
            return None;
        }
        self.modified = Some(modified);
        Some(self.load())
    }

    /// Loads the file now, changed or not (the reload key).
    pub fn load(&mut self) -> Result<Config, ConfigError> {
        self.modified = Self::modified(&self.path);
        Config::load(Some(&self.path), &self.sets)
    }
}
