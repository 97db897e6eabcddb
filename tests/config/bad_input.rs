//! Bad input, systematically: thousands of generated `--set` overrides and
//! config files. Loading never panics, and every rejection names the key
//! it rejects (or, for text that is not `key=value`, quotes the text).

use proptest::prelude::*;
use rutsubo::Config;

/// Every leaf key of the default configuration, as `section.key` paths.
fn keys() -> Vec<String> {
    rutsubo::config::reference::config_keys(&Config::default())
}

/// Values a person might type, or mistype.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|f| format!("{f:?}")),
        any::<f32>().prop_map(|f| format!("{f}")),
        (-1e6f64..1e6).prop_map(|f| format!("{f}")),
        any::<i64>().prop_map(|i| i.to_string()),
        (-5i64..100).prop_map(|i| i.to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("true".to_string()),
        Just("[]".to_string()),
        Just("[1.0, -2.0]".to_string()),
        Just("[1, 2, 3]".to_string()),
        Just("{ a = 1 }".to_string()),
        Just("\"water\"".to_string()),
        Just("jelly".to_string()),
        "[ -~]{0,12}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn any_set_on_a_real_key_loads_or_names_the_key(
        key in prop::sample::select(keys()),
        value in value(),
    ) {
        let set = format!("{key}={value}");
        match Config::load(None, std::slice::from_ref(&set)) {
            Ok(c) => {
                // Whatever was accepted is a valid, printable configuration.
                prop_assert!(c.validate().is_ok());
                let back: Config = toml::from_str(&c.to_toml()).unwrap();
                prop_assert!(back.validate().is_ok());
            }
            Err(e) => {
                let msg = e.to_string();
                let field = key.rsplit('.').next().unwrap();
                prop_assert!(msg.contains(field), "{set:?} gave {msg:?}");
            }
        }
    }

    #[test]
    fn malformed_sets_are_quoted_back(text in "[ -~]{0,30}") {
        match Config::load(None, std::slice::from_ref(&text)) {
            Ok(_) => {}
            Err(e) => {
                let msg = e.to_string();
                // The key's last part where there is one, else the whole
                // text quoted back.
                let key = text.split_once('=').map_or(text.as_str(), |(k, _)| k).trim();
                let field = key.rsplit('.').next().unwrap_or(key);
                let named = (!field.is_empty() && msg.contains(field))
                    || msg.contains(&format!("{text:?}"));
                prop_assert!(named, "{text:?} gave {msg:?}");
            }
        }
    }

    #[test]
    fn mangled_config_files_load_or_name_the_file(
        key in prop::sample::select(keys()),
        value in value(),
        junk in "[ -~\n]{0,20}",
    ) {
        let (section, field) = key.split_once('.').unwrap();
        let text = format!("[{section}]\n{field} = {value}\n{junk}\n");
        let file = std::env::temp_dir().join(format!(
            "rutsubo-prop-{}-{:?}.toml",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::write(&file, &text).unwrap();
        let result = Config::load(Some(&file), &[]);
        std::fs::remove_file(&file).unwrap();
        if let Err(e) = result {
            let msg = e.to_string();
            prop_assert!(
                msg.contains(&file.display().to_string()),
                "{text:?} gave {msg:?} (field {field})"
            );
        }
    }
}
