//! The config reference (`rutsubo::config::reference`, printed by `rutsubo print-config`)
//! and the config agree: every key the config has is documented, every
//! documented key is one the config takes, and the annotated print reads
//! back as the config it printed.

use rutsubo::Config;
use rutsubo::config::reference::{KEYS, annotate, config_keys};
use std::collections::BTreeSet;

#[test]
fn every_key_of_the_config_is_documented() {
    let documented: BTreeSet<String> = KEYS.iter().map(|d| d.key.to_string()).collect();
    let missing: Vec<_> = config_keys(&Config::default())
        .into_iter()
        .filter(|k| !documented.contains(k))
        .collect();
    assert!(
        missing.is_empty(),
        "keys without an entry in the reference: {missing:?}"
    );
    for d in KEYS {
        assert!(
            !d.meaning.is_empty() && !d.range.text().is_empty(),
            "{}",
            d.key
        );
    }
    let mut seen = BTreeSet::new();
    for d in KEYS {
        assert!(seen.insert(d.key), "{} documented twice", d.key);
    }
}

/// Each documented key is set through `--set` to the value the default
/// config has for it, or, for another variant's key (the spring constant),
/// in a config file: a key the config does not take is refused either way.
#[test]
fn every_documented_key_is_one_the_config_takes() {
    let table: toml::Table = toml::from_str(&Config::default().to_toml()).unwrap();
    for d in KEYS {
        let mut value: Option<&toml::Value> = None;
        let mut t = &table;
        for (k, part) in d.key.split('.').enumerate() {
            match t.get(part) {
                Some(toml::Value::Table(inner)) => t = inner,
                Some(v) if k == d.key.split('.').count() - 1 => value = Some(v),
                _ => break,
            }
        }
        let Some(value) = value else {
            // Another variant's key (the spring constant): in a file.
            let path = std::env::temp_dir().join(format!(
                "rutsubo-reference-{}-{}.toml",
                std::process::id(),
                d.key
            ));
            let (table, name) = d.key.rsplit_once('.').unwrap();
            std::fs::write(&path, format!("[{table}]\n{name} = 2000.0\n")).unwrap();
            let config = Config::load(Some(&path), &[]);
            std::fs::remove_file(&path).ok();
            let config = config.unwrap_or_else(|e| panic!("{}: {e}", d.key));
            assert!(
                config.to_toml().contains(&format!("{name} = 2000.0")),
                "{}",
                d.key
            );
            continue;
        };
        let set = format!("{}={value}", d.key);
        let config = Config::load(None, std::slice::from_ref(&set));
        assert!(config.is_ok(), "{set}: {:?}", config.err());
    }
}

#[test]
fn the_annotated_print_reads_back_as_the_config() {
    let config = Config::default();
    let text = annotate(&config.to_toml());
    let back: Config = toml::from_str(&text).unwrap();
    assert_eq!(back.to_toml(), config.to_toml());
    for d in KEYS
        .iter()
        .filter(|d| d.key != "springs.stiffness.spring_constant")
    {
        assert!(
            text.contains(&format!("# {}\n", d.meaning)),
            "{} not annotated",
            d.key
        );
    }
}

#[test]
fn print_config_prints_the_reference() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rutsubo"))
        .arg("print-config")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("# distance between neighbouring particles"),
        "{text}"
    );
    assert!(
        text.contains("# unit: m; allowed: > 0\nparticle_spacing = 0.01"),
        "{text}"
    );
}
