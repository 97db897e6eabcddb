//! Capture: exact cells from synthetic frames, thresholds, background
//! calibration, the demo source, image sequences and buffer decoding.

use capture::decode::{mjpeg_to_rgb, yuyv_to_rgb};
use capture::pixelize::Segmentation;
use capture::{
    DemoSource, Frame, FrameSource, ImageSequence, PixelizeParams, Segmenter, Silhouette,
};

fn params(cols: u32, rows: u32) -> PixelizeParams {
    PixelizeParams {
        cols,
        rows,
        mirror: false,
        min_neighbours: 0,
        presence_min_cells: 1,
        ..Default::default()
    }
}

/// Paints the pixel rectangle [x0, x1) x [y0, y1) of `f`.
fn paint(f: &mut Frame, x0: u32, y0: u32, x1: u32, y1: u32, c: [u8; 3]) {
    for y in y0..y1 {
        for x in x0..x1 {
            let i = ((y * f.width + x) * 3) as usize;
            f.rgb[i..i + 3].copy_from_slice(&c);
        }
    }
}

fn run(p: PixelizeParams, f: &Frame) -> Silhouette {
    let mut s = Segmenter::new(p);
    let mut out = Silhouette::default();
    s.process(f, &mut out).unwrap();
    out
}

#[test]
fn a_rectangle_gives_exactly_its_cells_and_colour() {
    // 640x960 into 64x96: cells are 10x10 pixels.
    let mut f = Frame::filled(640, 960, [255, 255, 255]);
    paint(&mut f, 100, 200, 150, 230, [200, 40, 10]); // cells 10..15 x 20..23
    let out = run(params(64, 96), &f);
    let got: Vec<(u32, u32)> = out.cells.iter().map(|c| (c.col, c.row)).collect();
    let want: Vec<(u32, u32)> = (20..23)
        .flat_map(|r| (10..15).map(move |c| (c, r)))
        .collect();
    assert_eq!(got, want);
    for c in &out.cells {
        assert!(
            (c.color[0] - 200.0 / 255.0).abs() < 1e-6 && (c.color[2] - 10.0 / 255.0).abs() < 1e-6,
            "{c:?}"
        );
    }
    assert!(out.present);
}

#[test]
fn other_grid_sizes_and_aspects_crop_the_centre() {
    // 1280x720 into 32x48 (portrait): the centre 480x720 is kept, 15-pixel cells.
    let mut f = Frame::filled(1280, 720, [250, 250, 250]);
    paint(&mut f, 0, 0, 400, 720, [0, 0, 0]); // left margin, cropped away
    paint(
        &mut f,
        400 + 15 * 4,
        15 * 10,
        400 + 15 * 6,
        15 * 12,
        [30, 60, 90],
    );
    let out = run(params(32, 48), &f);
    let got: Vec<(u32, u32)> = out.cells.iter().map(|c| (c.col, c.row)).collect();
    assert_eq!(got, vec![(4, 10), (5, 10), (4, 11), (5, 11)]);

    // 256x384 from a 512x768 frame: 2x2-pixel cells, one cell painted.
    let mut f = Frame::filled(512, 768, [255, 255, 255]);
    paint(&mut f, 20, 40, 22, 42, [10, 10, 10]);
    let out = run(params(256, 384), &f);
    assert_eq!(
        out.cells.iter().map(|c| (c.col, c.row)).collect::<Vec<_>>(),
        vec![(10, 20)]
    );
}

#[test]
fn mirror_flips_columns() {
    let mut f = Frame::filled(640, 960, [255, 255, 255]);
    paint(&mut f, 0, 0, 10, 10, [0, 0, 0]);
    let out = run(
        PixelizeParams {
            mirror: true,
            ..params(64, 96)
        },
        &f,
    );
    assert_eq!(
        out.cells.iter().map(|c| (c.col, c.row)).collect::<Vec<_>>(),
        vec![(63, 0)]
    );
}

#[test]
fn threshold_edges() {
    // Threshold 0.5 exactly representable as a byte average: 127.5/255.
    let p = PixelizeParams {
        threshold: 0.5,
        ..params(1, 1)
    };
    let grey = |v| Frame::filled(4, 6, [v, v, v]);
    assert_eq!(
        run(p, &grey(127)).cells.len(),
        1,
        "just below the threshold is an object"
    );
    assert_eq!(run(p, &grey(128)).cells.len(), 0, "just above is wall");
    // Two pixels of 127 and 128 average to exactly 0.5: not below, so wall.
    let mut f = Frame::filled(2, 3, [127, 127, 127]);
    for y in 0..3 {
        paint(&mut f, 1, y, 2, y + 1, [128, 128, 128]);
    }
    let half = run(
        PixelizeParams {
            threshold: 0.5,
            ..params(1, 1)
        },
        &f,
    );
    assert_eq!(half.cells.len(), 0, "exactly at the threshold is wall");
    // One channel above the threshold: the paper requires all three below.
    assert_eq!(run(p, &Frame::filled(4, 6, [200, 10, 10])).cells.len(), 0);
    assert_eq!(run(p, &Frame::filled(4, 6, [10, 10, 10])).cells.len(), 1);
}

#[test]
fn isolated_noise_cells_are_removed() {
    let mut f = Frame::filled(640, 960, [255, 255, 255]);
    paint(&mut f, 300, 300, 310, 310, [0, 0, 0]); // lone cell
    paint(&mut f, 100, 100, 130, 130, [0, 0, 0]); // 3x3 block
    let out = run(
        PixelizeParams {
            min_neighbours: 2,
            ..params(64, 96)
        },
        &f,
    );
    assert_eq!(out.cells.len(), 9);
    assert!(out.cells.iter().all(|c| c.col < 13));
}

fn calibrated(wall: &Frame, scene: &Frame) -> Silhouette {
    let mut s = Segmenter::new(PixelizeParams {
        segmentation: Segmentation::Calibrated,
        ..params(64, 96)
    });
    let mut out = Silhouette::default();
    s.process(wall, &mut out).unwrap();
    assert!(
        out.cells.is_empty(),
        "the calibration frame itself is all background"
    );
    s.process(scene, &mut out).unwrap();
    out
}

#[test]
fn calibration_on_a_grey_wall_finds_the_person_only() {
    let wall = Frame::filled(640, 960, [120, 120, 120]);
    let mut scene = wall.clone();
    paint(&mut scene, 200, 300, 260, 600, [200, 60, 60]);
    let out = calibrated(&wall, &scene);
    assert_eq!(out.cells.len(), 6 * 30);
    assert!(
        out.cells
            .iter()
            .all(|c| (20..26).contains(&c.col) && (30..60).contains(&c.row))
    );
}

#[test]
fn calibration_on_a_patterned_wall_finds_the_person_only() {
    let mut wall = Frame::filled(640, 960, [255, 255, 255]);
    for k in 0..32 {
        // Stripes darker than the white-wall threshold: the paper's rule fails here.
        paint(&mut wall, k * 20, 0, k * 20 + 10, 960, [40, 90, 160]);
    }
    let mut scene = wall.clone();
    paint(&mut scene, 300, 100, 400, 300, [230, 200, 20]);
    let white_rule = run(params(64, 96), &scene);
    assert!(
        white_rule.cells.len() > 1000,
        "the white-wall rule sees the stripes"
    );
    let out = calibrated(&wall, &scene);
    assert_eq!(out.cells.len(), 10 * 20);
}

#[test]
fn the_background_key_turns_the_white_wall_rule_into_a_calibration() {
    // A grey wall: the white-wall rule takes all of it for a person.
    let wall = Frame::filled(640, 960, [120, 120, 120]);
    let mut s = Segmenter::new(params(64, 96));
    let mut out = Silhouette::default();
    s.process(&wall, &mut out).unwrap();
    assert_eq!(out.cells.len(), 64 * 96);
    s.request_calibration();
    assert_eq!(s.params.segmentation, Segmentation::Calibrated);
    s.process(&wall, &mut out).unwrap();
    assert!(out.cells.is_empty(), "the wall is now the background");
    let mut scene = wall.clone();
    paint(&mut scene, 200, 300, 260, 600, [200, 60, 60]);
    s.process(&scene, &mut out).unwrap();
    assert_eq!(out.cells.len(), 6 * 30);
}

#[test]
fn the_demo_is_deterministic_and_shows_people() {
    let demo = DemoSource::default();
    assert_eq!(
        demo.render(4.25),
        DemoSource::default().render(4.25),
        "same time, same frame"
    );
    assert_ne!(demo.render(4.25), demo.render(4.5), "people move");
    let mut seg = Segmenter::new(PixelizeParams::default());
    let mut out = Silhouette::default();
    // t = 2 s: the first visitor walks in; the second is still outside.
    seg.process(&demo.render(2.0), &mut out).unwrap();
    assert!(out.present);
    let rows: Vec<u32> = out.cells.iter().map(|c| c.row).collect();
    let (top, bottom) = (*rows.iter().min().unwrap(), *rows.iter().max().unwrap());
    // A standing person of 82% frame height: about 79 of 96 rows.
    assert!(
        (70..=90).contains(&(bottom - top + 1)),
        "silhouette {top}..{bottom} rows tall"
    );
    let count = out.cells.len();
    // Much taller than wide: a person covers a tenth to a quarter of the frame.
    assert!((600..1600).contains(&count), "{count} object cells");
    let cols: Vec<u32> = out.cells.iter().map(|c| c.col).collect();
    let width = cols.iter().max().unwrap() - cols.iter().min().unwrap() + 1;
    assert!(width * 2 < bottom - top, "{width} cells wide");
    // The head is narrower than the shoulders: look at rows near the top.
    let row_width = |r: u32| out.cells.iter().filter(|c| c.row == r).count();
    assert!(
        row_width(top + 3) < row_width(top + 22),
        "no head above the shoulders"
    );
    // Skin and shirt colours survive (the paper's Fig. 5).
    assert!(
        out.cells
            .iter()
            .any(|c| c.color[0] > 0.7 && c.color[1] < 0.3),
        "red shirt"
    );
    // Both visitors are away for a while in every 16-s cycle.
    let empty = (0..64).map(|k| k as f64 * 0.25).any(|t| {
        seg.process(&demo.render(t), &mut out).unwrap();
        !out.present
    });
    assert!(empty, "visitors should leave and arrive");
}

fn write_png(path: &std::path::Path, color: [u8; 3]) {
    image::RgbImage::from_pixel(8, 12, image::Rgb(color))
        .save(path)
        .unwrap();
}

#[test]
fn image_sequences_play_in_name_order_loop_and_skip_corrupt_files() {
    let dir = std::env::temp_dir().join(format!("rutsubo-seq-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    write_png(&dir.join("b_002.png"), [0, 255, 0]);
    write_png(&dir.join("a_001.png"), [255, 0, 0]);
    std::fs::write(dir.join("b_003.png"), b"not a png at all").unwrap();
    write_png(&dir.join("c_004.png"), [0, 0, 255]);
    std::fs::write(dir.join("notes.txt"), b"ignored").unwrap();
    let mut seq = ImageSequence::open(&dir, 10.0).unwrap();
    assert_eq!(seq.len(), 3);
    assert_eq!(seq.skipped, vec![dir.join("b_003.png")]);
    let colour = |seq: &mut ImageSequence, t| seq.frame_at(t).unwrap().map(|f| f.pixel(0, 0));
    assert_eq!(colour(&mut seq, 0.0), Some([255, 0, 0]));
    assert_eq!(colour(&mut seq, 0.05), None, "same frame: nothing new");
    assert_eq!(colour(&mut seq, 0.1), Some([0, 255, 0]));
    assert_eq!(colour(&mut seq, 0.2), Some([0, 0, 255]));
    assert_eq!(colour(&mut seq, 0.3), Some([255, 0, 0]), "loops");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_and_empty_folders_are_clear_errors() {
    let missing = std::path::Path::new("/nonexistent/rutsubo/frames");
    let e = ImageSequence::open(missing, 30.0).unwrap_err().to_string();
    assert!(
        e.contains("/nonexistent/rutsubo/frames") && e.contains("cannot open"),
        "{e}"
    );
    let dir = std::env::temp_dir().join(format!("rutsubo-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let e = ImageSequence::open(&dir, 30.0).unwrap_err().to_string();
    assert!(e.contains("no .png"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn animated_gifs_play() {
    use image::codecs::gif::GifEncoder;
    let path = std::env::temp_dir().join(format!("rutsubo-{}.gif", std::process::id()));
    {
        let file = std::fs::File::create(&path).unwrap();
        let mut enc = GifEncoder::new(file);
        for c in [[255u8, 0, 0, 255], [0, 0, 255, 255]] {
            let img = image::RgbaImage::from_pixel(6, 6, image::Rgba(c));
            enc.encode_frame(image::Frame::new(img)).unwrap();
        }
    }
    let mut seq = ImageSequence::open(&path, 5.0).unwrap();
    assert_eq!(seq.len(), 2);
    assert_eq!(seq.frame_at(0.0).unwrap().unwrap().pixel(0, 0), [255, 0, 0]);
    let blue = seq.frame_at(0.2).unwrap().unwrap().pixel(0, 0);
    assert!(blue[2] > 200 && blue[0] < 50, "{blue:?}");
    std::fs::remove_file(path).unwrap();
}

#[test]
fn yuyv_decodes_known_colours_and_rejects_truncation() {
    // Y=235 (white), U=V=128; then Y=16 (black).
    let buf = [235, 128, 16, 128, 81, 90, 81, 240];
    let f = yuyv_to_rgb(&buf, 4, 1).unwrap();
    assert_eq!(f.pixel(0, 0), [255, 255, 255]);
    assert_eq!(f.pixel(1, 0), [0, 0, 0]);
    let red = f.pixel(2, 0); // BT.601 red: Y 81, Cb 90, Cr 240
    assert!(red[0] > 240 && red[1] < 20 && red[2] < 20, "{red:?}");
    let e = yuyv_to_rgb(&buf[..6], 4, 1).unwrap_err().to_string();
    assert!(e.contains("truncated"), "{e}");
    assert!(yuyv_to_rgb(&buf, 3, 1).is_err(), "odd width");
    assert!(yuyv_to_rgb(&[], 0, 0).is_err(), "zero size");
}

#[test]
fn mjpeg_decodes_and_rejects_truncation() {
    let img = image::RgbImage::from_fn(32, 16, |x, _| {
        if x < 16 {
            image::Rgb([250, 20, 20])
        } else {
            image::Rgb([20, 20, 250])
        }
    });
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
        .encode_image(&img)
        .unwrap();
    let f = mjpeg_to_rgb(&jpeg).unwrap();
    assert_eq!((f.width, f.height), (32, 16));
    let (l, r) = (f.pixel(4, 8), f.pixel(28, 8));
    // JPEG is lossy: within 20 levels at quality 95 away from the edge.
    assert!(
        l[0] > 230 && l[2] < 40 && r[2] > 230 && r[0] < 40,
        "{l:?} {r:?}"
    );
    assert!(
        mjpeg_to_rgb(&jpeg[..jpeg.len() / 3]).is_err(),
        "truncated JPEG must be an error"
    );
    assert!(mjpeg_to_rgb(b"garbage").is_err());
}

/// A garbled header that claims a picture no camera sends is refused from
/// the header, before the decoder reserves its pixels.
#[test]
fn an_mjpeg_frame_claiming_a_huge_picture_is_refused_before_decoding() {
    let img = image::RgbImage::from_pixel(16, 8, image::Rgb([90, 160, 30]));
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
        .encode_image(&img)
        .unwrap();
    // The frame header (SOF0: FF C0, length, precision, height, width).
    let sof = jpeg.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
    let claim = |jpeg: &mut Vec<u8>, w: u16, h: u16| {
        jpeg[sof + 5..sof + 7].copy_from_slice(&h.to_be_bytes());
        jpeg[sof + 7..sof + 9].copy_from_slice(&w.to_be_bytes());
    };
    claim(&mut jpeg, 60_000, 50_000);
    let e = mjpeg_to_rgb(&jpeg).unwrap_err().to_string();
    assert!(
        e.contains("MJPEG frame") && e.contains("60000x50000"),
        "{e}"
    );
    // One pixel over the bound is refused too; the true size decodes.
    claim(&mut jpeg, 16, capture::decode::MAX_MJPEG_SIDE as u16 + 1);
    assert!(mjpeg_to_rgb(&jpeg).is_err());
    claim(&mut jpeg, 16, 8);
    assert_eq!(mjpeg_to_rgb(&jpeg).unwrap().width, 16);
}

#[test]
fn bad_frames_are_errors_not_panics() {
    let mut s = Segmenter::new(PixelizeParams::default());
    let mut out = Silhouette::default();
    let zero = Frame {
        width: 0,
        height: 0,
        rgb: vec![],
    };
    assert!(s.process(&zero, &mut out).is_err());
    let short = Frame {
        width: 10,
        height: 10,
        rgb: vec![0; 17],
    };
    assert!(
        s.process(&short, &mut out)
            .unwrap_err()
            .to_string()
            .contains("expected 300")
    );
    // A frame smaller than the grid still works: cells repeat pixels.
    assert!(s.process(&Frame::filled(3, 2, [0, 0, 0]), &mut out).is_ok());
}

#[cfg(feature = "nokhwa")]
#[test]
fn nokhwa_buffers_convert_without_a_camera() {
    use capture::camera::buffer_to_frame;
    use nokhwa::Buffer;
    use nokhwa::utils::{FrameFormat, Resolution};
    let yuyv = Buffer::new(
        Resolution::new(2, 1),
        &[235, 128, 16, 128],
        FrameFormat::YUYV,
    );
    let f = buffer_to_frame(&yuyv).unwrap();
    assert_eq!((f.pixel(0, 0), f.pixel(1, 0)), ([255, 255, 255], [0, 0, 0]));
    let truncated = Buffer::new(Resolution::new(640, 480), &[0; 1000], FrameFormat::YUYV);
    assert!(buffer_to_frame(&truncated).is_err());
    let img = image::RgbImage::from_pixel(16, 8, image::Rgb([10, 200, 10]));
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
        .encode_image(&img)
        .unwrap();
    let mj = Buffer::new(Resolution::new(16, 8), &jpeg, FrameFormat::MJPEG);
    let g = buffer_to_frame(&mj).unwrap().pixel(8, 4);
    assert!(g[1] > 180 && g[0] < 40, "{g:?}");
    let cut = Buffer::new(Resolution::new(16, 8), &jpeg[..20], FrameFormat::MJPEG);
    assert!(buffer_to_frame(&cut).is_err());
}
