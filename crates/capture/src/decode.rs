//! Decoding of raw camera buffers to RGB8 frames: YUYV (4:2:2), MJPEG,
//! and the plain formats. Every length is checked: a truncated buffer is an
//! error, never a panic.

use crate::{CaptureError, Frame};

fn clamp8(v: f32) -> u8 {
    v.round().clamp(0.0, 255.0) as u8
}

/// BT.601 limited-range YCbCr to RGB.
fn ycbcr(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = (y as f32 - 16.0) * 1.164;
    let d = u as f32 - 128.0;
    let e = v as f32 - 128.0;
    [
        clamp8(c + 1.596 * e),
        clamp8(c - 0.392 * d - 0.813 * e),
        clamp8(c + 2.017 * d),
    ]
}

/// YUYV 4:2:2 (Y0 U Y1 V per pixel pair) to RGB, rows packed.
pub fn yuyv_to_rgb(data: &[u8], width: u32, height: u32) -> Result<Frame, CaptureError> {
    yuyv_rows_to_rgb(data, width, height, width as usize * 2)
}

/// YUYV 4:2:2 to RGB, each row starting `stride` bytes after the last (a
/// driver may pad rows: V4L2's `bytesperline`).
pub fn yuyv_rows_to_rgb(
    data: &[u8],
    width: u32,
    height: u32,
    stride: usize,
) -> Result<Frame, CaptureError> {
    if width == 0 || height == 0 || !width.is_multiple_of(2) {
        return Err(CaptureError::BadFrame(format!(
            "YUYV frame {width}x{height}: width must be even and non-zero"
        )));
    }
    let row = width as usize * 2;
    if stride < row {
        return Err(CaptureError::BadFrame(format!(
            "YUYV frame {width}x{height}: rows of {stride} bytes, expected at least {row}"
        )));
    }
    let want = stride * (height as usize - 1) + row;
    if data.len() < want {
        return Err(CaptureError::BadFrame(format!(
            "YUYV frame {width}x{height} truncated: {} of {want} bytes",
            data.len()
        )));
    }
    let mut rgb = Vec::with_capacity(row / 2 * 3 * height as usize);
    for y in 0..height as usize {
        for q in data[y * stride..y * stride + row].chunks_exact(4) {
            rgb.extend_from_slice(&ycbcr(q[0], q[1], q[3]));
            rgb.extend_from_slice(&ycbcr(q[2], q[1], q[3]));
        }
    }
    Ok(Frame { width, height, rgb })
}

/// How a camera's buffer is encoded, for the encodings decoded here.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// Each buffer one JPEG image.
    Mjpeg,
    /// YUYV 4:2:2.
    Yuyv,
}

impl std::fmt::Display for Encoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Encoding::Mjpeg => "MJPEG",
            Encoding::Yuyv => "YUYV",
        })
    }
}

impl Encoding {
    /// One buffer of a stream negotiated at `width` x `height` with rows of
    /// `stride` bytes (ignored for MJPEG, whose images carry their size).
    pub fn decode(
        self,
        data: &[u8],
        width: u32,
        height: u32,
        stride: usize,
    ) -> Result<Frame, CaptureError> {
        match self {
            Encoding::Mjpeg => mjpeg_to_rgb(data),
            Encoding::Yuyv => yuyv_rows_to_rgb(data, width, height, stride),
        }
    }
}

/// Largest width or height [px] of an MJPEG frame that is decoded: above
/// every USB camera's (4K is 3840 x 2160), so a garbled header claiming a
/// huge picture is refused before its pixels are reserved (at most 50 MB).
pub const MAX_MJPEG_SIDE: u32 = 4096;

/// A JPEG image (one MJPEG frame) to RGB. Many USB cameras leave the
/// Huffman tables out of their frames (the MJPEG convention): the standard
/// ones are put in before decoding.
pub fn mjpeg_to_rgb(data: &[u8]) -> Result<Frame, CaptureError> {
    let bad = |what: String| {
        CaptureError::BadFrame(format!("MJPEG frame ({} bytes): {what}", data.len()))
    };
    let completed = with_standard_huffman_tables(data);
    let decoder = image::ImageReader::with_format(
        std::io::Cursor::new(completed.as_deref().unwrap_or(data)),
        image::ImageFormat::Jpeg,
    )
    .into_decoder()
    .map_err(|e| bad(e.to_string()))?;
    let (w, h) = image::ImageDecoder::dimensions(&decoder);
    if w > MAX_MJPEG_SIDE || h > MAX_MJPEG_SIDE {
        return Err(bad(format!(
            "claims {w}x{h}, more than {MAX_MJPEG_SIDE} px a side"
        )));
    }
    let img = image::DynamicImage::from_decoder(decoder).map_err(|e| bad(e.to_string()))?;
    let rgb = img.to_rgb8();
    Ok(Frame {
        width: rgb.width(),
        height: rgb.height(),
        rgb: rgb.into_raw(),
    })
}

/// Packed RGB, BGR or grey to RGB.
pub fn packed_to_rgb(
    data: &[u8],
    width: u32,
    height: u32,
    layout: Packed,
) -> Result<Frame, CaptureError> {
    let px = width as usize * height as usize;
    let bpp = if layout == Packed::Gray { 1 } else { 3 };
    if px == 0 || data.len() < px * bpp {
        return Err(CaptureError::BadFrame(format!(
            "{layout:?} frame {width}x{height}: {} of {} bytes",
            data.len(),
            px * bpp
        )));
    }
    let rgb = match layout {
        Packed::Rgb => data[..px * 3].to_vec(),
        Packed::Bgr => data[..px * 3]
            .chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect(),
        Packed::Gray => data[..px].iter().flat_map(|&g| [g, g, g]).collect(),
    };
    Ok(Frame { width, height, rgb })
}

/// Byte layout of an uncompressed frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Packed {
    /// R, G, B.
    Rgb,
    /// B, G, R.
    Bgr,
    /// One grey byte.
    Gray,
}

/// The standard Huffman tables of JPEG (ITU-T T.81, Annex K.3): for each,
/// its class and id, the number of codes of each length 1 to 16, and the
/// values in code order.
const STANDARD_TABLES: [(u8, [u8; 16], &[u8]); 4] = [
    (
        0x00,
        [0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0],
        &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11],
    ),
    (
        0x01,
        [0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0],
        &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11],
    ),
    (
        0x10,
        [0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7d],
        &[
            0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51,
            0x61, 0x07, 0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xa1, 0x08, 0x23, 0x42, 0xb1, 0xc1,
            0x15, 0x52, 0xd1, 0xf0, 0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0a, 0x16, 0x17, 0x18,
            0x19, 0x1a, 0x25, 0x26, 0x27, 0x28, 0x29, 0x2a, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39,
            0x3a, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57,
            0x58, 0x59, 0x5a, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68, 0x69, 0x6a, 0x73, 0x74, 0x75,
            0x76, 0x77, 0x78, 0x79, 0x7a, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8a, 0x92,
            0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9a, 0xa2, 0xa3, 0xa4, 0xa5, 0xa6, 0xa7,
            0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4, 0xb5, 0xb6, 0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3,
            0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca, 0xd2, 0xd3, 0xd4, 0xd5, 0xd6, 0xd7, 0xd8,
            0xd9, 0xda, 0xe1, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7, 0xe8, 0xe9, 0xea, 0xf1, 0xf2,
            0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8, 0xf9, 0xfa,
        ],
    ),
    (
        0x11,
        [0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77],
        &[
            0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07,
            0x61, 0x71, 0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xa1, 0xb1, 0xc1, 0x09,
            0x23, 0x33, 0x52, 0xf0, 0x15, 0x62, 0x72, 0xd1, 0x0a, 0x16, 0x24, 0x34, 0xe1, 0x25,
            0xf1, 0x17, 0x18, 0x19, 0x1a, 0x26, 0x27, 0x28, 0x29, 0x2a, 0x35, 0x36, 0x37, 0x38,
            0x39, 0x3a, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56,
            0x57, 0x58, 0x59, 0x5a, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68, 0x69, 0x6a, 0x73, 0x74,
            0x75, 0x76, 0x77, 0x78, 0x79, 0x7a, 0x82, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89,
            0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9a, 0xa2, 0xa3, 0xa4, 0xa5,
            0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4, 0xb5, 0xb6, 0xb7, 0xb8, 0xb9, 0xba,
            0xc2, 0xc3, 0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca, 0xd2, 0xd3, 0xd4, 0xd5, 0xd6,
            0xd7, 0xd8, 0xd9, 0xda, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7, 0xe8, 0xe9, 0xea, 0xf2,
            0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8, 0xf9, 0xfa,
        ],
    ),
];

/// The JPEG with the standard Huffman tables put in front of its scan,
/// when its header has none; `None` when it has its own (or is not a JPEG
/// whose header can be walked: the decoder then says what is wrong).
fn with_standard_huffman_tables(data: &[u8]) -> Option<Vec<u8>> {
    if data.get(..2) != Some(&[0xFF, 0xD8]) {
        return None;
    }
    let mut i = 2;
    // Each segment before the scan: 0xFF, its marker, a two-byte length.
    let scan = loop {
        let [0xFF, marker, hi, lo] = *data.get(i..i + 4)? else {
            return None;
        };
        match marker {
            0xC4 => return None,
            0xDA => break i,
            _ => i += 2 + u16::from_be_bytes([hi, lo]) as usize,
        }
    };
    let tables: usize = STANDARD_TABLES.iter().map(|(_, _, v)| 17 + v.len()).sum();
    let mut out = Vec::with_capacity(data.len() + tables + 4);
    out.extend_from_slice(&data[..scan]);
    out.extend_from_slice(&[0xFF, 0xC4]);
    out.extend_from_slice(&((tables + 2) as u16).to_be_bytes());
    for (class_id, counts, values) in STANDARD_TABLES {
        out.push(class_id);
        out.extend_from_slice(&counts);
        out.extend_from_slice(values);
    }
    out.extend_from_slice(&data[scan..]);
    Some(out)
}
