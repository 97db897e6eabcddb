//! What every camera backend shares, without a camera: the nearest mode to
//! a request, the listing's order, and the decoding of the buffers a V4L2
//! stream hands out (YUYV with padded rows, MJPEG), on synthetic buffers.

use capture::camera::{self, Mode, nearest, sort_for_listing};
use capture::decode::Encoding;

fn mode(width: u32, height: u32, encoding: Encoding, fps: u32) -> Mode {
    Mode {
        width,
        height,
        encoding,
        fps,
    }
}

/// A webcam's usual offer: MJPEG up to 1920x1080 at 30, YUYV slower.
fn webcam() -> Vec<Mode> {
    use Encoding::{Mjpeg, Yuyv};
    vec![
        mode(640, 480, Yuyv, 30),
        mode(1280, 720, Yuyv, 10),
        mode(1920, 1080, Yuyv, 5),
        mode(640, 480, Mjpeg, 30),
        mode(1280, 720, Mjpeg, 30),
        mode(1280, 720, Mjpeg, 60),
        mode(1920, 1080, Mjpeg, 30),
    ]
}

#[test]
fn the_nearest_mode_is_the_closest_size_then_rate_then_mjpeg() {
    let modes = webcam();
    // Exact size and rate: MJPEG before YUYV.
    assert_eq!(
        nearest(&modes, 640, 480, 30),
        Some(mode(640, 480, Encoding::Mjpeg, 30))
    );
    // The size comes first, then the rate.
    assert_eq!(
        nearest(&modes, 1280, 720, 50),
        Some(mode(1280, 720, Encoding::Mjpeg, 60))
    );
    // A size nobody offers: the closest one.
    assert_eq!(
        nearest(&modes, 1300, 700, 30),
        Some(mode(1280, 720, Encoding::Mjpeg, 30))
    );
    assert_eq!(
        nearest(&modes, 4000, 3000, 30),
        Some(mode(1920, 1080, Encoding::Mjpeg, 30))
    );
    // A YUYV-only camera is used as it is.
    let yuyv: Vec<Mode> = modes
        .iter()
        .copied()
        .filter(|m| m.encoding == Encoding::Yuyv)
        .collect();
    assert_eq!(
        nearest(&yuyv, 1280, 720, 30),
        Some(mode(1280, 720, Encoding::Yuyv, 10))
    );
    assert_eq!(nearest(&[], 640, 480, 30), None);
}

#[test]
fn a_listing_is_largest_first_then_fastest_and_reads_as_the_log_does() {
    let mut modes = webcam();
    sort_for_listing(&mut modes);
    let text: Vec<String> = modes.iter().map(Mode::to_string).collect();
    assert_eq!(
        text,
        [
            "1920x1080 MJPEG at 30 fps",
            "1920x1080 YUYV at 5 fps",
            "1280x720 MJPEG at 60 fps",
            "1280x720 MJPEG at 30 fps",
            "1280x720 YUYV at 10 fps",
            "640x480 MJPEG at 30 fps",
            "640x480 YUYV at 30 fps",
        ]
    );
    assert_eq!(
        mode(320, 240, Encoding::Yuyv, 0).to_string(),
        "320x240 YUYV at a rate it does not say"
    );
}

#[test]
fn yuyv_with_padded_rows_decodes_each_row_and_refuses_short_buffers() {
    // 2x2 YUYV, rows padded to 8 bytes: white pair, then black pair.
    let stride = 8;
    let mut buf = vec![0xAA; stride * 2];
    buf[..4].copy_from_slice(&[235, 128, 235, 128]);
    buf[stride..stride + 4].copy_from_slice(&[16, 128, 16, 128]);
    let f = Encoding::Yuyv.decode(&buf, 2, 2, stride).unwrap();
    assert_eq!(f.pixel(0, 0), [255, 255, 255]);
    assert_eq!(f.pixel(1, 0), [255, 255, 255]);
    assert_eq!(f.pixel(0, 1), [0, 0, 0]);
    assert_eq!(f.pixel(1, 1), [0, 0, 0]);
    // The last row needs no padding after it.
    assert!(
        Encoding::Yuyv
            .decode(&buf[..stride + 4], 2, 2, stride)
            .is_ok()
    );
    let e = Encoding::Yuyv
        .decode(&buf[..stride + 3], 2, 2, stride)
        .unwrap_err()
        .to_string();
    assert!(e.contains("YUYV frame 2x2 truncated"), "{e}");
    // Rows shorter than a row's pixels are a driver's nonsense, refused.
    let e = Encoding::Yuyv
        .decode(&buf, 2, 2, 3)
        .unwrap_err()
        .to_string();
    assert!(e.contains("rows of 3 bytes"), "{e}");
}

#[test]
fn a_yuyv_colour_bar_decodes_to_its_colours() {
    // BT.601 limited range: red, green and blue as a camera sends them.
    let bars: [([u8; 3], [u8; 3]); 3] = [
        ([81, 90, 240], [255, 0, 0]),
        ([145, 54, 34], [0, 255, 0]),
        ([41, 240, 110], [0, 0, 255]),
    ];
    for (yuv, rgb) in bars {
        let [y, u, v] = yuv;
        let f = Encoding::Yuyv.decode(&[y, u, y, v], 2, 1, 4).unwrap();
        for x in 0..2 {
            let got = f.pixel(x, 0);
            for c in 0..3 {
                assert!(
                    got[c].abs_diff(rgb[c]) <= 3,
                    "YUV {yuv:?} gave {got:?}, expected about {rgb:?}"
                );
            }
        }
    }
}

/// A 32 x 16 JPEG, its left half white, its right half black.
fn two_tone_jpeg() -> Vec<u8> {
    let img = image::RgbImage::from_fn(32, 16, |x, _| {
        image::Rgb(if x < 16 { [250; 3] } else { [10; 3] })
    });
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
        .encode_image(&img)
        .unwrap();
    jpeg
}

#[test]
fn mjpeg_buffers_carry_their_own_size() {
    let jpeg = two_tone_jpeg();
    // The stream was negotiated at another size: the image's own counts.
    let f = Encoding::Mjpeg.decode(&jpeg, 640, 480, 1280).unwrap();
    assert_eq!((f.width, f.height), (32, 16));
    assert!(f.pixel(4, 8)[0] > 230 && f.pixel(28, 8)[0] < 30);
    // A driver's buffer is often longer than the image: trailing bytes are
    // ignored.
    let mut padded = jpeg.clone();
    padded.extend_from_slice(&[0; 64]);
    assert!(Encoding::Mjpeg.decode(&padded, 32, 16, 0).is_ok());
    let e = Encoding::Mjpeg
        .decode(&jpeg[..jpeg.len() / 2], 32, 16, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("MJPEG frame"), "{e}");
}

#[test]
fn this_build_has_a_camera_backend_on_linux() {
    if cfg!(target_os = "linux") {
        let expect = if cfg!(feature = "nokhwa") {
            "nokhwa"
        } else {
            "V4L2"
        };
        assert_eq!(camera::BACKEND, Some(expect));
    }
    // Listing never fails for want of cameras: no camera is an empty list
    // (this machine has none), a node that cannot be opened is listed with why.
    if camera::BACKEND == Some("V4L2") {
        let cameras = camera::list().unwrap();
        for c in &cameras {
            assert!(c.index.parse::<u32>().is_ok(), "{c:?}");
        }
    }
}

/// A JPEG with its Huffman-table segments (DHT, 0xFFC4) cut out, as many
/// UVC cameras send MJPEG: the decoder must supply the standard tables.
fn without_huffman_tables(jpeg: &[u8]) -> Vec<u8> {
    let mut out = jpeg[..2].to_vec();
    let mut i = 2;
    while i + 4 <= jpeg.len() && jpeg[i] == 0xFF {
        let marker = jpeg[i + 1];
        let len = u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]) as usize;
        if marker == 0xDA {
            out.extend_from_slice(&jpeg[i..]);
            return out;
        }
        if marker != 0xC4 {
            out.extend_from_slice(&jpeg[i..i + 2 + len]);
        }
        i += 2 + len;
    }
    panic!("no scan in the JPEG");
}

#[test]
fn mjpeg_without_huffman_tables_decodes() {
    let jpeg = two_tone_jpeg();
    let bare = without_huffman_tables(&jpeg);
    assert!(bare.len() < jpeg.len(), "no DHT segment was cut");
    // The encoder used the standard tables, so the frame decodes to the
    // very pixels of the whole JPEG.
    let whole = Encoding::Mjpeg.decode(&jpeg, 32, 16, 0).unwrap();
    let f = Encoding::Mjpeg.decode(&bare, 32, 16, 0).unwrap();
    assert_eq!(f, whole);
    assert!(f.pixel(4, 8)[0] > 230 && f.pixel(28, 8)[0] < 30);
}
