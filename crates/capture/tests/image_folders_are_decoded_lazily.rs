//! An image folder was decoded whole at start-up, so a large folder ran out
//! of memory instead of streaming. Opening now reads only the headers; a
//! frame is decoded when shown, so memory stays at one frame whatever the
//! folder's length, and a file whose pixels are broken behind a good header
//! is skipped when its turn comes, told once.

use capture::{FrameSource, ImageSequence};

#[test]
fn a_folder_holds_no_decoded_frame_and_streams_one_at_a_time() {
    let dir = std::env::temp_dir().join(format!("rutsubo-lazy-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for k in 0..200u8 {
        image::RgbImage::from_pixel(64, 48, image::Rgb([k, 255 - k, 7]))
            .save(dir.join(format!("f_{k:03}.png")))
            .unwrap();
    }
    let mut seq = ImageSequence::open(&dir, 30.0).unwrap();
    assert_eq!(seq.len(), 200);
    assert_eq!(seq.frames_in_memory(), 0, "opening decoded frames");
    for k in 0..200u8 {
        let f = seq
            .frame_at(k as f64 / 30.0 + 1e-3)
            .unwrap()
            .expect("a new frame");
        assert_eq!(f.pixel(0, 0), [k, 255 - k, 7], "frame {k}");
    }
    assert_eq!(seq.frames_in_memory(), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn broken_pixels_behind_a_good_header_are_skipped_when_shown() {
    let dir = std::env::temp_dir().join(format!("rutsubo-lazy-bad-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    image::RgbImage::from_pixel(32, 32, image::Rgb([255, 0, 0]))
        .save(dir.join("a.png"))
        .unwrap();
    // A PNG cut inside its pixel data: the header reads, the pixels do not.
    let good = std::fs::read(dir.join("a.png")).unwrap();
    let idat = good
        .windows(4)
        .position(|w| w == b"IDAT")
        .expect("an IDAT chunk");
    std::fs::write(dir.join("b.png"), &good[..idat + 4 + 5]).unwrap();
    let mut seq = ImageSequence::open(&dir, 10.0).unwrap();
    assert_eq!(seq.len(), 2, "the header of b.png reads");
    assert!(seq.frame_at(0.0).unwrap().is_some());
    assert_eq!(seq.frame_at(0.1).unwrap(), None, "b.png skipped, no frame");
    assert_eq!(seq.skipped, vec![dir.join("b.png")]);
    // Next time round it is not tried again, and a is still shown.
    assert!(seq.frame_at(0.2).unwrap().is_some());
    assert_eq!(seq.frame_at(0.3).unwrap(), None);
    assert_eq!(seq.skipped.len(), 1, "told once");
    std::fs::remove_dir_all(&dir).unwrap();
}
