use sph_core::{Params, Solver, SolverKind, scenario};
use sph_gpu::{Compute, GpuFlip};

#[test]
fn smoke() {
    let compute = Compute::open().expect("adapter");
    eprintln!("{}", compute.describe());
    let mut params = Params::default();
    params.depth_damping.enabled = false;
    let mut particles = scenario::dam_break_with(&mut params, 2000);
    let mut cpu_particles = particles.clone();
    let mut solver = Solver::new(SolverKind::Flip);
    solver.install(SolverKind::GpuFlip, Box::new(GpuFlip::new(compute)));
    let mut cpu = Solver::new(SolverKind::Flip);
    let t = std::time::Instant::now();
    for f in 0..120 {
        let r = solver.step_frame(&mut particles, &params, 1.0 / 60.0);
        cpu.step_frame(&mut cpu_particles, &params, 1.0 / 60.0);
        if f % 20 == 0 {
            let front = particles.pos().iter().map(|p| p.x).fold(0.0, f32::max);
            let cfront = cpu_particles.pos().iter().map(|p| p.x).fold(0.0, f32::max);
            let h = particles.pos().iter().map(|p| p.y).sum::<f32>() / particles.len() as f32;
            let ch = cpu_particles.pos().iter().map(|p| p.y).sum::<f32>() / particles.len() as f32;
            eprintln!("frame {f}: {r:?} front gpu {front:.3} cpu {cfront:.3} mean y {h:.3} {ch:.3}");
        }
    }
    eprintln!("{:?} {}", t.elapsed(), solver.counters);
}
