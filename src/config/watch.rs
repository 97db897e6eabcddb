//! The config file watched for the technician's edits.

use super::{Config, ConfigError};
use std::path::Path;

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
