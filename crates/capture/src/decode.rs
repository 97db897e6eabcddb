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

/// YUYV 4:2:2 (Y0 U Y1 V per pixel pair) to RGB.
pub fn yuyv_to_rgb(data: &[u8], width: u32, height: u32) -> Result<Frame, CaptureError> {
    if width == 0 || height == 0 || !width.is_multiple_of(2) {
        return Err(CaptureError::BadFrame(format!(
            "YUYV frame {width}x{height}: width must be even and non-zero"
        )));
    }
    let want = width as usize * height as usize * 2;
    if data.len() < want {
        return Err(CaptureError::BadFrame(format!(
            "YUYV frame {width}x{height} truncated: {} of {want} bytes",
            data.len()
        )));
    }
    let mut rgb = Vec::with_capacity(want / 2 * 3);
    for q in data[..want].chunks_exact(4) {
        rgb.extend_from_slice(&ycbcr(q[0], q[1], q[3]));
        rgb.extend_from_slice(&ycbcr(q[2], q[1], q[3]));
    }
    Ok(Frame { width, height, rgb })
}

/// A JPEG image (one MJPEG frame) to RGB.
pub fn mjpeg_to_rgb(data: &[u8]) -> Result<Frame, CaptureError> {
    let img = image::load_from_memory_with_format(data, image::ImageFormat::Jpeg)
        .map_err(|e| CaptureError::BadFrame(format!("MJPEG frame ({} bytes): {e}", data.len())))?;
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
