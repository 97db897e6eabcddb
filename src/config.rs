//! The effective configuration: every parameter of every crate, loaded from
//! TOML, overridden by `--set section.key=value`, and validated before
//! anything starts. Errors name the key and what it may be.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::frame::ShowParams;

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
    /// `rutsubo simulate` scenarios.
    pub scenario: sph_core::Scenario,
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
                let text = std::fs::read_to_string(p)
                    .map_err(|e| ConfigError(format!("{}: {e}", p.display())))?;
                let table: toml::Table = toml::from_str(&text)
                    .map_err(|e| ConfigError(format!("{}: {e}", p.display())))?;
                let config: Config = table
                    .clone()
                    .try_into()
                    .map_err(|e| ConfigError(format!("{}: {e}", p.display())))?;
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

    /// Checks every section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.sph.validate().map_err(|e| {
            ConfigError(format!("sph.{e}").replace("sph.parameter `", "parameter `sph."))
        })?;
        self.springs
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.capture.validate().map_err(ConfigError)?;
        self.show.validate().map_err(ConfigError)?;
        self.scenario
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        Ok(())
    }

    /// The configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print config: {e}"))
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

/// Where a key of an earlier version lives now (the solver seam split
/// `[sph]`), as a hint after "unknown key".
fn moved(key: &str) -> String {
    let now = match key {
        "sph.pressure_stiffness"
        | "sph.clamp_negative_pressure"
        | "sph.pressure_form"
        | "sph.wall_compensation" => key.replacen("sph.", "sph.wcsph.", 1),
        "sph.time_stepping.cfl" => "sph.wcsph.cfl (sound) or sph.flip.cfl (flow)".into(),
        _ => return String::new(),
    };
    format!(" (moved to {now})")
}

/// Applies one `a.b.c=value` to the table. The value is read as TOML (a
/// number, a boolean, an array, a quoted string) or else as a bare string.
fn apply_set(table: &mut toml::Table, set: &str) -> Result<(), ConfigError> {
    let (key, raw) = set
        .split_once('=')
        .ok_or_else(|| ConfigError(format!("--set {set:?}: expected key=value")))?;
    let key = key.trim();
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.trim().to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = table;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        if last {
            let old = node.get(*part).ok_or_else(|| {
                ConfigError(format!("--set {key}: unknown key `{part}`{}", moved(key)))
            })?;
            let value = same_kind(old, value.clone()).map_err(|want| {
                ConfigError(format!("--set {key}={}: expected {want}", raw.trim()))
            })?;
            node.insert(part.to_string(), value);
        } else {
            node = node
                .get_mut(*part)
                .and_then(|v| v.as_table_mut())
                .ok_or_else(|| ConfigError(format!("--set {key}: unknown section `{part}`")))?;
        }
    }
    Ok(())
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
