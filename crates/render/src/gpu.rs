//! Adapter and device selection; software adapters (lavapipe, llvmpipe) work.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// wgpu found no adapter at all.
    #[error(
        "no graphics adapter found (wgpu: {0}); install Mesa's Vulkan drivers (mesa-vulkan-drivers) for a software one"
    )]
    NoAdapter(String),
    /// The device could not be created.
    #[error("cannot open the graphics device: {0}")]
    Device(String),
    /// The window surface could not be created.
    #[error("cannot create the window surface: {0}")]
    Surface(String),
    /// Reading the offscreen image back failed.
    #[error("reading the image back failed: {0}")]
    Readback(String),
    /// An offscreen size the device cannot hold.
    #[error("image size {width}x{height}: {reason}")]
    Size {
        /// Requested width [px].
        width: u32,
        /// Requested height [px].
        height: u32,
        /// What the size must be.
        reason: String,
    },
}

/// One adapter, its device and queue.
#[derive(Debug)]
pub struct Gpu {
    /// The wgpu instance.
    pub instance: wgpu::Instance,
    /// The chosen adapter.
    pub adapter: wgpu::Adapter,
    /// Its device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    errors: Arc<AtomicU64>,
}

impl Gpu {
    /// Opens the best adapter, compatible with `surface` when one is given.
    /// `instance` must be the one the surface was created from.
    pub fn new(
        instance: wgpu::Instance,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<Self, RenderError> {
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: surface,
            ..Default::default()
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        log::info!(
            "graphics adapter: {} ({:?}, {:?})",
            info.name,
            info.device_type,
            info.backend
        );
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("rutsubo"),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Device(e.to_string()))?;
        let errors = Arc::new(AtomicU64::new(0));
        let count = errors.clone();
        // wgpu's default turns any validation error into a panic; a show that
        // runs for days logs it and goes on with the next frame instead.
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let n = count.fetch_add(1, Ordering::Relaxed);
            if n < 10 || n.is_power_of_two() {
                log::error!("graphics error #{}: {e}", n + 1);
            }
        }));
        Ok(Self {
            instance,
            adapter,
            device,
            queue,
            errors,
        })
    }

    /// An instance for offscreen use, on the backends `WGPU_BACKEND` names,
    /// else on the primary ones (Vulkan, Metal, DX12) and on OpenGL only
    /// where none of them gives an adapter: probing OpenGL's EGL logs driver
    /// errors even on a machine whose Vulkan works.
    pub fn headless() -> Result<Self, RenderError> {
        let instance = |backends: Option<wgpu::Backends>| {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
            if let Some(backends) = backends {
                desc.backends = backends;
            }
            wgpu::Instance::new(desc)
        };
        if std::env::var_os("WGPU_BACKEND").is_some() {
            return Self::new(instance(None), None);
        }
        Self::new(instance(Some(wgpu::Backends::PRIMARY)), None)
            .or_else(|_| Self::new(instance(Some(wgpu::Backends::all())), None))
    }

    /// Graphics errors reported by wgpu since the device was opened (logged,
    /// not fatal).
    pub fn errors(&self) -> u64 {
        self.errors.load(Ordering::Relaxed)
    }

    /// "name (type, backend)" of the adapter, for logs and reports.
    pub fn adapter_name(&self) -> String {
        let i = self.adapter.get_info();
        format!("{} ({:?}, {:?})", i.name, i.device_type, i.backend)
    }
}
