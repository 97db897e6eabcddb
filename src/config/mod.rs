//! The effective configuration: every parameter of every crate, loaded from
//! TOML, overridden by `--set section.key=value`, and validated before
//! anything starts. Errors name the key and what it may be. The show's own
//! parameters live here too (`show.rs`), so the app's rooms depend one way:
//! runners -> show -> config.

pub mod changes;
pub mod file;
pub mod reference;
pub mod set;
pub mod show;
pub mod watch;

pub use changes::ConfigChanges;
pub use show::{Mode, ShadowStyle, ShowParams, SpawnPolicy, TouchParams};
pub use watch::ConfigWatch;

use serde::{Deserialize, Serialize};
use set::{apply_set, first_moved_key, moved};
use sph_core::ParamError;
use sph_core::params::check;
use std::path::Path;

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

impl From<ParamError> for ConfigError {
    fn from(e: ParamError) -> Self {
        Self(e.to_string())
    }
}

impl From<capture::ParamError> for ConfigError {
    fn from(e: capture::ParamError) -> Self {
        Self(e.to_string())
    }
}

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
        self.sph.validate()?;
        self.springs.validate()?;
        self.capture.validate()?;
        self.show.validate()?;
        self.touch.validate()?;
        self.scenario.validate()?;
        validate_view(&self.view)?;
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
