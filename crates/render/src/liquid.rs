//! The `liquid` style: the particles splatted into a field at half the
//! target's resolution (colour and weight added up, each particle a smooth
//! bump), then one full-screen pass that turns the field into water with a
//! soft edge. Colours are the weighted mean of the particles that meet at a
//! pixel, brought back to the mean saturation of those particles, so water of
//! two bodies mixes like paint instead of fading to grey.

use crate::buffers::{Uniform, linear_sampler};
use crate::instances::{LOOK_LAYOUT, POSITION_LAYOUT, Spans};

/// Format of both field targets: blendable, and enough range and precision
/// for sums of a few dozen bumps.
const FIELD_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;

/// The field's textures at one size, and the bind group that reads them.
#[derive(Debug)]
struct Field {
    size: (u32, u32),
    /// Σ w·colour (rgb), Σ w (a).
    color: wgpu::TextureView,
    /// Σ w·saturation (r).
    saturation: wgpu::TextureView,
    bind_group: wgpu::BindGroup,
}

/// The splat and composite pipelines and the field they share.
#[derive(Debug)]
pub(crate) struct Liquid {
    splat: wgpu::RenderPipeline,
    composite: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    field: Option<Field>,
}

/// The field's size for a target of `size`: half of it, rounded up.
pub(crate) fn field_size(size: (u32, u32)) -> (u32, u32) {
    (size.0.div_ceil(2).max(1), size.1.div_ceil(2).max(1))
}

impl Liquid {
    /// Pipelines for targets of `format`, reading the view uniform
    /// (`uniform`, group 0) and the field (group 1).
    pub fn new(
        device: &wgpu::Device,
        shader: &wgpu::ShaderModule,
        uniform: &Uniform,
        format: wgpu::TextureFormat,
    ) -> Self {
        let layout = field_layout(device);
        let splat = splat_pipeline(device, shader, uniform);
        let composite = composite_pipeline(device, shader, uniform, &layout, format);
        let sampler = linear_sampler(device, "liquid field");
        Self {
            splat,
            composite,
            layout,
            sampler,
            field: None,
        }
    }

    /// The field for a target of `size`, made anew when the size changed.
    fn field(&mut self, device: &wgpu::Device, size: (u32, u32)) -> &Field {
        let size = field_size(size);
        if self.field.as_ref().is_none_or(|f| f.size != size) {
            let view = |label| {
                device
                    .create_texture(&wgpu::TextureDescriptor {
                        label: Some(label),
                        size: wgpu::Extent3d {
                            width: size.0,
                            height: size.1,
                            depth_or_array_layers: 1,
                        },
                        mip_level_count: 1,
                        sample_count: 1,
                        dimension: wgpu::TextureDimension::D2,
                        format: FIELD_FORMAT,
                        usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                            | wgpu::TextureUsages::TEXTURE_BINDING,
                        view_formats: &[],
                    })
                    .create_view(&Default::default())
            };
            let (color, saturation) = (view("liquid colour"), view("liquid saturation"));
            let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("liquid field"),
                layout: &self.layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&color),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::TextureView(&saturation),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: wgpu::BindingResource::Sampler(&self.sampler),
                    },
                ],
            });
            self.field = Some(Field {
                size,
                color,
                saturation,
                bind_group,
            });
        }
        self.field.as_ref().expect("made above")
    }

    /// Splats the instances of `spans` (those of weight 0 are left out)
    /// into the field for a target of `size`.
    pub fn splat(
        &mut self,
        device: &wgpu::Device,
        encoder: &mut wgpu::CommandEncoder,
        size: (u32, u32),
        uniform: &Uniform,
        spans: &Spans<'_>,
    ) {
        let field = self.field(device, size);
        let clear = |view| {
            Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("liquid splat"),
            color_attachments: &[clear(&field.color), clear(&field.saturation)],
            ..Default::default()
        });
        pass.set_pipeline(&self.splat);
        pass.set_bind_group(0, &uniform.bind_group, &[]);
        for span in spans.iter() {
            pass.set_vertex_buffer(0, span.positions);
            pass.set_vertex_buffer(1, span.looks);
            pass.draw(0..6, 0..span.count);
        }
    }

    /// Draws the water of the field [`Self::splat`] filled into `pass`.
    pub fn composite(&self, pass: &mut wgpu::RenderPass<'_>, uniform: &Uniform) {
        let Some(field) = &self.field else {
            return;
        };
        pass.set_pipeline(&self.composite);
        pass.set_bind_group(0, &uniform.bind_group, &[]);
        pass.set_bind_group(1, &field.bind_group, &[]);
        pass.draw(0..3, 0..1);
    }
}

/// The field's bind group layout: its two textures and their sampler, read
/// by the composite's fragments.
fn field_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let texture = |binding| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    };
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("liquid field"),
        entries: &[
            texture(0),
            texture(1),
            wgpu::BindGroupLayoutEntry {
                binding: 2,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
        ],
    })
}

/// The splat: each instance a bump added into both field targets.
fn splat_pipeline(
    device: &wgpu::Device,
    shader: &wgpu::ShaderModule,
    uniform: &Uniform,
) -> wgpu::RenderPipeline {
    let layout = uniform.pipeline_layout(device, "liquid splat");
    let add = wgpu::BlendComponent {
        src_factor: wgpu::BlendFactor::One,
        dst_factor: wgpu::BlendFactor::One,
        operation: wgpu::BlendOperation::Add,
    };
    let field_target = Some(wgpu::ColorTargetState {
        format: FIELD_FORMAT,
        blend: Some(wgpu::BlendState {
            color: add,
            alpha: add,
        }),
        write_mask: wgpu::ColorWrites::ALL,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("liquid splat"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs_splat"),
            compilation_options: Default::default(),
            buffers: &[Some(POSITION_LAYOUT), Some(LOOK_LAYOUT)],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some("fs_splat"),
            compilation_options: Default::default(),
            targets: &[field_target.clone(), field_target],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The composite: one full-screen pass turning the field into water over
/// the tank on targets of `format`; the target's alpha stays as it is.
fn composite_pipeline(
    device: &wgpu::Device,
    shader: &wgpu::ShaderModule,
    uniform: &Uniform,
    field: &wgpu::BindGroupLayout,
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("liquid composite"),
        bind_group_layouts: &[Some(&uniform.layout), Some(field)],
        immediate_size: 0,
    });
    let over = wgpu::BlendState {
        color: wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::SrcAlpha,
            dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
            operation: wgpu::BlendOperation::Add,
        },
        alpha: wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::Zero,
            dst_factor: wgpu::BlendFactor::One,
            operation: wgpu::BlendOperation::Add,
        },
    };
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("liquid composite"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs_screen"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some("fs_liquid"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend: Some(over),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}
