//! Writes changed keys into a config file in place (the panel's save): the
//! file's comments, order and other keys stay as they were, a key already
//! there takes its new value where it stands (its trailing comment kept),
//! and a new key goes into its section, made if missing. A file that does
//! not exist yet is made with the changed keys alone.

use std::path::Path;
use toml_edit::{DocumentMut, Item, Table, TableLike};

use crate::config::{Config, ConfigChanges, ConfigError};

/// Why the changes were not saved (the file is as it was).
#[derive(Debug, thiserror::Error)]
pub enum SaveError {
    /// The file could not be read or written.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The file is not TOML.
    #[error("not valid TOML: {0}")]
    NotToml(String),
    /// A key's section is a value in the file.
    #[error("{key}: `{section}` in the file is not a section")]
    NotASection {
        /// The key to be written.
        key: String,
        /// Its section, a value in the file.
        section: String,
    },
    /// The file with the changes would be refused by the loader.
    #[error("the file would not load: {0}")]
    WouldNotLoad(ConfigError),
    /// The configuration itself: not valid, or its changes not readable.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// Writes `changes` into the config file at `path`. The file as it would
/// be is loaded first as a config file is; a file that cannot be read,
/// is not TOML, or would not load afterwards is left as it is, and the
/// error says why.
pub fn write_changes(path: &Path, changes: &ConfigChanges) -> Result<(), SaveError> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(e.into()),
    };
    let mut doc: DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| SaveError::NotToml(e.message().to_string()))?;
    for (key, value) in changes.iter() {
        put(doc.as_table_mut(), false, key, value).map_err(|section| SaveError::NotASection {
            key: key.to_string(),
            section,
        })?;
    }
    let text = doc.to_string();
    Config::from_file_text(&text).map_err(SaveError::WouldNotLoad)?;
    Ok(std::fs::write(path, text)?)
}

/// Sets the dotted `key` below `table` (an inline table, or inside one,
/// when `inline`) to `value`, making the sections on the way as needed;
/// the error is the section that is a value in the file.
fn put(
    table: &mut dyn TableLike,
    inline: bool,
    key: &str,
    value: &toml::Value,
) -> Result<(), String> {
    let (section, rest) = match key.split_once('.') {
        Some((section, rest)) => (section, Some(rest)),
        None => (key, None),
    };
    let Some(rest) = rest else {
        set(table, inline, key, value);
        return Ok(());
    };
    if table.get(section).is_none() {
        let mut new = Table::new();
        // `[sph]` stays out of the file when only `[sph.flip]` has keys.
        new.set_implicit(true);
        table.insert(section, Item::Table(new));
    }
    let item = table.get_mut(section);
    let inline = inline || item.as_ref().is_some_and(|i| i.is_inline_table());
    let inner = item
        .and_then(Item::as_table_like_mut)
        .ok_or_else(|| section.to_string())?;
    put(inner, inline, rest, value)
}

/// Sets `key` of `table` to `value`, keeping the comments around a value
/// that was there; a table's keys are set one by one, and its keys that
/// `value` does not have are removed (an enum that changed its kind).
fn set(table: &mut dyn TableLike, inline: bool, key: &str, value: &toml::Value) {
    if let toml::Value::Table(inner) = value {
        let item = table.get_mut(key);
        let inline = inline || item.as_ref().is_some_and(|i| i.is_inline_table());
        if let Some(old) = item.and_then(Item::as_table_like_mut) {
            let gone: Vec<String> = old
                .iter()
                .map(|(k, _)| k.to_string())
                .filter(|k| !inner.contains_key(k))
                .collect();
            for k in gone {
                old.remove(&k);
            }
            for (k, v) in inner {
                set(old, inline, k, v);
            }
            return;
        }
        let mut new = Table::new();
        for (k, v) in inner {
            set(&mut new, false, k, v);
        }
        replace(table, inline, key, Item::Table(new));
        return;
    }
    let mut new = edit_value(value);
    if let Some(Item::Value(old)) = table.get(key) {
        *new.decor_mut() = old.decor().clone();
    }
    replace(table, inline, key, Item::Value(new));
}

/// Puts `item` at `key`: in the place of what was there (whose key keeps
/// the comment lines above it), else as a new key at the end; inside an
/// inline table, a table is written inline.
fn replace(table: &mut dyn TableLike, inline: bool, key: &str, item: Item) {
    let item = match item {
        Item::Table(t) if inline => {
            Item::Value(toml_edit::Value::InlineTable(t.into_inline_table()))
        }
        item => item,
    };
    match table.get_mut(key) {
        Some(old) => *old = item,
        None => {
            table.insert(key, item);
        }
    }
}

/// `value` as toml_edit writes it. Every number of the config is an `f32`:
/// a float is written in the shortest form that reads back as the same
/// `f32` (0.7, not 0.699999988079071).
fn edit_value(value: &toml::Value) -> toml_edit::Value {
    use toml::Value as V;
    match value {
        V::String(s) => s.as_str().into(),
        V::Integer(i) => (*i).into(),
        V::Float(f) => {
            let short = *f as f32;
            if f64::from(short) == *f {
                format!("{short}").parse::<f64>().unwrap_or(*f).into()
            } else {
                (*f).into()
            }
        }
        V::Boolean(b) => (*b).into(),
        V::Datetime(d) => d
            .to_string()
            .parse()
            .unwrap_or_else(|_| d.to_string().into()),
        V::Array(items) => items
            .iter()
            .map(edit_value)
            .collect::<toml_edit::Array>()
            .into(),
        V::Table(t) => t
            .iter()
            .map(|(k, v)| (k.as_str(), edit_value(v)))
            .collect::<toml_edit::InlineTable>()
            .into(),
    }
}
