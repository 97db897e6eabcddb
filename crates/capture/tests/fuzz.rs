//! Arbitrary bytes and frames into the decoders and the segmenter, thousands
//! of cases: never a panic, and every rejection says which frame and why.

use capture::decode::{Packed, mjpeg_to_rgb, packed_to_rgb, yuyv_to_rgb};
use capture::pixelize::Segmentation;
use capture::{Frame, PixelizeParams, Segmenter, Silhouette};
use proptest::prelude::*;

/// A small real JPEG, to truncate and corrupt.
fn jpeg() -> Vec<u8> {
    let img = image::RgbImage::from_fn(24, 16, |x, y| image::Rgb([x as u8 * 10, y as u8 * 15, 90]));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Jpeg).unwrap();
    out.into_inner()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn yuyv_of_any_bytes_and_size(data in prop::collection::vec(any::<u8>(), 0..600), w in 0u32..40, h in 0u32..20) {
        let size = format!("{w}x{h}");
        match yuyv_to_rgb(&data, w, h) {
            Ok(f) => {
                prop_assert!(f.validate().is_ok());
                prop_assert_eq!((f.width, f.height), (w, h));
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains("YUYV") && msg.contains(&size), "{}", msg);
            }
        }
    }

    #[test]
    fn packed_of_any_bytes_and_size(data in prop::collection::vec(any::<u8>(), 0..600), w in 0u32..30, h in 0u32..30, k in 0usize..3) {
        let layout = [Packed::Rgb, Packed::Bgr, Packed::Gray][k];
        let size = format!("{w}x{h}");
        match packed_to_rgb(&data, w, h, layout) {
            Ok(f) => prop_assert!(f.validate().is_ok()),
            Err(e) => prop_assert!(e.to_string().contains(&size)),
        }
    }

    #[test]
    fn mjpeg_truncated_or_corrupted(cut in 0usize..2000, flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..8)) {
        let mut data = jpeg();
        for (at, byte) in flips {
            let i = at.index(data.len());
            data[i] = byte;
        }
        data.truncate(cut.min(data.len()));
        match mjpeg_to_rgb(&data) {
            Ok(f) => prop_assert!(f.validate().is_ok()),
            Err(e) => {
                let msg = e.to_string();
                let bytes = format!("{} bytes", data.len());
                prop_assert!(msg.contains("MJPEG") && msg.contains(&bytes), "{}", msg);
            }
        }
    }

    #[test]
    fn segmenting_any_frame_with_any_grid(
        w in 0u32..48, h in 0u32..48,
        extra in -3i64..3,
        fill in any::<u8>(),
        noise in prop::collection::vec(any::<u8>(), 0..64),
        cols in 1u32..200, rows in 1u32..200,
        calibrated in any::<bool>(),
        mirror in any::<bool>(),
    ) {
        let want = (w * h * 3) as i64;
        let len = (want + extra).max(0) as usize;
        let mut rgb = vec![fill; len];
        for (i, v) in noise.iter().enumerate() {
            if !rgb.is_empty() {
                let at = (i * 7919) % rgb.len();
                rgb[at] = *v;
            }
        }
        let frame = Frame { width: w, height: h, rgb };
        let size = format!("{w}x{h}");
        let params = PixelizeParams {
            cols,
            rows,
            mirror,
            segmentation: if calibrated { Segmentation::Calibrated } else { Segmentation::WhiteWall },
            ..Default::default()
        };
        prop_assert!(params.validate().is_ok());
        let mut seg = Segmenter::new(params);
        let mut out = Silhouette::default();
        for _ in 0..2 {
            match seg.process(&frame, &mut out) {
                Ok(()) => {
                    prop_assert!(frame.validate().is_ok());
                    prop_assert_eq!((out.cols, out.rows), (cols, rows));
                    prop_assert!(out.cells.len() <= (cols * rows) as usize);
                    prop_assert!(out.cells.iter().all(|c| c.col < cols && c.row < rows
                        && c.color.iter().all(|v| (0.0..=1.0).contains(v))));
                }
                Err(e) => {
                    let msg = e.to_string();
                    prop_assert!(frame.validate().is_err(), "a valid frame was refused: {}", msg);
                    prop_assert!(msg.contains(&size), "{}", msg);
                }
            }
        }
    }
}
