//! What the capture fuzz targets check on one input, shared by the targets
//! and the regression test that feeds them the kept corpus
//! (`crates/capture/tests/fuzz_regressions.rs`): a frame of the size it
//! says, or an error naming the frame; never a panic.

#![allow(dead_code)]

use capture::decode::{Encoding, mjpeg_to_rgb};
use capture::{FrameSource, ImageSequence};

/// Any buffer as one MJPEG frame.
pub fn mjpeg(data: &[u8]) {
    match mjpeg_to_rgb(data) {
        Ok(frame) => frame.validate().expect("a decoded frame matches its size"),
        Err(e) => assert!(e.to_string().contains("MJPEG frame"), "{e}"),
    }
}

/// Any buffer as a YUYV frame of any size and row stride (the first six
/// bytes choose them).
pub fn yuyv(data: &[u8]) {
    let Some((head, pixels)) = data.split_first_chunk::<6>() else {
        return;
    };
    let width = u16::from_le_bytes([head[0], head[1]]) as u32;
    let height = u16::from_le_bytes([head[2], head[3]]) as u32;
    let stride = width as usize * 2 + u16::from_le_bytes([head[4], head[5]]) as usize % 64;
    match Encoding::Yuyv.decode(pixels, width, height, stride) {
        Ok(frame) => {
            frame.validate().expect("a decoded frame matches its size");
            assert_eq!((frame.width, frame.height), (width, height));
        }
        Err(e) => assert!(e.to_string().contains(&format!("{width}x{height}")), "{e}"),
    }
}

/// Any file in an image folder (`--source FOLDER`) or as a GIF, through the
/// real source, in `scratch` (a folder of its own): the first byte picks
/// `.png`, `.jpg` or `.gif`, the rest is the file.
pub fn image_file(data: &[u8], scratch: &std::path::Path) {
    let Some((&pick, file)) = data.split_first() else {
        return;
    };
    let folder = scratch.join("folder");
    std::fs::create_dir_all(&folder).unwrap();
    let (path, open) = match pick % 3 {
        0 => (folder.join("frame.png"), folder.clone()),
        1 => (folder.join("frame.jpg"), folder.clone()),
        _ => (scratch.join("frame.gif"), scratch.join("frame.gif")),
    };
    std::fs::write(&path, file).unwrap();
    if let Ok(mut seq) = ImageSequence::open(&open, 30.0) {
        for i in 0..seq.len().min(4) {
            if let Ok(Some(frame)) = seq.frame_at(i as f64 / 30.0) {
                frame.validate().expect("a decoded frame matches its size");
            }
        }
    }
    std::fs::remove_file(&path).unwrap();
}
