//! One physics suite for both FLIPs: each check runs against `flip` and
//! `gpu-flip` (on whatever adapter wgpu finds; lavapipe in CI: small tanks,
//! for correctness, not speed), and where the two are compared they are
//! held to each other tightly. A deep tank at rest and incompressible, the
//! common dam break back together, a damped dam break the same on both,
//! jelly keeping its shape and floating or sinking by density, a moving
//! solid pushing water with none left inside at any substep's end, water
//! beside a still block at rest, the same bits run after run and whenever
//! the particles come back, and a lost or hung device handing the show to
//! the CPU with every particle kept. (WCSPH, at
//! real gravity a dozen substeps a frame, has its own in sph-core.)

// Tests start from the defaults and change one thing, which reads best as
// an assignment.
#![allow(clippy::field_reassign_with_default)]

use sph_core::{
    Bounds, Coupling, Frame, KinematicSolid, Material, Params, Particles, Readback, Solver,
    SolverKind, Tank, Vec2, diagnostics, scenario,
};
use sph_gpu::{Compute, GpuFlip};
use springs::{SpringParams, Springs};

const FRAME: f32 = 1.0 / 60.0;

/// A solver running `gpu-flip` on the adapter wgpu finds first.
fn gpu_solver() -> Solver {
    let compute = Compute::open().expect("a graphics adapter (Debian: mesa-vulkan-drivers)");
    let gpu = GpuFlip::new(compute);
    assert!(
        gpu.lost().is_none(),
        "the GPU solver failed at start: {:?}",
        gpu.lost()
    );
    let mut solver = Solver::new(SolverKind::Flip);
    solver.install(SolverKind::GpuFlip, Box::new(gpu));
    solver
}

/// How a check makes a solver of the method it checks.
type MakeSolver = fn() -> Solver;

/// The methods the suite checks: each with a name and a solver of it.
fn methods() -> [(&'static str, MakeSolver); 2] {
    [
        ("flip", || Solver::new(SolverKind::Flip)),
        ("gpu-flip", gpu_solver),
    ]
}

/// Panics where `solver`, a `name` solver, did not run as one: gpu-flip
/// that fell back to the CPU shows the CPU's stages, not "gpu".
fn ran_as(name: &str, solver: &Solver) {
    if name == "gpu-flip" {
        assert!(
            solver.counters.stage("gpu") > std::time::Duration::ZERO,
            "the frames did not run on the GPU: {}",
            solver.counters
        );
    }
}

/// Hash of every particle's position and velocity bits.
fn fingerprint(p: &Particles) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for (x, v) in p.pos().iter().zip(p.vel()) {
        for bits in [x.x, x.y, v.x, v.y].map(f32::to_bits) {
            h = (h ^ bits as u64).wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

/// `solver` stepped `frames` frames.
fn run(solver: &mut Solver, p: &mut Particles, params: &Params, frames: usize) {
    for _ in 0..frames {
        solver.step_frame(p, params, FRAME);
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_deep_tank_is_incompressible_and_at_rest() {
    // The CPU test's tank (0.4 m wide, 1.3 m deep, 5,200 particles started
    // a quarter spacing off the lattice), ten seconds measured after five
    // (the CPU test measures fifty: lavapipe is slow).
    for (name, make) in methods() {
        let mut params = Params::default();
        params.depth_damping.enabled = false;
        let s = params.particle_spacing;
        params.tank.width = 0.4;
        params.tank.height = 1.95;
        let cols = (params.tank.width / s).round() as usize;
        let mut p = scenario::settled_tank_with(&mut params, cols * 130);
        scenario::jitter(&mut p, 0.25 * s, 7);
        let n = p.len();
        let mut solver = make();
        run(&mut solver, &mut p, &params, 300);
        let mut speeds = Vec::new();
        for _ in 0..10 {
            let mut sum = 0.0;
            for _ in 0..60 {
                let r = solver.step_frame(&mut p, &params, FRAME);
                assert_eq!(
                    r.substeps, 1,
                    "{name}: a tank at rest took {} substeps",
                    r.substeps
                );
                sum += diagnostics::mean_speed(&p);
            }
            speeds.push(sum / 60.0);
        }
        ran_as(name, &solver);
        assert_eq!(p.len(), n);
        let c = &solver.counters;
        assert_eq!(c.pressure_unconverged, 0, "{name}: {c}");
        let worst = speeds.iter().copied().fold(0.0, f32::max);
        eprintln!("{name}: mean speed per second: {speeds:?}; {c}");
        // 1 mm/s is a hundredth of a spacing a frame: invisible.
        assert!(worst < 1e-3, "{name}: mean speed rose to {worst:.2e} m/s");
        let (first, last): (f32, f32) = (speeds[..3].iter().sum(), speeds[7..].iter().sum());
        assert!(
            last <= first.max(3e-4),
            "{name}: speed crept up from {first:.2e} to {last:.2e} (sums over three seconds)"
        );
        let d = diagnostics::density_report(&p, &params, 2.0 * params.support_radius);
        assert!(
            d.interior_mean_error.abs() < 0.03,
            "{name}: interior density {:+.2}% off rest",
            d.interior_mean_error * 100.0
        );
        assert!(
            (d.surface / 1.3 - 1.0).abs() < 0.03,
            "{name}: surface at {:.3} m, rest height 1.3 m",
            d.surface
        );
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn the_common_dam_break_comes_back_together_and_agrees_with_the_cpu() {
    // The CPU test's dam break (4,900 particles, 2 x 2 m in a 4 x 4 m box,
    // frictionless, undamped), run on both solvers side by side.
    let mut params = Params::default();
    params.wall_friction = 1.0;
    params.depth_damping.enabled = false;
    let mut p = scenario::collapse_box(&mut params, 4900);
    let mut q = p.clone();
    let mut gpu = gpu_solver();
    let mut cpu = Solver::new(SolverKind::Flip);
    let front = |p: &Particles| p.pos().iter().map(|x| x.x).fold(0.0, f32::max);
    for frame in 1..=900 {
        gpu.step_frame(&mut p, &params, FRAME);
        cpu.step_frame(&mut q, &params, FRAME);
        // The surge's front while it crosses the floor (it reaches the far
        // wall at about 0.5 s): the flows part only later, as every
        // splash does.
        if frame == 20 || frame == 28 {
            let (g, c) = (front(&p), front(&q));
            eprintln!(
                "t = {:.2} s: front {g:.3} m on the GPU, {c:.3} m on the CPU",
                frame as f32 * FRAME
            );
            // Two cells (5.7 cm): the solvers' sums differ in rounding.
            assert!((g - c).abs() < 0.06, "fronts at {g:.3} and {c:.3} m");
        }
    }
    assert_eq!(gpu.counters.diverged, 0);
    assert_eq!(p.len(), 4900);
    eprintln!("{}", gpu.counters);
    let d = diagnostics::density_report(&p, &params, 2.0 * params.support_radius);
    let e = diagnostics::density_report(&q, &params, 2.0 * params.support_radius);
    eprintln!(
        "after 15 s: GPU interior {:+.2}%, surface {:.3} m; CPU {:+.2}%, {:.3} m",
        d.interior_mean_error * 100.0,
        d.surface,
        e.interior_mean_error * 100.0,
        e.surface
    );
    assert!(d.interior > 2500, "only {} interior particles", d.interior);
    assert!(
        d.interior_mean_error.abs() < 0.03,
        "interior density {:+.2}% off rest after 15 s",
        d.interior_mean_error * 100.0
    );
    // The settled heights agree to 2% (the water is about 1 m deep).
    assert!(
        (d.surface - e.surface).abs() < 0.02 * e.surface,
        "surface {:.3} m on the GPU, {:.3} m on the CPU",
        d.surface,
        e.surface
    );
}

/// The median of the particles' SPH densities [kg/m³], and the mean of
/// the density of their cells (the solver's own, [`Particles::density`]).
fn densities(p: &Particles, params: &Params) -> (f32, f32) {
    let mut rho = diagnostics::density_from_positions(p, params);
    rho.sort_by(f32::total_cmp);
    let cells = p.density().iter().sum::<f32>() / p.len() as f32;
    (rho[rho.len() / 2], cells)
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn the_two_flips_agree_on_a_damped_dam_break() {
    // `rutsubo simulate --scenario dam-break` at 3,000 particles, with the
    // show's depth damping, 0.4 s: the surge is crossing the floor, where
    // each solver's own physics shows and rounding has not yet parted the
    // flows. Tolerances: the front within 1 cm (a third of a cell), mean
    // speed within 5%, density within 0.5%: the median of the SPH sums and
    // the mean over the cells (the mean of the SPH sums is not a measure:
    // a few particles the surge stacks in one spot, at 4 to 5 times rest,
    // move it by percents). The undamped run agrees to a millimetre and
    // 0.3%; depth damping left out on the GPU put its front 25 cm ahead and
    // its speed 30% up.
    let mut params = Params::default();
    params.depth_damping.enabled = true;
    let mut p = scenario::dam_break_with(&mut params, 3000);
    let mut q = p.clone();
    let mut gpu = gpu_solver();
    let mut cpu = Solver::new(SolverKind::Flip);
    run(&mut gpu, &mut p, &params, 24);
    ran_as("gpu-flip", &gpu);
    // What crossed the bus: the particles back each frame (positions,
    // velocities, density and pressure: 24 bytes a particle) in one wait,
    // none for the solves; up, the particles once (positions, velocities,
    // density ratios: 20 bytes a particle), then only what the CPU changed
    // since it read them back (the dam break's CPU changes next to none:
    // fewer than a tenth of them a frame is the bound, every one of them a
    // frame would be the old traffic); the CPU's FLIP moves nothing across.
    let (bytes, waits) = (gpu.counters.bus_bytes, gpu.counters.device_waits);
    eprintln!("gpu-flip: {bytes} bytes across the bus in {waits} waits over 24 frames");
    let n = p.len() as u64;
    let (back, first) = (24 * 24 * n, 20 * n);
    assert!(bytes >= back + first, "{bytes} bytes");
    assert!(bytes < back + first + 24 * 20 * n / 10, "{bytes} bytes");
    assert_eq!(waits, 24, "one wait a frame");
    for _ in 0..24 {
        cpu.step_frame(&mut q, &params, FRAME);
    }
    assert_eq!((cpu.counters.bus_bytes, cpu.counters.device_waits), (0, 0));
    let front = |p: &Particles| p.pos().iter().map(|x| x.x).fold(0.0, f32::max);
    let (fg, fc) = (front(&p), front(&q));
    let (sg, sc) = (diagnostics::mean_speed(&p), diagnostics::mean_speed(&q));
    let ((mg, cg), (mc, cc)) = (densities(&p, &params), densities(&q, &params));
    eprintln!(
        "GPU front {fg:.4} m, speed {sg:.4} m/s, density {mg:.2} / {cg:.2}; \
         CPU {fc:.4}, {sc:.4}, {mc:.2} / {cc:.2}"
    );
    assert!((fg - fc).abs() < 0.01, "fronts at {fg:.4} and {fc:.4} m");
    assert!(
        (sg / sc - 1.0).abs() < 0.05,
        "mean speeds {sg:.4} and {sc:.4} m/s"
    );
    assert!(
        (mg / mc - 1.0).abs() < 0.005,
        "median densities {mg:.2} and {mc:.2}"
    );
    assert!(
        (cg / cc - 1.0).abs() < 0.005,
        "cells' densities {cg:.2} and {cc:.2}"
    );
}

/// A square body of `material` (side `side` particles) in a pool, with its
/// links; the tank, the particles, the body's range and the springs.
fn pool_with_body(
    params: &mut Params,
    material: Material,
) -> (Particles, std::ops::Range<usize>, Springs) {
    params.tank = Tank {
        width: 1.2,
        height: 0.9,
    };
    let s = params.particle_spacing;
    let mut p = Particles::default();
    let cols = (params.tank.width / s).floor() as usize;
    p.spawn_body(
        scenario::lattice(Vec2::splat(0.5 * s), cols, cols * 30, s),
        Material::Water,
        params.rest_density,
    );
    let body = scenario::lattice(Vec2::new(0.5, 0.45), 20, 400, s);
    let (_, range) = p.spawn_body(body, material, params.rest_density);
    let mut springs = Springs::new(SpringParams::default());
    springs.link_body(&p, range.clone(), s);
    (p, range, springs)
}

fn mean_y(p: &Particles, range: &std::ops::Range<usize>) -> f32 {
    p.pos()[range.clone()].iter().map(|x| x.y).sum::<f32>() / range.len() as f32
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn jelly_keeps_its_shape_and_floats_or_sinks_by_density() {
    for (name, make) in methods() {
        let mut ends = Vec::new();
        for density in [0.5, 2.0] {
            let mut params = Params::default();
            params.flip.jelly_density = density;
            let (mut p, range, mut springs) = pool_with_body(&mut params, Material::Jelly);
            let links = springs.links().len();
            let mut solver = make();
            for _ in 0..240 {
                solver.step(Frame::new(&mut p, &params, FRAME).coupled(&mut springs));
                springs.tear(&p);
            }
            ran_as(name, &solver);
            let strain = springs.mean_strain(&p);
            let kept = springs.links().len();
            eprintln!(
                "{name}, density {density}: body at {:.3} m, {kept} of {links} links, mean \
                 strain {strain:.3}",
                mean_y(&p, &range),
            );
            assert!(
                kept * 10 >= links * 9,
                "{name}: {kept} of {links} links left"
            );
            assert!(strain < 0.1, "{name}: mean strain {strain:.3}");
            ends.push(mean_y(&p, &range));
        }
        // The pool is 0.3 m deep: a light body rides on it, a heavy one
        // lies on the floor.
        assert!(
            ends[0] > 0.3,
            "{name}: the light body's centre at {:.3} m",
            ends[0]
        );
        assert!(
            ends[1] < 0.15,
            "{name}: the heavy body's centre at {:.3} m",
            ends[1]
        );
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn the_jelly_lattice_on_the_device_moves_as_the_springs_do() {
    // A jelly body (400 particles, 1,482 links) flung through the air
    // spinning at 5 rad/s and sheared, for 12 frames before it lands: its
    // links, strain limits and shape matching work against the spin and
    // the shear; the springs' lattice moves it on the CPU, the device's
    // under gpu-flip. The bodies agree particle by particle to a tenth of a
    // millimetre (the same arithmetic, rounded in another order; the flow
    // around them, air, adds nothing), and keep the same links.
    let mut ends = Vec::new();
    for (name, make) in methods() {
        let mut params = Params::default();
        params.tank = Tank {
            width: 1.0,
            height: 0.8,
        };
        let s = params.particle_spacing;
        let mut p = Particles::default();
        // Off the cells' edges: a lattice on them, thrown, parts the two
        // FLIPs at its first frame (noted apart).
        let centre = Vec2::new(0.3037 + 0.095, 0.4037 + 0.095);
        let body = scenario::lattice(Vec2::new(0.3037, 0.4037), 20, 400, s).map(|mut n| {
            let r = n.pos - centre;
            n.vel = Vec2::new(1.0 + 2.0 * r.y, 0.5) + 5.0 * r.perp();
            n
        });
        let (_, range) = p.spawn_body(body, Material::Jelly, params.rest_density);
        let mut springs = Springs::new(SpringParams::default());
        springs.link_body(&p, range, s);
        let mut solver = make();
        for _ in 0..12 {
            solver.step(Frame::new(&mut p, &params, FRAME).coupled(&mut springs));
            springs.tear(&p);
        }
        ran_as(name, &solver);
        let low = p.pos().iter().map(|x| x.y).fold(f32::MAX, f32::min);
        assert!(low > 0.05, "{name}: the body reached the floor");
        eprintln!(
            "{name}: {} links, mean strain {:.4}",
            springs.links().len(),
            springs.mean_strain(&p)
        );
        ends.push((p.pos().to_vec(), springs.links().len()));
    }
    let worst = ends[0]
        .0
        .iter()
        .zip(&ends[1].0)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f32::max);
    eprintln!("the two bodies' particles at most {worst:.2e} m apart");
    assert!(worst < 1e-4, "particles {worst:.2e} m apart");
    assert_eq!(ends[0].1, ends[1].1, "links kept");
}

/// A square jelly body 20 cm a side inside a pool 30 cm deep, where the
/// pool's particles would be (taken out), with its links.
fn submerged_body(params: &mut Params) -> (Particles, std::ops::Range<usize>, Springs) {
    params.tank = Tank {
        width: 1.2,
        height: 0.9,
    };
    let s = params.particle_spacing;
    let cols = (params.tank.width / s).floor() as usize;
    let pool = scenario::lattice(Vec2::splat(0.5 * s), cols, cols * 30, s);
    let inside = |x: Vec2| (0.5..0.7).contains(&x.x) && (0.05..0.25).contains(&x.y);
    let water: Vec<_> = pool.filter(|n| !inside(n.pos)).collect();
    let mut p = Particles::default();
    p.spawn_body(water, Material::Water, params.rest_density);
    let body = scenario::lattice(Vec2::new(0.5 + 0.5 * s, 0.05 + 0.5 * s), 20, 400, s);
    let (_, range) = p.spawn_body(body, Material::Jelly, params.rest_density);
    let mut springs = Springs::new(SpringParams::default());
    springs.link_body(&p, range.clone(), s);
    (p, range, springs)
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn neutral_jelly_in_water_at_rest_stays_put() {
    // As dense as the water (`flip.jelly_density` 1): 4 s later its centre
    // has moved less than 5 mm (half a spacing), on both FLIPs, and they
    // agree to 2 mm; every link is kept.
    let mut centres = Vec::new();
    for (name, make) in methods() {
        let mut params = Params::default();
        params.flip.jelly_density = 1.0;
        let (mut p, range, mut springs) = submerged_body(&mut params);
        let links = springs.links().len();
        let centre = |p: &Particles| {
            let sum = p.pos()[range.clone()]
                .iter()
                .fold(Vec2::ZERO, |a, b| a + *b);
            sum / range.len() as f32
        };
        let start = centre(&p);
        let mut solver = make();
        for _ in 0..240 {
            solver.step(Frame::new(&mut p, &params, FRAME).coupled(&mut springs));
            springs.tear(&p);
        }
        ran_as(name, &solver);
        let moved = centre(&p) - start;
        eprintln!("{name}: the neutral body moved {moved:?} m in 4 s");
        assert!(
            moved.length() < 0.005,
            "{name}: the neutral body moved {moved:?} m"
        );
        assert_eq!(springs.links().len(), links, "{name}: links torn");
        centres.push(centre(&p));
    }
    let apart = centres[0].distance(centres[1]);
    assert!(apart < 0.002, "the FLIPs' bodies {apart:.4} m apart");
}

/// A still block 10 cm wide standing on the floor of a pool 50 cm deep
/// (1 m wide), through its surface, the water where it stands taken out.
fn pool_beside_a_block(params: &mut Params) -> (Particles, KinematicSolid) {
    params.tank.width = 1.0;
    params.tank.height = 0.85;
    let (cell, cols, rows) = (0.01, 100, 85);
    let inside = |c: Vec2| (0.45..0.55).contains(&c.x) && c.y < 0.65;
    let mask: Vec<bool> = (0..cols * rows)
        .map(|k| inside(Vec2::new((k % cols) as f32 + 0.5, (k / cols) as f32 + 0.5) * cell))
        .collect();
    let mut solid = KinematicSolid::default();
    solid.set_mask(Vec2::ZERO, cell, cols, rows, &mask);
    let mut p = scenario::settled_tank(params, 0.5);
    for i in 0..p.len() {
        if (0.45..0.55).contains(&p.pos()[i].x) {
            p.mark_removed(i);
        }
    }
    p.apply_removals();
    (p, solid)
}

/// The mean current toward the block [m/s] of the water within 5 cm of
/// its sides, over the second second, after a second to settle.
fn current_toward_block(solver: &mut Solver, params: &Params) -> f32 {
    let (mut p, solid) = {
        let mut params = *params;
        pool_beside_a_block(&mut params)
    };
    let mut sum = 0.0;
    let mut count = 0usize;
    for frame in 0..120 {
        solver.step(Frame::new(&mut p, params, FRAME).around(Some(&solid)));
        if frame >= 60 {
            for (x, v) in p.pos().iter().zip(p.vel()) {
                if (0.40..0.45).contains(&x.x) {
                    sum += v.x;
                    count += 1;
                } else if (0.55..0.60).contains(&x.x) {
                    sum -= v.x;
                    count += 1;
                }
            }
        }
    }
    sum / count.max(1) as f32
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn water_open_to_the_air_beside_a_still_block_stays_at_rest() {
    let mut params = Params::default();
    params.tank.width = 1.0;
    params.tank.height = 0.85;
    let gpu = current_toward_block(&mut gpu_solver(), &params);
    let cpu = current_toward_block(&mut Solver::new(SolverKind::Flip), &params);
    eprintln!("current toward the block: GPU {gpu:.2e} m/s, CPU {cpu:.2e} m/s");
    // A weak tie on every face of the block (not only those of pockets cut
    // off from the air) lets the pool's hydrostatic pressure push a current
    // into the shadow: 1.8e-3 m/s here (the old gpu-flip); ties on the
    // pockets' faces alone leave 4e-6 (the CPU FLIP: 3e-7). The bound, a
    // tenth of a millimetre a second, lies far from both.
    for (name, current) in [("flip", cpu), ("gpu-flip", gpu)] {
        assert!(
            current < 1e-4,
            "{name}: a current of {current:.2e} m/s into the shadow"
        );
        assert!(
            current.abs() < 1e-3,
            "{name}: {current:.2e} m/s beside a still block"
        );
    }
}

/// A disc 10 cm across moving right at 0.5 m/s through water.
fn moving_disc(centre: Vec2) -> KinematicSolid {
    let (cell, cols, rows) = (0.01, 120, 60);
    let mask: Vec<bool> = (0..cols * rows)
        .map(|k| {
            let c = Vec2::new((k % cols) as f32 + 0.5, (k / cols) as f32 + 0.5) * cell;
            c.distance(centre) < 0.05
        })
        .collect();
    let mut solid = KinematicSolid::default();
    solid.set_mask(Vec2::ZERO, cell, cols, rows, &mask);
    solid.velocities_mut().fill(Vec2::new(0.5, 0.0));
    solid
}

/// A coupling of every particle that holds nothing (each moves on at its
/// velocity) and counts the particles that start a substep inside `solid`,
/// every substep of a frame after its first.
struct InsideProbe {
    all: Vec<u32>,
    solid: KinematicSolid,
    substep: usize,
    inside: usize,
}

impl Coupling for InsideProbe {
    fn coupled(&self) -> &[u32] {
        &self.all
    }

    fn advance(&mut self, pos: &mut [Vec2], vel: &mut [Vec2], _: f32, dt: f32, _: &Bounds) {
        if self.substep > 0 {
            let solid = &self.solid;
            let inside = pos
                .iter()
                .filter(|x| solid.distance(**x).is_some_and(|d| d < -1e-3));
            self.inside += inside.count();
        }
        self.substep += 1;
        for (x, v) in pos.iter_mut().zip(vel.iter()) {
            *x += *v * dt;
        }
    }
}

/// Particles that started a substep (after a frame's first) inside a disc
/// moving through a pool at 0.5 m/s, over 20 frames of 2 or more substeps.
fn inside_at_substeps(solver: &mut Solver) -> usize {
    let mut params = Params::default();
    params.tank = Tank {
        width: 1.2,
        height: 0.6,
    };
    params.flip.cfl = 0.05;
    let mut p = scenario::settled_tank(&params, 0.3);
    let mut probe = InsideProbe {
        all: (0..p.len() as u32).collect(),
        solid: KinematicSolid::default(),
        substep: 0,
        inside: 0,
    };
    for frame in 0..20 {
        let solid = moving_disc(Vec2::new(0.3 + 0.5 * frame as f32 * FRAME, 0.15));
        probe.solid = solid.clone();
        probe.substep = 0;
        let report = solver.step(
            Frame::new(&mut p, &params, FRAME)
                .coupled(&mut probe)
                .around(Some(&solid)),
        );
        assert!(report.substeps >= 2, "{} substeps", report.substeps);
    }
    probe.inside
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn every_substep_ends_with_no_particle_inside_the_moving_solid() {
    // The Method contract, which the CPU FLIP keeps: the push-out ends every
    // substep, not only the frame (a disc moving 0.5 m/s covers new water
    // every substep).
    let cpu = inside_at_substeps(&mut Solver::new(SolverKind::Flip));
    let gpu = inside_at_substeps(&mut gpu_solver());
    eprintln!("particles inside at a substep's start: CPU {cpu}, GPU {gpu}");
    assert_eq!(cpu, 0);
    assert_eq!(gpu, 0);
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_moving_solid_pushes_water_and_leaves_none_inside() {
    for (name, make) in methods() {
        let mut params = Params::default();
        params.tank = Tank {
            width: 1.2,
            height: 0.6,
        };
        let mut p = scenario::settled_tank(&params, 0.3);
        let mut solver = make();
        run(&mut solver, &mut p, &params, 30);
        let mut ahead = Vec::new();
        for frame in 0..60 {
            let centre = Vec2::new(0.3 + 0.5 * frame as f32 * FRAME, 0.15);
            let solid = moving_disc(centre);
            solver.step(Frame::new(&mut p, &params, FRAME).around(Some(&solid)));
            let inside = p
                .pos()
                .iter()
                .filter(|x| solid.distance(**x).is_some_and(|d| d < -1e-3))
                .count();
            assert_eq!(
                inside, 0,
                "{name}, frame {frame}: {inside} particles inside the solid"
            );
            // The water just ahead of the disc, on its path.
            let front: Vec<f32> = p
                .pos()
                .iter()
                .zip(p.vel())
                .filter(|(x, _)| {
                    let d = **x - centre;
                    d.x > 0.05 && d.x < 0.08 && d.y.abs() < 0.02
                })
                .map(|(_, v)| v.x)
                .collect();
            ahead.push(front.iter().sum::<f32>() / front.len().max(1) as f32);
        }
        let pushed = ahead[30..].iter().sum::<f32>() / 30.0;
        eprintln!("{name}: water ahead of the disc moves at {pushed:.3} m/s (the disc at 0.5 m/s)");
        // The water ahead is pushed along at a good part of the disc's speed
        // (it also flows round it).
        assert!(
            pushed > 0.15,
            "{name}: the water ahead moves at {pushed:.3} m/s"
        );
        ran_as(name, &solver);
        assert!(p.pos().iter().all(|x| x.is_finite()));
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn two_runs_give_the_same_bits() {
    for (name, make) in methods() {
        // Everything at once: a dam break's splash, a jelly body and its
        // springs, a moving solid.
        let runs: Vec<u64> = (0..2)
            .map(|_| {
                let mut params = Params::default();
                let (mut p, _, mut springs) = pool_with_body(&mut params, Material::Jelly);
                let mut solver = make();
                for frame in 0..90 {
                    let solid = moving_disc(Vec2::new(0.2 + 0.5 * frame as f32 * FRAME, 0.2));
                    solver.step(
                        Frame::new(&mut p, &params, FRAME)
                            .coupled(&mut springs)
                            .around(Some(&solid)),
                    );
                    springs.tear(&p);
                }
                ran_as(name, &solver);
                fingerprint(&p)
            })
            .collect();
        assert_eq!(
            runs[0], runs[1],
            "{name}: two runs of the same inputs differ"
        );
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn leaving_density_and_pressure_on_the_device_changes_nothing_else() {
    // A dam break's first frames, reading every particle's density and
    // pressure back or not: the same motion bit for bit, 8 bytes a particle
    // a frame fewer across the bus, and the densities left as they were.
    let frames = 6;
    let runs: Vec<(Particles, u64)> = [true, false]
        .into_iter()
        .map(|keep| {
            let mut params = Params::default();
            let mut p = scenario::dam_break_with(&mut params, 3000);
            let mut gpu = gpu_solver();
            gpu.keep_density_and_pressure(keep);
            run(&mut gpu, &mut p, &params, frames);
            ran_as("gpu-flip", &gpu);
            (p, gpu.counters.bus_bytes)
        })
        .collect();
    let [(kept, kept_bytes), (left, left_bytes)] = &runs[..] else {
        unreachable!("two runs")
    };
    assert_eq!(fingerprint(kept), fingerprint(left), "the same motion");
    let n = kept.len() as u64;
    assert_eq!(kept_bytes - left_bytes, 8 * n * frames as u64);
    let start = scenario::dam_break_with(&mut Params::default(), 3000);
    assert_eq!(left.density(), start.density(), "left as they were");
    assert_ne!(kept.density(), start.density(), "read back");
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn the_particles_land_the_same_whenever_they_come_back() {
    // A dam break stepped on the device three times, its readback landing
    // at each frame's end, at the next frame's start, and only when asked,
    // with particles removed and added between frames: settled, the three
    // are the same bits. Between frames the frame-late run holds what the
    // first held a frame before; the one asked sends less than half the
    // bytes (it brings the particles back twice, after the removal and at
    // the end), and neither waits more than the first.
    let mut params = Params::default();
    let start = scenario::dam_break_with(&mut params, 3000);
    let mut runs = [
        Readback::EachFrame,
        Readback::FrameLate,
        Readback::WhenAsked,
    ]
    .map(|r| {
        let mut solver = gpu_solver();
        solver.set_readback(r);
        (solver, start.clone())
    });
    let mut before = fingerprint(&start);
    for frame in 0..12 {
        for (solver, p) in &mut runs {
            solver.step_frame(p, &params, FRAME);
        }
        let late = fingerprint(&runs[1].1);
        assert_eq!(late, before, "frame {frame}: a frame late");
        for (solver, p) in &mut runs {
            if frame == 4 {
                for i in (0..p.len()).step_by(7) {
                    p.mark_removed(i);
                }
                solver.apply_removals(p);
            }
            if frame == 7 {
                let drop = (0..200).map(|k| sph_core::NewParticle {
                    pos: Vec2::new(0.8 + 0.01 * (k % 20) as f32, 0.5 + 0.01 * (k / 20) as f32),
                    vel: Vec2::new(0.0, -1.0),
                    color: [1.0; 3],
                });
                p.spawn_body(drop, Material::Water, params.rest_density);
            }
        }
        before = fingerprint(&runs[0].1);
    }
    for (solver, p) in &mut runs {
        solver.settle(p);
        ran_as("gpu-flip", solver);
    }
    let [(each, first), (late, _), (asked, _)] = &runs;
    for (name, (solver, p)) in [("frame-late", &runs[1]), ("asked", &runs[2])] {
        assert_eq!(p.len(), first.len(), "{name}: the same particles");
        assert_eq!(fingerprint(p), fingerprint(first), "{name}: the same bits");
        assert_eq!(p.density(), first.density(), "{name}: the same densities");
        let c = &solver.counters;
        eprintln!("{name}: {} waits, {} bytes", c.device_waits, c.bus_bytes);
    }
    let c = &each.counters;
    eprintln!(
        "each frame: {} waits, {} bytes",
        c.device_waits, c.bus_bytes
    );
    assert!(late.counters.device_waits <= c.device_waits);
    assert!(asked.counters.device_waits <= c.device_waits);
    assert!(2 * asked.counters.bus_bytes < c.bus_bytes);
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_method_replaced_with_a_frame_on_its_way_lands_it_first() {
    // gpu-flip's frames landing a frame late, then the config asks for the
    // CPU's FLIP: the frame still on its way lands before the CPU's first
    // frame, as when the particles were settled first.
    let runs: Vec<u64> = [false, true]
        .into_iter()
        .map(|settled| {
            let mut params = Params::default();
            let mut p = scenario::dam_break_with(&mut params, 2000);
            let mut solver = gpu_solver();
            solver.set_readback(Readback::FrameLate);
            run(&mut solver, &mut p, &params, 5);
            ran_as("gpu-flip", &solver);
            if settled {
                solver.settle(&mut p);
            }
            params.solver = SolverKind::Flip;
            run(&mut solver, &mut p, &params, 1);
            assert_eq!(solver.kind(), SolverKind::Flip);
            fingerprint(&p)
        })
        .collect();
    assert_eq!(runs[0], runs[1], "the frame on its way was lost");
}

/// A GPU FLIP running a dam break of 1,500 particles, for the tests of
/// its hand-over to the CPU.
struct Handover {
    gpu: GpuFlip,
    params: Params,
    p: Particles,
    counters: sph_core::Counters,
}

impl Handover {
    /// `frames` frames run on `compute`'s device, which is still in use.
    fn start(compute: Compute, frames: usize) -> Self {
        let mut params = Params::default();
        params.wall_friction = 1.0;
        let p = scenario::dam_break_with(&mut params, 1500);
        let mut run = Self {
            gpu: GpuFlip::new(compute),
            params,
            p,
            counters: sph_core::Counters::default(),
        };
        run.step(frames);
        assert!(run.gpu.lost().is_none());
        run
    }

    fn step(&mut self, frames: usize) {
        use sph_core::Method;
        for _ in 0..frames {
            let frame = Frame::new(&mut self.p, &self.params, FRAME);
            self.gpu.step_frame(frame, &mut self.counters);
        }
    }

    /// `frames` more frames, after which every particle is there, moved
    /// (by the CPU) and finite.
    fn goes_on_on_the_cpu(&mut self, frames: usize) {
        let (n, before) = (self.p.len(), fingerprint(&self.p));
        self.step(frames);
        let p = &self.p;
        assert_eq!(p.len(), n, "particles lost with the device");
        assert_ne!(fingerprint(p), before, "the CPU did not take over");
        assert!(p.pos().iter().all(|x| x.is_finite()) && p.vel().iter().all(|v| v.is_finite()));
        assert_eq!(self.counters.diverged, 0);
    }
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_lost_device_hands_the_frames_to_the_cpu_with_every_particle() {
    let compute = Compute::open().expect("an adapter");
    let device = compute.device.clone();
    let mut run = Handover::start(compute, 10);
    // What a driver reset does to the device.
    device.destroy();
    run.goes_on_on_the_cpu(30);
    let lost = run.gpu.lost().expect("the loss noticed");
    eprintln!("{lost}");
}

#[test]
#[cfg_attr(
    rutsubo_no_gpu,
    ignore = "needs a graphics driver (Debian: mesa-vulkan-drivers, libvulkan1)"
)]
fn a_hung_device_hands_the_frames_to_the_cpu_with_every_particle() {
    let mut run = Handover::start(Compute::open().expect("an adapter"), 5);
    // A device that does not answer within the watchdog is taken as hung:
    // with a watchdog of a millisecond, the frame in flight (tens of
    // milliseconds on lavapipe) outlasts it.
    run.gpu.set_watchdog(std::time::Duration::from_millis(1));
    run.step(1);
    let hung = run.gpu.lost().expect("the hang noticed");
    eprintln!("{hung}");
    assert!(matches!(hung, sph_gpu::GpuError::Hung(_)), "{hung}");
    run.goes_on_on_the_cpu(20);
}
