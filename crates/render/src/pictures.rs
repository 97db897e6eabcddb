//! The `picture` style's bodies: triangles over the particles, each corner
//! a particle (where the frame's instances put it) at its place in a
//! picture atlas (one texture of equal slots, a visitor's picture each),
//! drawn over the liquid. The atlas is uploaded a slot at a time, only when
//! a slot's picture changed, and the triangles only when they change: a
//! frame moves them by moving the particles.

use crate::buffers::{InstanceBuffer, Uniform, linear_sampler};
use crate::instances::Spans;

/// The picture triangles over the particles of the frame's instances.
#[derive(Clone, Copy, Debug, Default)]
pub struct PictureMesh<'a> {
    /// Changes whenever `uv` or `corners` change: they are uploaded only
    /// then.
    pub generation: u64,
    /// Where particle 0 is among the instances drawn (those before it are
    /// the shadow's).
    pub first: u32,
    /// Each particle's place in the atlas, 0..1 across and down, by
    /// particle index.
    pub uv: &'a [[f32; 2]],
    /// Three particle indices a triangle.
    pub corners: &'a [u32],
}

/// A picture in one slot of the atlas.
#[derive(Clone, Copy, Debug)]
pub struct PictureSlot<'a> {
    /// The slot's index.
    pub index: usize,
    /// Where the picture goes [px]: left, top, width, height.
    pub rect: [u32; 4],
    /// Changes whenever the slot gets another picture.
    pub generation: u64,
    /// The picture, RGBA8 premultiplied by alpha (black where alpha is 0),
    /// `rect[2] * rect[3] * 4` bytes.
    pub rgba: &'a [u8],
}

/// The atlas texture and the pipeline that draws from it.
#[derive(Debug)]
pub(crate) struct Pictures {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    atlas: Option<Atlas>,
    uv: InstanceBuffer<[f32; 2]>,
    corners: InstanceBuffer<u32>,
    /// The corners drawn, the mesh generation uploaded and particle 0's
    /// instance.
    count: u32,
    generation: Option<u64>,
    first: u32,
    /// Picture bytes written into the atlas so far.
    written: u64,
}

#[derive(Debug)]
struct Atlas {
    texture: wgpu::Texture,
    size: (u32, u32),
    bind_group: wgpu::BindGroup,
    /// The generation each slot's upload had.
    uploaded: Vec<u64>,
}

impl Pictures {
    /// The pipeline for targets of `format`, reading the view uniform
    /// (`uniform`, group 0) and the atlas (group 1).
    pub fn new(
        device: &wgpu::Device,
        shader: &wgpu::ShaderModule,
        uniform: &Uniform,
        format: wgpu::TextureFormat,
    ) -> Self {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("picture atlas"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("pictures"),
            bind_group_layouts: &[Some(&uniform.layout), Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("pictures"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: shader,
                entry_point: Some("vs_picture"),
                compilation_options: Default::default(),
                // A corner's particle: its instance's centre, and its place.
                buffers: &[
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<[f32; 2]>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &wgpu::vertex_attr_array![0 => Float32x2],
                    }),
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<[f32; 2]>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &wgpu::vertex_attr_array![1 => Float32x2],
                    }),
                ],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: shader,
                entry_point: Some("fs_picture"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        // Pictures are shrunk to fit their slot and drawn about that size:
        // linear filtering without mipmaps is enough.
        let sampler = linear_sampler(device, "picture atlas");
        Self {
            pipeline,
            layout,
            sampler,
            atlas: None,
            uv: InstanceBuffer::new(device, "picture places", 1024),
            corners: InstanceBuffer::new(device, "picture triangles", 3 * 1024),
            count: 0,
            generation: None,
            first: 0,
            written: 0,
        }
    }

    /// Takes the atlas (of `size` pixels; made anew when that changes) with
    /// the slots whose picture changed uploaded, and the triangles to draw
    /// (uploaded when their generation changed).
    pub fn set(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        size: (u32, u32),
        slots: &[PictureSlot<'_>],
        mesh: PictureMesh<'_>,
    ) {
        let size = (size.0.max(1), size.1.max(1));
        if self.atlas.as_ref().is_none_or(|a| a.size != size) {
            self.atlas = Some(self.make_atlas(device, size));
        }
        let atlas = self.atlas.as_mut().expect("made above");
        for slot in slots {
            let [x, y, w, h] = slot.rect;
            let fits =
                x + w <= size.0 && y + h <= size.1 && slot.rgba.len() == (w * h * 4) as usize;
            if !fits || w == 0 || h == 0 {
                continue;
            }
            if atlas.uploaded.len() <= slot.index {
                atlas.uploaded.resize(slot.index + 1, 0);
            }
            if atlas.uploaded[slot.index] == slot.generation {
                continue;
            }
            atlas.uploaded[slot.index] = slot.generation;
            self.written += slot.rgba.len() as u64;
            queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &atlas.texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d { x, y, z: 0 },
                    aspect: wgpu::TextureAspect::All,
                },
                slot.rgba,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(w * 4),
                    rows_per_image: Some(h),
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
            );
        }
        if self.generation != Some(mesh.generation) {
            self.generation = Some(mesh.generation);
            self.uv.write(device, queue, mesh.uv);
            self.corners.write(device, queue, mesh.corners);
            self.count = mesh.corners.len() as u32;
        }
        self.first = mesh.first;
    }

    /// Bytes written to the device so far: pictures and triangles.
    pub fn written(&self) -> u64 {
        self.written + self.uv.written + self.corners.written
    }

    fn make_atlas(&self, device: &wgpu::Device, size: (u32, u32)) -> Atlas {
        // The particles' colours pass through unconverted (the targets are
        // not sRGB), so the pictures' bytes do too.
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("picture atlas"),
            size: wgpu::Extent3d {
                width: size.0,
                height: size.1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("picture atlas"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        });
        Atlas {
            texture,
            size,
            bind_group,
            uploaded: Vec::new(),
        }
    }

    /// Draws the triangles [`Self::set`] took into `pass`, over the
    /// particles of the frame's instances, whose positions `spans` hold.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, uniform: &Uniform, spans: &Spans<'_>) {
        let Some(atlas) = &self.atlas else {
            return;
        };
        // The particles' positions from particle 0 on; none to hang the
        // triangles on where the instances are of another tank.
        let first = self.first;
        let Some(span) = spans
            .iter()
            .find(|s| (s.first..s.first + s.count).contains(&first))
        else {
            return;
        };
        if self.count == 0 {
            return;
        }
        let skip = u64::from(first - span.first) * std::mem::size_of::<[f32; 2]>() as u64;
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &uniform.bind_group, &[]);
        pass.set_bind_group(1, &atlas.bind_group, &[]);
        pass.set_vertex_buffer(0, span.positions.slice(skip..));
        pass.set_vertex_buffer(1, self.uv.buffer.slice(..));
        pass.set_index_buffer(self.corners.buffer.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.count, 0, 0..1);
    }
}
