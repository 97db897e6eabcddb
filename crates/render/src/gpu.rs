//! Adapter and device selection; software adapters (lavapipe, llvmpipe) work.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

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

/// What a device must offer beyond drawing, asked of the chosen adapter:
/// the limits to request (what the GPU's solver needs where it shares the
/// device), or `None` where the adapter cannot give them.
pub type Wanted<'a> = &'a dyn Fn(&wgpu::Adapter) -> Option<wgpu::Limits>;

/// A listener of the device's errors besides the renderer's log.
pub type ErrorListener = Arc<dyn Fn(&wgpu::Error) + Send + Sync>;

/// Who else hears of the device's errors (a solver that shares it).
#[derive(Clone, Default)]
struct Listeners(Arc<Mutex<Vec<ErrorListener>>>);

impl std::fmt::Debug for Listeners {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map(|l| l.len()).unwrap_or(0);
        write!(f, "{n} error listeners")
    }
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
    listeners: Listeners,
    drawing: wgpu::Limits,
}

impl Gpu {
    /// Opens the best adapter, compatible with `surface` when one is given.
    /// `instance` must be the one the surface was created from.
    pub fn new(
        instance: wgpu::Instance,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<Self, RenderError> {
        Self::with_limits(instance, surface, &|_| None)
    }

    /// [`Self::new`], the device opened with the limits `wanted` asks of
    /// the adapter where it gives them (else with drawing's own, and the
    /// log says so).
    pub fn with_limits(
        instance: wgpu::Instance,
        surface: Option<&wgpu::Surface<'_>>,
        wanted: Wanted<'_>,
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
        let open = |required_limits| {
            pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
                label: Some("rutsubo"),
                required_limits,
                ..Default::default()
            }))
        };
        let own = wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits());
        let opened = match wanted(&adapter) {
            Some(limits) => open(limits).or_else(|e| {
                log::info!("the graphics device draws only ({e}): the GPU's solver opens its own");
                open(own.clone())
            }),
            None => open(own.clone()),
        };
        let (device, queue) = opened.map_err(|e| RenderError::Device(e.to_string()))?;
        let errors = Arc::new(AtomicU64::new(0));
        let listeners = Listeners::default();
        let (count, others) = (errors.clone(), listeners.clone());
        // wgpu's default turns any validation error into a panic; a show that
        // runs for days logs it and goes on with the next frame instead.
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let n = count.fetch_add(1, Ordering::Relaxed);
            if n < 10 || n.is_power_of_two() {
                log::error!("graphics error #{}: {e}", n + 1);
            }
            let others = others.0.lock().map(|l| l.clone()).unwrap_or_default();
            for listener in others {
                listener(&e);
            }
        }));
        Ok(Self {
            instance,
            adapter,
            device,
            queue,
            errors,
            listeners,
            drawing: own,
        })
    }

    /// An instance for offscreen use, on the backends `WGPU_BACKEND` names,
    /// else on the primary ones (Vulkan, Metal, DX12) and on OpenGL only
    /// where none of them gives an adapter: probing OpenGL's EGL logs driver
    /// errors even on a machine whose Vulkan works.
    pub fn headless() -> Result<Self, RenderError> {
        Self::headless_with_limits(&|_| None)
    }

    /// [`Self::headless`] with the limits `wanted` asks ([`Self::with_limits`]).
    pub fn headless_with_limits(wanted: Wanted<'_>) -> Result<Self, RenderError> {
        let instance = |backends: Option<wgpu::Backends>| {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
            if let Some(backends) = backends {
                desc.backends = backends;
            }
            wgpu::Instance::new(desc)
        };
        if std::env::var_os("WGPU_BACKEND").is_some() {
            return Self::with_limits(instance(None), None, wanted);
        }
        Self::with_limits(instance(Some(wgpu::Backends::PRIMARY)), None, wanted)
            .or_else(|_| Self::with_limits(instance(Some(wgpu::Backends::all())), None, wanted))
    }

    /// Hands every later graphics error to `listener` as well (a solver
    /// sharing the device, which stops at its first).
    pub fn on_error(&self, listener: ErrorListener) {
        if let Ok(mut l) = self.listeners.0.lock() {
            l.push(listener);
        }
    }

    /// The limits drawing keeps to (a device shared with the solver may
    /// allow more): what an offscreen target and its readback may take.
    pub fn drawing_limits(&self) -> &wgpu::Limits {
        &self.drawing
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
