//! The fuzz corpus kept in `fuzz/regressions/` (seeds and every input that
//! once broke a target) through the capture targets' own checks
//! (`fuzz/checks/capture.rs`), on stable Rust in every `cargo test`.

#[path = "../../../fuzz/checks/capture.rs"]
mod checks;

use std::path::PathBuf;

/// The kept inputs of `target`; there must be some.
fn inputs(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/regressions")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} holds no input", dir.display());
    files
        .into_iter()
        .map(|f| {
            let bytes = std::fs::read(&f).unwrap();
            (f, bytes)
        })
        .collect()
}

#[test]
fn mjpeg_regressions() {
    for (_, data) in inputs("mjpeg") {
        checks::mjpeg(&data);
    }
}

#[test]
fn yuyv_regressions() {
    for (_, data) in inputs("yuyv") {
        checks::yuyv(&data);
    }
}

#[test]
fn image_file_regressions() {
    let scratch =
        std::env::temp_dir().join(format!("rutsubo-image-regress-{}", std::process::id()));
    for (_, data) in inputs("image_file") {
        checks::image_file(&data, &scratch);
    }
    let _ = std::fs::remove_dir_all(&scratch);
}
