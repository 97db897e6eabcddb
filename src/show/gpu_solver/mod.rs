//! Where `sph.solver = "auto"` and `"gpu-flip"` run: the GPU's FLIP
//! (`sph-gpu`) is installed into the solver where the adapter allows it,
//! decided once a run and said once in the log, with the reason. `auto`
//! measures both FLIPs and takes the faster ([`calibration`]).

pub mod calibration;

use calibration::Measured;
use sph_core::{Params, Solver, SolverKind};
use sph_gpu::{Compute, GpuError, GpuFlip};

/// The compute adapter, opened at the first frame that asks for it, and
/// what `auto` chose.
#[derive(Debug, Default)]
pub struct GpuSolvers {
    compute: Option<Result<Compute, GpuError>>,
    /// Whether `auto` runs on the GPU, once decided.
    auto: Option<bool>,
    /// Whether the refusal of an explicit `gpu-flip` was said.
    refused: bool,
    /// The last choice's line.
    choice: Option<String>,
    /// Whether `compute` is the renderer's device ([`Self::adopt`]).
    shared: bool,
}

/// The limits the GPU's solver needs of `adapter`, for a device the
/// renderer opens and shares ([`render::Gpu::with_limits`]); `None` where
/// the adapter lacks one.
pub fn solver_limits(adapter: &wgpu::Adapter) -> Option<wgpu::Limits> {
    Compute::limits_for(adapter).ok()
}

/// What `auto` gets from the adapter wgpu opened (its name, and both FLIPs
/// measured there or why they could not be) or from why none opened:
/// whether the GPU's FLIP runs, and the line that says so, both times in it.
pub fn auto_verdict(
    adapter: Result<(&str, Result<Measured, String>), &GpuError>,
) -> (bool, String) {
    let (name, measured) = match adapter {
        Ok(found) => found,
        Err(e) => {
            return (
                false,
                format!("simulation: flip on the CPU (sph.solver = \"auto\": {e})"),
            );
        }
    };
    let m = match measured {
        Ok(m) => m,
        Err(why) => {
            return (
                false,
                format!(
                    "simulation: flip on the CPU (sph.solver = \"auto\": gpu-flip on {name} could \
                     not be measured: {why})"
                ),
            );
        }
    };
    let earlier = if m.cached {
        "; measured on an earlier start, --recalibrate measures again"
    } else {
        ""
    };
    let n = calibration::thousands(m.particles);
    let line = if m.gpu_wins() {
        format!(
            "simulation: gpu-flip on {name} ({:.1} ms a frame against flip {:.1} ms at {n} \
             particles{earlier})",
            m.gpu_flip_ms, m.flip_ms
        )
    } else {
        format!(
            "simulation: flip on the CPU ({:.1} ms a frame against gpu-flip on {name} {:.1} ms \
             at {n} particles{earlier})",
            m.flip_ms, m.gpu_flip_ms
        )
    };
    (m.gpu_wins(), line)
}

/// What an explicit `gpu-flip` gets from the adapter wgpu opened (its name
/// and whether it is hardware) or from why none opened.
pub fn gpu_flip_verdict(adapter: Result<(&str, bool), &GpuError>) -> (bool, String) {
    match adapter {
        Ok((name, true)) => (true, format!("simulation: gpu-flip on {name}")),
        Ok((name, false)) => (
            true,
            format!(
                "simulation: gpu-flip on {name}, a software adapter: slower than \
                 sph.solver = \"flip\""
            ),
        ),
        Err(e) => (
            false,
            format!("sph.solver = \"gpu-flip\": {e}; the simulation runs flip on the CPU"),
        ),
    }
}

impl GpuSolvers {
    /// Installs the GPU's FLIP into `solver` where `params.solver` asks for
    /// it and the adapter allows it (for `auto`: where it measured faster
    /// for a show of up to `cap` particles); else leaves the CPU's method on.
    pub fn provide(&mut self, solver: &mut Solver, params: &Params, cap: usize) {
        let use_gpu = match params.solver {
            SolverKind::Auto => match self.auto {
                Some(decided) => decided,
                None => {
                    let compute = self.compute.get_or_insert_with(Compute::open);
                    let (use_gpu, line) = auto_verdict(match compute {
                        Ok(c) => Ok((&c.info.name, calibration::verdict_for(c, params, cap))),
                        Err(e) => Err(&*e),
                    });
                    log::info!("{line}");
                    self.choice = Some(line);
                    self.auto = Some(use_gpu);
                    use_gpu
                }
            },
            SolverKind::GpuFlip if solver.kind() != SolverKind::GpuFlip && !self.refused => {
                let compute = self.compute.get_or_insert_with(Compute::open);
                let adapter = match compute {
                    Ok(c) => Ok((c.info.name.as_str(), c.is_hardware())),
                    Err(e) => Err(&*e),
                };
                let (use_gpu, line) = gpu_flip_verdict(adapter);
                if use_gpu {
                    log::info!("{line}");
                } else if !std::mem::replace(&mut self.refused, true) {
                    log::warn!("{line}");
                }
                self.choice = Some(line);
                use_gpu
            }
            _ => false,
        };
        if use_gpu
            && solver.kind() != SolverKind::GpuFlip
            && let Some(Ok(compute)) = &self.compute
        {
            solver.install(SolverKind::GpuFlip, Box::new(GpuFlip::new(compute.clone())));
        }
    }

    /// Runs the GPU's solver on `compute` from now on (the renderer's
    /// device, shared): an installed one moves there, with the particles,
    /// which live on the CPU between frames.
    pub fn adopt(&mut self, compute: Compute, solver: &mut Solver) {
        log::info!(
            "simulation and drawing share one device: {}",
            compute.describe()
        );
        if solver.kind() == SolverKind::GpuFlip {
            solver.install(SolverKind::GpuFlip, Box::new(GpuFlip::new(compute.clone())));
        }
        self.compute = Some(Ok(compute));
        self.shared = true;
    }

    /// Whether the GPU's solver runs on the renderer's device, shared
    /// ([`Self::adopt`]): the renderer may then draw from its buffers.
    pub fn shared(&self) -> bool {
        self.shared
    }

    /// The device the GPU's solver runs on, once opened.
    pub fn device(&self) -> Option<&wgpu::Device> {
        match &self.compute {
            Some(Ok(c)) => Some(&c.device),
            _ => None,
        }
    }

    /// The line that said where the simulation runs and why, once `auto` or
    /// `gpu-flip` was decided.
    pub fn choice(&self) -> Option<&str> {
        self.choice.as_deref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_takes_the_faster_and_names_both_times() {
        let m = |flip_ms, gpu_flip_ms| Measured {
            flip_ms,
            gpu_flip_ms,
            particles: 20_000,
            cached: false,
        };
        let (gpu, line) = auto_verdict(Ok(("NVIDIA H100", Ok(m(7.9, 3.1)))));
        assert!(gpu, "{line}");
        assert_eq!(
            line,
            "simulation: gpu-flip on NVIDIA H100 (3.1 ms a frame against flip 7.9 ms at 20,000 \
             particles)"
        );
        let (gpu, line) = auto_verdict(Ok(("llvmpipe", Ok(m(4.0, 600.0)))));
        assert!(!gpu, "{line}");
        assert!(
            line.starts_with(
                "simulation: flip on the CPU (4.0 ms a frame against gpu-flip on llvmpipe 600.0 ms"
            ),
            "{line}"
        );
        let cached = Measured {
            cached: true,
            ..m(4.0, 600.0)
        };
        let (_, line) = auto_verdict(Ok(("llvmpipe", Ok(cached))));
        assert!(line.contains("earlier start, --recalibrate"), "{line}");
        let (gpu, line) = auto_verdict(Ok(("llvmpipe", Err("lost".into()))));
        assert!(
            !gpu && line.contains("could not be measured: lost"),
            "{line}"
        );
        let none = GpuError::NoAdapter("none".into());
        let (gpu, line) = auto_verdict(Err(&none));
        assert!(!gpu && line.contains("no graphics adapter"), "{line}");
        let (gpu, line) = gpu_flip_verdict(Ok(("llvmpipe", false)));
        assert!(gpu && line.contains("software adapter"), "{line}");
        let (gpu, line) = gpu_flip_verdict(Err(&none));
        assert!(!gpu && line.contains("runs flip on the CPU"), "{line}");
    }
}
