//! Where one configuration differs from another, key by key: what the
//! journal keeps of a new configuration and what the panel saves.

use super::set::parent_of;
use super::{Config, ConfigError};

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
