//! What the app's fuzz targets check on one input, shared by the targets
//! (`cargo +nightly fuzz run NAME`) and the regression test that feeds them
//! the kept corpus (`tests/config/fuzz_regressions.rs`): never a panic, a
//! refusal is an error with a message, and what is taken is consistent.

#![allow(dead_code)]

use rutsubo::Config;
use rutsubo::io::osc::{Command, parse};
use rutsubo::io::record::Replay;

/// Any UDP payload into the OSC listener's parser, and each `/rutsubo/set`
/// it yields into the configuration as the show would apply it.
pub fn osc_packet(data: &[u8]) {
    match parse(data) {
        Ok(commands) => {
            for command in commands {
                if let Command::Set(kv) = command {
                    config_set_text(&kv);
                }
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

/// Any `--set key=value` text.
pub fn config_set(data: &[u8]) {
    if let Ok(set) = std::str::from_utf8(data) {
        config_set_text(set);
    }
}

fn config_set_text(set: &str) {
    match Config::default().with_set(set) {
        Ok(config) => round_trip(&config),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

/// Any config file's text.
pub fn config_file(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Config::from_file_text(text) {
        Ok(config) => round_trip(&config),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

/// A config that was taken is valid and reads back from the TOML it prints.
fn round_trip(config: &Config) {
    config.validate().expect("a config that was taken is valid");
    let again = Config::from_file_text(&config.to_toml()).expect("its TOML reads back");
    assert_eq!(&again, config);
}

/// Any bytes as a recording's stream (`show.rec` once uncompressed): read
/// to its end or to an error, every silhouette cell inside its grid.
pub fn recording(data: &[u8]) {
    let stream = Box::new(std::io::Cursor::new(data.to_vec()));
    let Ok(mut replay) = Replay::from_stream("fuzz.rec".into(), stream) else {
        return;
    };
    loop {
        match replay.next_frame() {
            Ok(Some(frame)) => {
                if let Some(s) = &frame.silhouette {
                    assert!(s.cells.iter().all(|c| c.col < s.cols && c.row < s.rows));
                }
            }
            Ok(None) => return,
            Err(e) => {
                assert!(e.to_string().contains("fuzz.rec"), "{e}");
                return;
            }
        }
    }
}
