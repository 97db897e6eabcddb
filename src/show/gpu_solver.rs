//! Where `sph.solver = "auto"` and `"gpu-flip"` run: the GPU's FLIP
//! (`sph-gpu`) is installed into the solver where the adapter allows it,
//! decided once a run and said once in the log, with the reason.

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
}

/// What `auto` or an explicit `gpu-flip` gets from the adapter wgpu opened
/// (its description and whether it is hardware) or from why none opened:
/// whether the GPU's FLIP runs, and the line that says so.
pub fn verdict(wanted: SolverKind, adapter: Result<(&str, bool), &GpuError>) -> (bool, String) {
    match (wanted, adapter) {
        (SolverKind::Auto, Ok((name, true))) => (
            true,
            format!("simulation: gpu-flip on {name} (sph.solver = \"auto\": a hardware GPU)"),
        ),
        (SolverKind::Auto, Ok((name, false))) => (
            false,
            format!(
                "simulation: flip on the CPU (sph.solver = \"auto\": the adapter {name} renders \
                 in software, slower than the CPU's FLIP; \"gpu-flip\" runs on it anyway)"
            ),
        ),
        (SolverKind::Auto, Err(e)) => (
            false,
            format!("simulation: flip on the CPU (sph.solver = \"auto\": {e})"),
        ),
        (_, Ok((name, hardware))) => (
            true,
            if hardware {
                format!("simulation: gpu-flip on {name}")
            } else {
                format!(
                    "simulation: gpu-flip on {name}, a software adapter: slower than \
                     sph.solver = \"flip\""
                )
            },
        ),
        (_, Err(e)) => (
            false,
            format!("sph.solver = \"gpu-flip\": {e}; the simulation runs flip on the CPU"),
        ),
    }
}

impl GpuSolvers {
    /// Installs the GPU's FLIP into `solver` where `params.solver` asks for
    /// it and the adapter allows it; else leaves the CPU's method on.
    pub fn provide(&mut self, solver: &mut Solver, params: &Params) {
        let wanted = params.solver;
        let use_gpu = match wanted {
            SolverKind::Auto => match self.auto {
                Some(decided) => decided,
                None => {
                    let (use_gpu, line) = verdict(wanted, self.adapter());
                    log::info!("{line}");
                    self.choice = Some(line);
                    self.auto = Some(use_gpu);
                    use_gpu
                }
            },
            SolverKind::GpuFlip if solver.kind() != SolverKind::GpuFlip && !self.refused => {
                let (use_gpu, line) = verdict(wanted, self.adapter());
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

    /// The line that said where the simulation runs and why, once `auto` or
    /// `gpu-flip` was decided.
    pub fn choice(&self) -> Option<&str> {
        self.choice.as_deref()
    }

    /// The adapter, opened the first time.
    fn adapter(&mut self) -> Result<(&str, bool), &GpuError> {
        let compute = self.compute.get_or_insert_with(Compute::open);
        match compute {
            Ok(c) => Ok((c.info.name.as_str(), c.is_hardware())),
            Err(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_takes_a_hardware_gpu_and_says_why_it_takes_the_cpu_otherwise() {
        let (gpu, line) = verdict(SolverKind::Auto, Ok(("NVIDIA H100", true)));
        assert!(gpu && line.contains("gpu-flip on NVIDIA H100"), "{line}");
        let (gpu, line) = verdict(SolverKind::Auto, Ok(("llvmpipe", false)));
        assert!(
            !gpu && line.contains("flip on the CPU") && line.contains("software"),
            "{line}"
        );
        let none = GpuError::NoAdapter("none".into());
        let (gpu, line) = verdict(SolverKind::Auto, Err(&none));
        assert!(!gpu && line.contains("no graphics adapter"), "{line}");
        let (gpu, line) = verdict(SolverKind::GpuFlip, Ok(("llvmpipe", false)));
        assert!(gpu && line.contains("software adapter"), "{line}");
        let (gpu, line) = verdict(SolverKind::GpuFlip, Err(&none));
        assert!(!gpu && line.contains("runs flip on the CPU"), "{line}");
    }
}
