//! The particle pipeline: the frame's instances (two streams, positions and
//! looks: `instances.rs`), drawn in the style the view names: hexagons (one
//! mesh, a draw call a span of instances), liquid (a field splatted at half
//! resolution, then one full-screen pass; see `liquid.rs`) or picture (the
//! liquid, and the visitors' pictures on their bodies' triangles over it;
//! `pictures.rs`).

use crate::buffers::Uniform;
use crate::instances::{Instances, LOOK_LAYOUT, POSITION_LAYOUT, Streams};
use crate::liquid::{Liquid, field_size};
use crate::pictures::{PictureMesh, PictureSlot, Pictures};
use crate::style::DrawStyle;
use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

/// One particle to draw.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ParticleInstance {
    /// Centre in tank coordinates [m], y up.
    pub pos: [f32; 2],
    /// Circumradius of the hexagon [m].
    pub radius: f32,
    /// sRGB-encoded colour, RGBA8. The alpha byte is the instance's weight
    /// in the liquid style's water: 255 for a particle, 0 for what is drawn
    /// as a hexagon in every style (the visitor's shadow). Drawn colours are
    /// opaque either way.
    pub color: [u8; 4],
}

/// How the tank is framed.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ViewStyle {
    /// Inside of the tank, RGBA 0..1.
    pub background: [f32; 4],
    /// Outside the tank (letterbox bars), RGBA 0..1.
    pub margin: [f32; 4],
    /// Tank outline colour, RGBA 0..1.
    pub outline: [f32; 4],
    /// Outline width [m]; 0 draws none.
    pub outline_width: f32,
    /// How the particles are drawn.
    pub style: DrawStyle,
    /// The liquid style's surface highlight: how far the water's rim is
    /// lightened towards white, 0 (none) ..= 1.
    pub highlight: f32,
}

impl Default for ViewStyle {
    fn default() -> Self {
        Self {
            background: [0.02, 0.02, 0.05, 1.0],
            margin: [0.0, 0.0, 0.0, 1.0],
            outline: [0.35, 0.35, 0.4, 1.0],
            outline_width: 0.01,
            style: DrawStyle::default(),
            highlight: 0.25,
        }
    }
}

/// The liquid style's bump radius in instance radii: with the show's
/// hexagons (0.62 particle spacings) two spacings, wide enough that a
/// pool's field has no holes where FLIP's particles lie unevenly.
const SPLAT_RADII: f32 = 3.2;

/// Where the water's soft edge starts and ends, in field weight: a lone
/// particle (weight 1 at its centre) still shows as a drop about a spacing
/// across, while the inside of a pool (about 4) is water throughout.
const EDGE: (f32, f32) = (0.45, 0.9);

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct ViewUniform {
    scale: [f32; 2],
    offset: [f32; 2],
    background: [f32; 4],
    outline: [f32; 4],
    tank: [f32; 2],
    outline_width: f32,
    solids_only: f32,
    liquid: [f32; 4],
    screen: [f32; 4],
}

/// Flat-topped unit hexagon as six triangles around the centre.
fn hexagon() -> Vec<[f32; 2]> {
    let corner = |k: usize| {
        let a = std::f32::consts::PI / 3.0 * k as f32;
        [a.cos(), a.sin()]
    };
    (0..6)
        .flat_map(|k| [[0.0, 0.0], corner(k), corner(k + 1)])
        .collect()
}

/// The pipelines and their buffers.
#[derive(Debug)]
pub struct ParticlePipeline {
    hex: wgpu::RenderPipeline,
    rect: wgpu::RenderPipeline,
    mesh: wgpu::Buffer,
    streams: Streams,
    uniform: Uniform,
    liquid: Liquid,
    pictures: Pictures,
    /// Bytes of the view's constants written so far.
    written: u64,
    /// Format of the targets this pipeline draws into.
    pub format: wgpu::TextureFormat,
}

const INITIAL_CAPACITY: usize = 4096;

impl ParticlePipeline {
    /// Builds the pipeline for targets of `format`.
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("particles.wgsl"),
            source: wgpu::ShaderSource::Wgsl(
                include_str!("../../../assets/shaders/particles.wgsl").into(),
            ),
        });
        let uniform = Uniform::new(device, "view", std::mem::size_of::<ViewUniform>() as u64);
        let layout = uniform.pipeline_layout(device, "particles");
        let targets = [Some(wgpu::ColorTargetState {
            format,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let make = |label, entry, buffers: &[Option<wgpu::VertexBufferLayout<'_>>]| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: None,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let hex_layouts = [
            Some(wgpu::VertexBufferLayout {
                array_stride: 8,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x2],
            }),
            Some(POSITION_LAYOUT),
            Some(LOOK_LAYOUT),
        ];
        let hex = make("hexagons", "vs_hex", &hex_layouts);
        let liquid = Liquid::new(device, &shader, &uniform, format);
        let pictures = Pictures::new(device, &shader, &uniform, format);
        let rect = make("tank", "vs_rect", &[]);
        let mesh = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("hexagon"),
            contents: bytemuck::cast_slice(&hexagon()),
            usage: wgpu::BufferUsages::VERTEX,
        });
        Self {
            hex,
            rect,
            mesh,
            streams: Streams::new(device, INITIAL_CAPACITY),
            uniform,
            liquid,
            pictures,
            written: 0,
            format,
        }
    }

    /// The pictures the `picture` style draws from the next frame on: the
    /// atlas (`size` pixels) with its slots (uploaded only when a slot's
    /// generation changed) and the bodies' triangles over the particles
    /// (uploaded only when the mesh's generation changed).
    pub fn set_pictures(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        size: (u32, u32),
        slots: &[PictureSlot<'_>],
        mesh: PictureMesh<'_>,
    ) {
        self.pictures.set(device, queue, size, slots, mesh);
    }

    /// Instances the buffer holds before it must grow.
    pub fn capacity(&self) -> usize {
        self.streams.capacity()
    }

    /// Bytes the drawing wrote to the device so far: the instances (their
    /// positions but those on the device, their looks where they changed),
    /// the view's constants, the pictures and their triangles (the frame's
    /// own readback, where it is read back, is not in it).
    pub fn bytes_written(&self) -> u64 {
        self.streams.written() + self.written + self.pictures.written()
    }

    /// Records the tank and `particles` into `target` (of `size` pixels),
    /// letterboxed to keep the tank's aspect.
    #[allow(clippy::too_many_arguments)]
    pub fn draw(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        size: (u32, u32),
        tank: [f32; 2],
        style: &ViewStyle,
        particles: Instances<'_>,
    ) {
        let spans = self.streams.upload(device, queue, particles);
        let view = view_uniform(size, tank, style);
        self.written += std::mem::size_of_val(&view) as u64;
        queue.write_buffer(&self.uniform.buffer, 0, bytemuck::bytes_of(&view));
        let layers = style.style.layers();
        if layers.liquid {
            self.liquid
                .splat(device, encoder, size, &self.uniform, &spans);
        }
        let [r, g, b, a] = style.margin.map(f64::from);
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("tank"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            ..Default::default()
        });
        pass.set_bind_group(0, &self.uniform.bind_group, &[]);
        pass.set_pipeline(&self.rect);
        let first = if style.outline_width > 0.0 { 0 } else { 1 };
        pass.draw(0..6, first..2);
        for span in spans.iter() {
            pass.set_pipeline(&self.hex);
            pass.set_vertex_buffer(0, self.mesh.slice(..));
            pass.set_vertex_buffer(1, span.positions);
            pass.set_vertex_buffer(2, span.looks);
            pass.draw(0..18, 0..span.count);
        }
        if layers.liquid {
            self.liquid.composite(&mut pass, &self.uniform);
        }
        if layers.pictures {
            self.pictures.draw(&mut pass, &self.uniform, &spans);
        }
    }
}

/// Records the tank, the particles and (when given) the overlay on top into
/// `target` of `size` pixels: what every target (window, offscreen) draws.
#[allow(clippy::too_many_arguments)]
pub(crate) fn record_frame(
    gpu: &crate::Gpu,
    encoder: &mut wgpu::CommandEncoder,
    target: &wgpu::TextureView,
    size: (u32, u32),
    pipeline: &mut ParticlePipeline,
    overlay: Option<&mut crate::TextOverlay>,
    tank: [f32; 2],
    style: &ViewStyle,
    particles: Instances<'_>,
) {
    let (device, queue) = (&gpu.device, &gpu.queue);
    pipeline.draw(device, queue, encoder, target, size, tank, style, particles);
    if let Some(overlay) = overlay {
        overlay.draw(device, queue, encoder, target, size);
    }
}

/// Letterbox: the largest scale that fits the tank in the target, centred.
fn view_uniform(size: (u32, u32), tank: [f32; 2], style: &ViewStyle) -> ViewUniform {
    let (w, h) = (size.0.max(1) as f32, size.1.max(1) as f32);
    let s = (w / tank[0]).min(h / tank[1]);
    let (ox, oy) = ((w - tank[0] * s) * 0.5, (h - tank[1] * s) * 0.5);
    ViewUniform {
        scale: [2.0 * s / w, 2.0 * s / h],
        offset: [2.0 * ox / w - 1.0, 2.0 * oy / h - 1.0],
        background: style.background,
        outline: style.outline,
        tank,
        outline_width: style.outline_width,
        solids_only: f32::from(u8::from(style.style.layers().liquid)),
        liquid: [SPLAT_RADII, EDGE.0, EDGE.1, style.highlight],
        screen: {
            let (fw, fh) = field_size(size);
            [w, h, fw as f32, fh as f32]
        },
    }
}
