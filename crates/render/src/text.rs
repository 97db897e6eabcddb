//! The on-screen overlay: a few lines of text (fps, particle count, mode,
//! source, timings) in a public-domain 8x8 bitmap font, drawn over the
//! picture in one instanced draw. No font files, no texture atlas: each run of
//! lit pixels in a glyph row is one rectangle.

use crate::buffers::{InstanceBuffer, Uniform};
use bytemuck::{Pod, Zeroable};

/// One rectangle in pixels (x, y from the top-left corner, width, height).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct TextRect {
    /// x, y, width, height [px].
    pub rect: [f32; 4],
    /// RGBA8, alpha-blended.
    pub color: [u8; 4],
}

/// Colour of the text.
pub const TEXT_COLOR: [u8; 4] = [235, 235, 235, 255];
/// Colour of the translucent box behind the text.
pub const BOX_COLOR: [u8; 4] = [0, 0, 0, 170];

/// Lays out `lines` from the top-left corner with glyphs of `scale` pixels per
/// font pixel: the box first, then the glyph runs. Characters outside ASCII
/// are drawn as `?`.
pub fn layout(lines: &[&str], scale: u32) -> Vec<TextRect> {
    let s = scale.max(1) as f32;
    let (margin, pad, advance, line_height) = (4.0 * s, 3.0 * s, 8.0 * s, 10.0 * s);
    let widest = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let mut rects = Vec::new();
    if widest == 0 {
        return rects;
    }
    rects.push(TextRect {
        rect: [
            margin - pad,
            margin - pad,
            widest as f32 * advance + 2.0 * pad,
            lines.len() as f32 * line_height - 2.0 * s + 2.0 * pad,
        ],
        color: BOX_COLOR,
    });
    for (row, line) in lines.iter().enumerate() {
        let top = margin + row as f32 * line_height;
        for (col, ch) in line.chars().enumerate() {
            let code = if ch.is_ascii() {
                ch as usize
            } else {
                '?' as usize
            };
            let glyph = font8x8::legacy::BASIC_LEGACY[code];
            let left = margin + col as f32 * advance;
            for (y, bits) in glyph.iter().enumerate() {
                // Bit 0 is the leftmost pixel; merge runs of set bits.
                let mut x = 0;
                while x < 8 {
                    if bits & (1 << x) == 0 {
                        x += 1;
                        continue;
                    }
                    let start = x;
                    while x < 8 && bits & (1 << x) != 0 {
                        x += 1;
                    }
                    rects.push(TextRect {
                        rect: [
                            left + start as f32 * s,
                            top + y as f32 * s,
                            (x - start) as f32 * s,
                            s,
                        ],
                        color: TEXT_COLOR,
                    });
                }
            }
        }
    }
    rects
}

/// The overlay's pipeline and its instance buffer.
#[derive(Debug)]
pub struct TextOverlay {
    pipeline: wgpu::RenderPipeline,
    instances: InstanceBuffer<TextRect>,
    rects: Vec<TextRect>,
    uniform: Uniform,
}

impl TextOverlay {
    /// Builds the pipeline for targets of `format`.
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("text.wgsl"),
            source: wgpu::ShaderSource::Wgsl(
                include_str!("../../../assets/shaders/text.wgsl").into(),
            ),
        });
        let uniform = Uniform::new(device, "screen", 16);
        let layout = uniform.pipeline_layout(device, "text");
        let buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<TextRect>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &wgpu::vertex_attr_array![0 => Float32x4, 1 => Unorm8x4],
        })];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("text"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &buffers,
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        Self {
            pipeline,
            instances: InstanceBuffer::new(device, "text rectangles", 4096),
            rects: Vec::new(),
            uniform,
        }
    }

    /// Sets the text to draw; no lines hides the overlay.
    pub fn set_text(&mut self, lines: &[&str], scale: u32) {
        self.rects = layout(lines, scale);
    }

    /// Records the overlay over what `target` (of `size` pixels) holds.
    pub fn draw(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        size: (u32, u32),
    ) {
        if self.rects.is_empty() {
            return;
        }
        self.instances.write(device, queue, &self.rects);
        let screen = [size.0.max(1) as f32, size.1.max(1) as f32, 0.0, 0.0];
        queue.write_buffer(&self.uniform.buffer, 0, bytemuck::cast_slice(&screen));
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("overlay"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Load,
                    store: wgpu::StoreOp::Store,
                },
            })],
            ..Default::default()
        });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.uniform.bind_group, &[]);
        pass.set_vertex_buffer(0, self.instances.buffer.slice(..));
        pass.draw(0..6, 0..self.rects.len() as u32);
    }
}
