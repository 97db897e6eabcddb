//! The fuzz corpus kept in `fuzz/regressions/` (seeds, every input that
//! once broke a target, the minimised corpus of a 10-minute run) through
//! the capture targets' own checks (`fuzz/checks/capture.rs`), on stable Rust
//! in every `cargo test`.

#[path = "../../../fuzz/checks/capture.rs"]
mod checks;
#[path = "../../../fuzz/checks/kept.rs"]
mod kept;

fn fuzz_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

fn inputs(target: &str) -> Vec<Vec<u8>> {
    kept::inputs(&fuzz_dir(), target)
}

/// The kept input `name` of `target`.
fn kept_input(target: &str, name: &str) -> Vec<u8> {
    let path = fuzz_dir().join("regressions").join(target).join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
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

/// Found by the `image_file` target: a 39-byte GIF whose header claims
/// 43536 x 43690 pixels made the decoder reserve 7.6 GB for its first frame.
#[test]
fn a_gif_claiming_a_huge_picture_is_refused_before_decoding() {
    let data = kept_input("image_file", "oom-huge-gif-header");
    let scratch = std::env::temp_dir().join(format!("rutsubo-huge-gif-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let path = scratch.join("huge.gif");
    std::fs::write(&path, &data[1..]).unwrap();
    let e = capture::ImageSequence::open(&path, 30.0)
        .unwrap_err()
        .to_string();
    let _ = std::fs::remove_dir_all(&scratch);
    assert!(
        e.contains("a GIF of 43536x43690 is larger than 512 MB a frame"),
        "{e}"
    );
}

/// Found by the `image_file` target: a 46-byte GIF whose one frame's own
/// header claims a frame of 2 GB, past the picture's size.
#[test]
fn a_gif_frame_claiming_a_huge_size_is_refused() {
    let data = kept_input("image_file", "oom-huge-gif-frame");
    let scratch = std::env::temp_dir().join(format!("rutsubo-huge-frame-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let path = scratch.join("huge.gif");
    std::fs::write(&path, &data[1..]).unwrap();
    let opened = capture::ImageSequence::open(&path, 30.0);
    let _ = std::fs::remove_dir_all(&scratch);
    let e = opened.unwrap_err().to_string();
    assert!(e.contains("no frame could be decoded"), "{e}");
}
