//! An offscreen target with readback to an RGBA image (row padding handled).

use crate::pipeline::record_frame;
use crate::{Gpu, Instances, ParticlePipeline, RenderError, TextOverlay, ViewStyle};
use std::time::Duration;

/// How long a readback waits for the device before it gives up: far
/// longer than a frame of a device that works takes (lavapipe draws the
/// largest in a fraction of a second), so that `render` and the soak end
/// with an error naming the hang instead of standing still.
pub const READBACK_PATIENCE: Duration = Duration::from_secs(10);

/// Offscreen colour target of a fixed size.
#[derive(Debug)]
pub struct Offscreen {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    readback: wgpu::Buffer,
    size: (u32, u32),
    padded_row: u32,
    /// How long a readback waits ([`READBACK_PATIENCE`] unless set).
    patience: Duration,
}

/// Format of offscreen targets: plain RGBA8, so colours pass through exactly.
pub const OFFSCREEN_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

impl Offscreen {
    /// A `width` x `height` target, or an error naming the size when the
    /// device cannot hold it (texture side or readback buffer too large).
    pub fn try_new(gpu: &Gpu, width: u32, height: u32) -> Result<Self, RenderError> {
        Self::check_size(gpu, width, height)?;
        Ok(Self::new(gpu, width, height))
    }

    /// Whether `gpu` can hold a `width` x `height` target and its readback.
    pub fn check_size(gpu: &Gpu, width: u32, height: u32) -> Result<(), RenderError> {
        let limits = gpu.drawing_limits();
        let bad = |reason: String| {
            Err(RenderError::Size {
                width,
                height,
                reason,
            })
        };
        let side = limits.max_texture_dimension_2d;
        if width == 0 || height == 0 || width > side || height > side {
            return bad(format!(
                "each side must lie in 1..={side} px on this device"
            ));
        }
        let row = (width as u64 * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as u64);
        if row * height as u64 > limits.max_buffer_size {
            return bad(format!(
                "the readback would need {} MB, more than this device's {} MB",
                (row * height as u64) >> 20,
                limits.max_buffer_size >> 20
            ));
        }
        Ok(())
    }

    /// A `width` x `height` target (sizes the device cannot hold fail in
    /// wgpu: check them with [`Self::check_size`] or use [`Self::try_new`]).
    pub fn new(gpu: &Gpu, width: u32, height: u32) -> Self {
        let (width, height) = (width.max(1), height.max(1));
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("offscreen"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: OFFSCREEN_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let padded_row = (width * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let readback = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded_row as u64 * height as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        Self {
            texture,
            view,
            readback,
            size: (width, height),
            padded_row,
            patience: READBACK_PATIENCE,
        }
    }

    /// Size in pixels.
    pub fn size(&self) -> (u32, u32) {
        self.size
    }

    /// A pipeline for this target's format.
    pub fn pipeline(gpu: &Gpu) -> ParticlePipeline {
        ParticlePipeline::new(&gpu.device, OFFSCREEN_FORMAT)
    }

    /// An overlay for this target's format.
    pub fn overlay(gpu: &Gpu) -> TextOverlay {
        TextOverlay::new(&gpu.device, OFFSCREEN_FORMAT)
    }

    /// How long a readback waits for the device before it fails as hung.
    /// A target whose readback failed so is not used again.
    pub fn set_patience(&mut self, patience: Duration) {
        self.patience = patience;
    }

    /// Draws and reads the image back.
    pub fn render<'p>(
        &self,
        gpu: &Gpu,
        pipeline: &mut ParticlePipeline,
        tank: [f32; 2],
        style: &ViewStyle,
        particles: impl Into<Instances<'p>>,
    ) -> Result<image::RgbaImage, RenderError> {
        self.render_with_overlay(gpu, pipeline, None, tank, style, particles)
    }

    /// Draws, adds the overlay on top, and reads the image back.
    pub fn render_with_overlay<'p>(
        &self,
        gpu: &Gpu,
        pipeline: &mut ParticlePipeline,
        overlay: Option<&mut TextOverlay>,
        tank: [f32; 2],
        style: &ViewStyle,
        particles: impl Into<Instances<'p>>,
    ) -> Result<image::RgbaImage, RenderError> {
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        record_frame(
            gpu,
            &mut encoder,
            &self.view,
            self.size,
            pipeline,
            overlay,
            tank,
            style,
            particles.into(),
        );
        let (w, h) = self.size;
        encoder.copy_texture_to_buffer(
            self.texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        gpu.queue.submit([encoder.finish()]);
        let slice = self.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        let wait = wgpu::PollType::Wait {
            submission_index: None,
            timeout: Some(self.patience),
        };
        gpu.device.poll(wait).map_err(|e| match e {
            wgpu::PollError::Timeout => RenderError::Readback(format!(
                "the device did not answer in {:?}: taken as hung",
                self.patience
            )),
            e => RenderError::Readback(e.to_string()),
        })?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut pixels = Vec::with_capacity((w * h * 4) as usize);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            for row in data.chunks_exact(self.padded_row as usize) {
                pixels.extend_from_slice(&row[..(w * 4) as usize]);
            }
        }
        self.readback.unmap();
        image::RgbaImage::from_raw(w, h, pixels)
            .ok_or_else(|| RenderError::Readback("size mismatch".into()))
    }
}
