//! An egui layer drawn over the frame (the tuning panel): the app builds
//! the user interface with egui and hands its tessellated output here, to be
//! drawn with egui-wgpu into the frame before it is presented.

use crate::Gpu;

/// What egui produced for one frame.
#[derive(Debug)]
pub struct UiFrame<'a> {
    /// Tessellated shapes.
    pub primitives: &'a [egui::ClippedPrimitive],
    /// Font and image textures to upload or free.
    pub textures: &'a egui::TexturesDelta,
    /// Physical pixels per egui point.
    pub pixels_per_point: f32,
}

/// egui-wgpu's renderer for one surface format.
pub struct UiLayer {
    renderer: egui_wgpu::Renderer,
}

impl std::fmt::Debug for UiLayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UiLayer").finish_non_exhaustive()
    }
}

impl UiLayer {
    /// A layer that draws into targets of `format`.
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        Self {
            renderer: egui_wgpu::Renderer::new(
                device,
                format,
                egui_wgpu::RendererOptions::default(),
            ),
        }
    }

    /// Uploads what changed and records the draw of `ui` over `view`
    /// (`size` in physical pixels), keeping what is already there.
    pub fn record(
        &mut self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        view: &wgpu::TextureView,
        size: (u32, u32),
        ui: &UiFrame<'_>,
    ) -> Vec<wgpu::CommandBuffer> {
        for (id, deltas) in &ui.textures.set {
            for delta in deltas {
                self.renderer
                    .update_texture(&gpu.device, &gpu.queue, *id, delta);
            }
        }
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [size.0, size.1],
            pixels_per_point: ui.pixels_per_point,
        };
        let extra =
            self.renderer
                .update_buffers(&gpu.device, &gpu.queue, encoder, ui.primitives, &screen);
        {
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("ui"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    resolve_target: None,
                    depth_slice: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            });
            self.renderer
                .render(&mut pass.forget_lifetime(), ui.primitives, &screen);
        }
        for id in &ui.textures.free {
            self.renderer.free_texture(id);
        }
        extra
    }
}
