//! `--set section.key=value`: one dotted key applied to a config's table,
//! in the kind the key already has; keys of earlier versions named with
//! their new place.

use super::ConfigError;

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
/// split `[sph]`; each method's own parameters are in its section; the
/// segmentation rule is not only a background), and where.
const MOVED_KEYS: [(&str, &str); 8] = [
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
    ("capture.background", "capture.segmentation"),
];

/// Where a key of an earlier version lives now, as a hint after "unknown
/// key".
pub(super) fn moved(key: &str) -> String {
    MOVED_KEYS
        .iter()
        .find(|(old, _)| *old == key)
        .map_or_else(String::new, |(_, now)| format!(" (moved to {now})"))
}

/// The first key of [`MOVED_KEYS`] that `table` (a config file) sets.
pub(super) fn first_moved_key(table: &toml::Table) -> Option<&'static str> {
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
pub(super) fn apply_set(table: &mut toml::Table, set: &str) -> Result<(), ConfigError> {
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
pub(super) fn parent_of<'t, 'k>(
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
