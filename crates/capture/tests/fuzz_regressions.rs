//! The fuzz corpus kept in `fuzz/regressions/` (seeds and every input that
//! once broke a target) through the capture targets' own checks
//! (`fuzz/checks/capture.rs`), on stable Rust in every `cargo test`.

#[path = "../../../fuzz/checks/capture.rs"]
mod checks;
#[path = "../../../fuzz/checks/kept.rs"]
mod kept;

fn inputs(target: &str) -> Vec<Vec<u8>> {
    kept::inputs(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz"),
        target,
    )
}

#[test]
fn mjpeg_regressions() {
    inputs("mjpeg").iter().for_each(|d| checks::mjpeg(d));
}

#[test]
fn yuyv_regressions() {
    inputs("yuyv").iter().for_each(|d| checks::yuyv(d));
}

#[test]
fn image_file_regressions() {
    let scratch =
        std::env::temp_dir().join(format!("rutsubo-image-regress-{}", std::process::id()));
    inputs("image_file")
        .iter()
        .for_each(|d| checks::image_file(d, &scratch));
    let _ = std::fs::remove_dir_all(&scratch);
}
