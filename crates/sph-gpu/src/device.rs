//! The compute device: an adapter chosen for FLIP, the limits it needs, and
//! the flag that says the device was lost or failed.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Why the GPU solver cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GpuError {
    /// wgpu found no adapter.
    #[error("no graphics adapter found ({0})")]
    NoAdapter(String),
    /// The adapter lacks a limit the solver needs.
    #[error("the adapter {adapter} allows {limit} = {has}, the GPU solver needs {needs}")]
    Limit {
        /// "name (type, backend)" of the adapter.
        adapter: String,
        /// The limit's name in wgpu.
        limit: &'static str,
        /// What the adapter allows.
        has: u64,
        /// What the solver needs.
        needs: u64,
    },
    /// The device could not be opened.
    #[error("cannot open the compute device: {0}")]
    Device(String),
    /// The device was lost (a driver reset) or reported an error.
    #[error("the compute device was lost or failed: {0}")]
    Lost(String),
    /// A wait for the device outlasted the watchdog ([`crate::WATCHDOG`]).
    #[error("the compute device did not answer in {0:?}: taken as hung")]
    Hung(std::time::Duration),
}

/// Whether an adapter of this type is a hardware GPU: software rasterisers
/// (lavapipe, llvmpipe, WARP) report `Cpu`, and run compute shaders slower
/// than the CPU solver.
pub fn hardware(device_type: wgpu::DeviceType) -> bool {
    matches!(
        device_type,
        wgpu::DeviceType::DiscreteGpu
            | wgpu::DeviceType::IntegratedGpu
            | wgpu::DeviceType::VirtualGpu
    )
}

/// Storage buffers one kernel binds at most (the pressure solve's).
const STORAGE_BUFFERS: u32 = 14;

/// `Err` naming the first limit of `has` (an adapter's, named `adapter`)
/// below what the solver needs.
pub fn check_limits(adapter: &str, has: &wgpu::Limits) -> Result<(), GpuError> {
    let needs: [(&'static str, u64, u64); 4] = [
        (
            "max_storage_buffers_per_shader_stage",
            has.max_storage_buffers_per_shader_stage.into(),
            STORAGE_BUFFERS.into(),
        ),
        (
            "max_compute_invocations_per_workgroup",
            has.max_compute_invocations_per_workgroup.into(),
            256,
        ),
        (
            "max_compute_workgroup_size_x",
            has.max_compute_workgroup_size_x.into(),
            256,
        ),
        (
            "max_compute_workgroup_storage_size",
            has.max_compute_workgroup_storage_size.into(),
            WORKGROUP_STORAGE,
        ),
    ];
    for (limit, has, needs) in needs {
        if has < needs {
            return Err(GpuError::Limit {
                adapter: adapter.to_string(),
                limit,
                has,
                needs,
            });
        }
    }
    Ok(())
}

/// Workgroup memory a kernel uses at most [bytes] (the pressure solve's
/// reductions: two arrays of 256 and two of 16 floats).
const WORKGROUP_STORAGE: u64 = 2 * 4 * (256 + 16);

/// An adapter's device and queue for the solver, and whether it still works.
#[derive(Debug, Clone)]
pub struct Compute {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What the adapter says of itself.
    pub info: wgpu::AdapterInfo,
    failed: Arc<AtomicBool>,
    reason: Arc<std::sync::Mutex<String>>,
}

impl Compute {
    /// Opens the preferred adapter of the primary backends (then of all),
    /// hardware or not: the caller decides with [`hardware`] whether to use
    /// it. Refused with the limit named where the adapter lacks one.
    pub fn open() -> Result<Self, GpuError> {
        let instance = |backends: wgpu::Backends| {
            let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
            if std::env::var_os("WGPU_BACKEND").is_none() {
                desc.backends = backends;
            }
            wgpu::Instance::new(desc)
        };
        let request = |instance: &wgpu::Instance| {
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                ..Default::default()
            }))
        };
        let adapter = match request(&instance(wgpu::Backends::PRIMARY)) {
            Ok(a) => a,
            Err(_) => request(&instance(wgpu::Backends::all()))
                .map_err(|e| GpuError::NoAdapter(e.to_string()))?,
        };
        Self::on(&adapter)
    }

    /// Opens a device on `adapter` with the limits the solver needs.
    pub fn on(adapter: &wgpu::Adapter) -> Result<Self, GpuError> {
        let limits = Self::limits_for(adapter)?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("rutsubo compute"),
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        let compute = Self::shared(device, queue, adapter.get_info())?;
        // A validation or out-of-memory error would panic by default; the
        // solver hands its frames to the CPU instead.
        let listener = compute.error_listener();
        compute
            .device
            .on_uncaptured_error(Arc::new(move |e: wgpu::Error| listener(&e)));
        Ok(compute)
    }

    /// The limits the solver needs of `adapter` (drawing's own among
    /// them): refused with the limit named where the adapter lacks one.
    pub fn limits_for(adapter: &wgpu::Adapter) -> Result<wgpu::Limits, GpuError> {
        let info = adapter.get_info();
        let name = format!("{} ({:?}, {:?})", info.name, info.device_type, info.backend);
        let has = adapter.limits();
        let mut limits = wgpu::Limits::downlevel_defaults().using_resolution(has.clone());
        check_limits(&name, &has)?;
        limits.max_storage_buffers_per_shader_stage = STORAGE_BUFFERS;
        limits.max_compute_invocations_per_workgroup = 256;
        limits.max_compute_workgroup_size_x = 256;
        limits.max_compute_workgroup_storage_size =
            limits.max_compute_workgroup_storage_size.max(2048);
        limits.max_storage_buffer_binding_size = has.max_storage_buffer_binding_size;
        limits.max_buffer_size = has.max_buffer_size;
        limits.max_compute_workgroups_per_dimension = has.max_compute_workgroups_per_dimension;
        Ok(limits)
    }

    /// The solver on a device opened elsewhere (the renderer's: one device
    /// for simulation and drawing) with at least [`Self::limits_for`]'s
    /// limits; refused with the limit named where it has less. Its errors
    /// stop the solver where its owner hands them to
    /// [`Self::error_listener`]; a lost device stops it in any case.
    pub fn shared(
        device: wgpu::Device,
        queue: wgpu::Queue,
        info: wgpu::AdapterInfo,
    ) -> Result<Self, GpuError> {
        let name = format!("{} ({:?}, {:?})", info.name, info.device_type, info.backend);
        check_limits(&name, &device.limits())?;
        let failed = Arc::new(AtomicBool::new(false));
        let reason = Arc::new(std::sync::Mutex::new(String::new()));
        let (flag, why) = (failed.clone(), reason.clone());
        device.set_device_lost_callback(move |r, message| {
            flag.store(true, Ordering::SeqCst);
            *why.lock().unwrap_or_else(|e| e.into_inner()) = format!("lost ({r:?}): {message}");
        });
        Ok(Self {
            device,
            queue,
            info,
            failed,
            reason,
        })
    }

    /// What marks the solver failed at a device error (the first error
    /// is the cause; later ones follow from it).
    pub fn error_listener(&self) -> Arc<dyn Fn(&wgpu::Error) + Send + Sync> {
        let (flag, why) = (self.failed.clone(), self.reason.clone());
        Arc::new(move |e: &wgpu::Error| {
            if !flag.swap(true, Ordering::SeqCst) {
                *why.lock().unwrap_or_else(|e| e.into_inner()) = e.to_string();
            }
        })
    }

    /// "name (type, backend)" of the adapter.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.info.name, self.info.device_type, self.info.backend
        )
    }

    /// Whether the adapter is a hardware GPU ([`hardware`]).
    pub fn is_hardware(&self) -> bool {
        hardware(self.info.device_type)
    }

    /// `Err` once the device was lost or reported an error.
    pub fn check(&self) -> Result<(), GpuError> {
        if self.failed.load(Ordering::SeqCst) {
            let why = self
                .reason
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .clone();
            return Err(GpuError::Lost(why));
        }
        Ok(())
    }

    /// Marks the device failed with `why` (a wait or a mapping that failed).
    pub(crate) fn fail(&self, why: String) {
        *self.reason.lock().unwrap_or_else(|e| e.into_inner()) = why;
        self.failed.store(true, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A GPU that offers WebGL 2's limits lacks storage buffers in compute:
    /// refused at start, the limit named.
    #[test]
    fn an_adapter_without_the_limits_is_refused_with_the_limit_named() {
        let e = check_limits(
            "old (IntegratedGpu, Gl)",
            &wgpu::Limits::downlevel_webgl2_defaults(),
        )
        .unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("max_storage_buffers_per_shader_stage"),
            "{text}"
        );
        assert!(text.contains("old (IntegratedGpu, Gl)"), "{text}");
        let enough = wgpu::Limits {
            max_storage_buffers_per_shader_stage: STORAGE_BUFFERS,
            ..Default::default()
        };
        assert_eq!(check_limits("fine", &enough), Ok(()));
        assert!(hardware(wgpu::DeviceType::DiscreteGpu) && !hardware(wgpu::DeviceType::Cpu));
    }
}
