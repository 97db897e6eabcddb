//! The fuzz corpus kept in `fuzz/regressions/` (seeds, every input that
//! once broke a target, the minimised corpus of a 10-minute run) through
//! the app targets' own checks (`fuzz/checks/app.rs`), on stable Rust
//! in every `cargo test`.

#[path = "../../fuzz/checks/app.rs"]
mod checks;

#[path = "../../fuzz/checks/kept.rs"]
mod kept;

fn inputs(target: &str) -> Vec<Vec<u8>> {
    kept::inputs(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz"),
        target,
    )
}

#[test]
fn osc_packet_regressions() {
    inputs("osc_packet")
        .iter()
        .for_each(|d| checks::osc_packet(d));
}

#[test]
fn config_set_regressions() {
    inputs("config_set")
        .iter()
        .for_each(|d| checks::config_set(d));
}

#[test]
fn config_file_regressions() {
    inputs("config_file")
        .iter()
        .for_each(|d| checks::config_file(d));
}

#[test]
fn recording_regressions() {
    inputs("recording")
        .iter()
        .for_each(|d| checks::recording(d));
}
