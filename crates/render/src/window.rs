//! A window surface: configure, resize, and recover from lost or outdated
//! surfaces without panicking.

use crate::pipeline::record_frame;
use crate::{
    Gpu, Instances, ParticlePipeline, RenderError, TextOverlay, UiFrame, UiLayer, ViewStyle,
};
use std::sync::Arc;
use winit::window::Window;

/// A window and its configured surface.
#[derive(Debug)]
pub struct WindowTarget {
    /// The window.
    pub window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
}

impl WindowTarget {
    /// Creates the surface, opens a compatible adapter (its device with
    /// the limits `wanted` asks, [`Gpu::with_limits`]) and configures it.
    pub fn new(
        window: Arc<Window>,
        vsync: bool,
        wanted: crate::Wanted<'_>,
    ) -> Result<(Self, Gpu), RenderError> {
        let desc =
            wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(window.clone()));
        let instance = wgpu::Instance::new(desc);
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| RenderError::Surface(e.to_string()))?;
        let gpu = Gpu::with_limits(instance, Some(&surface), wanted)?;
        let caps = surface.get_capabilities(&gpu.adapter);
        // Colours are camera sRGB values: prefer a non-sRGB format so they
        // reach the screen unchanged, as in the offscreen image.
        let format = pick_format(&caps.formats)?;
        let size = window.inner_size();
        let mut config = surface
            .get_default_config(&gpu.adapter, size.width.max(1), size.height.max(1))
            .ok_or_else(|| {
                RenderError::Surface("the adapter cannot present to this window".into())
            })?;
        config.format = format;
        config.present_mode = if vsync {
            wgpu::PresentMode::AutoVsync
        } else {
            wgpu::PresentMode::AutoNoVsync
        };
        config.desired_maximum_frame_latency = 2;
        surface.configure(&gpu.device, &config);
        Ok((
            Self {
                window,
                surface,
                config,
            },
            gpu,
        ))
    }

    /// Surface format, for the pipeline.
    pub fn format(&self) -> wgpu::TextureFormat {
        self.config.format
    }

    /// Follows a window resize; a zero size is kept until the window returns.
    pub fn resize(&mut self, gpu: &Gpu, width: u32, height: u32) {
        if width == 0 || height == 0 {
            return;
        }
        self.config.width = width;
        self.config.height = height;
        self.surface.configure(&gpu.device, &self.config);
    }

    /// Configures the surface again at the window's present size: what a
    /// lost or outdated surface needs.
    pub fn reconfigure(&mut self, gpu: &Gpu) {
        let size = self.window.inner_size();
        self.resize(gpu, size.width, size.height);
    }

    /// Draws a frame, the overlay on top when given, the egui layer on top
    /// of that when given, and presents it. Returns false when the frame was
    /// skipped (minimised, occluded, timed out, surface lost and
    /// reconfigured).
    #[allow(clippy::too_many_arguments)]
    pub fn present<'p>(
        &mut self,
        gpu: &Gpu,
        pipeline: &mut ParticlePipeline,
        overlay: Option<&mut TextOverlay>,
        tank: [f32; 2],
        style: &ViewStyle,
        particles: impl Into<Instances<'p>>,
        ui: Option<(&mut UiLayer, &UiFrame<'_>)>,
    ) -> bool {
        let size = self.window.inner_size();
        if size.width == 0 || size.height == 0 {
            return false;
        }
        // A resize whose event has not come yet: follow the window now.
        if (size.width, size.height) != (self.config.width, self.config.height) {
            self.resize(gpu, size.width, size.height);
        }
        let mut suboptimal = false;
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f) => f,
            // Still presentable; the surface may only be configured again
            // once this texture is given back.
            wgpu::CurrentSurfaceTexture::Suboptimal(f) => {
                suboptimal = true;
                f
            }
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                log::info!("surface lost or outdated: reconfiguring");
                self.reconfigure(gpu);
                return false;
            }
            other => {
                log::debug!("skipping a frame: {other:?}");
                return false;
            }
        };
        let view = frame.texture.create_view(&Default::default());
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        record_frame(
            gpu,
            &mut encoder,
            &view,
            (self.config.width, self.config.height),
            pipeline,
            overlay,
            tank,
            style,
            particles.into(),
        );
        let extra = match ui {
            Some((layer, frame)) => layer.record(
                gpu,
                &mut encoder,
                &view,
                (self.config.width, self.config.height),
                frame,
            ),
            None => Vec::new(),
        };
        gpu.queue
            .submit(extra.into_iter().chain([encoder.finish()]));
        self.window.pre_present_notify();
        gpu.queue.present(frame);
        if suboptimal {
            self.reconfigure(gpu);
        }
        true
    }
}

/// The surface format to draw in: the first non-sRGB one the surface offers
/// (colours are camera sRGB values and must reach the screen unchanged, as in
/// the offscreen image), else its first; an error when it offers none.
pub fn pick_format(formats: &[wgpu::TextureFormat]) -> Result<wgpu::TextureFormat, RenderError> {
    formats
        .iter()
        .copied()
        .find(|f| !f.is_srgb())
        .or_else(|| formats.first().copied())
        .ok_or_else(|| RenderError::Surface("the surface offers no texture format".into()))
}
