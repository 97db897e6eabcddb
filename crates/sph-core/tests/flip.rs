//! FLIP's physics at real gravity, with tolerances and why: a deep tank at
//! rest is incompressible and still, a violent flow comes back together.
//! Density is measured from particle positions (`diagnostics`), so the grid
//! the solver works on cannot flatter itself.

// Tests start from the defaults and change one thing, which reads best as
// an assignment.
#![allow(clippy::field_reassign_with_default)]

use sph_core::{Params, Particles, Solver, SolverKind, diagnostics, scenario};

const FRAME: f32 = 1.0 / 60.0;

/// A tank 0.4 m wide filled 1.3 m deep (5,200 particles at 1 cm), started
/// disordered (every particle moved by up to a quarter spacing), as water
/// poured in is never a lattice. Depth damping is off: FLIP's rest must not
/// lean on it.
fn deep_tank() -> (Params, Particles) {
    let mut params = Params::default();
    params.depth_damping.enabled = false;
    assert_eq!(Solver::for_params(&params).kind(), SolverKind::Flip);
    assert_eq!(params.gravity.y, -9.81);
    let s = params.particle_spacing;
    params.tank.width = 0.4;
    params.tank.height = 1.95;
    let cols = (params.tank.width / s).round() as usize;
    let mut particles = scenario::settled_tank_with(&mut params, cols * 130);
    scenario::jitter(&mut particles, 0.25 * s, 7);
    (params, particles)
}

#[test]
fn a_deep_tank_at_real_gravity_is_incompressible_and_stays_at_rest() {
    let (params, mut particles) = deep_tank();
    let n = particles.len();
    let mut solver = Solver::for_params(&params);
    for _ in 0..600 {
        solver.step_frame(&mut particles, &params, FRAME);
    }
    // Mean speed of each of the next 50 seconds.
    let mut speeds = Vec::new();
    for _ in 0..50 {
        let mut sum = 0.0;
        for _ in 0..60 {
            let r = solver.step_frame(&mut particles, &params, FRAME);
            // At rest the step follows the flow: one substep a frame.
            assert_eq!(r.substeps, 1, "a tank at rest took {} substeps", r.substeps);
            sum += diagnostics::mean_speed(&particles);
        }
        speeds.push(sum / 60.0);
    }
    assert_eq!(particles.len(), n);
    // 1 mm/s is a hundredth of a particle spacing a frame: invisible.
    let worst = speeds.iter().copied().fold(0.0, f32::max);
    eprintln!(
        "mean speed per second: worst {worst:.2e} m/s, first {:.2e}, last {:.2e}",
        speeds[0], speeds[49]
    );
    assert!(
        worst < 1e-3,
        "mean speed rose to {worst:.2e} m/s: {speeds:?}"
    );
    // No jitter creeping up: the last ten seconds no livelier than the first.
    let first: f32 = speeds[..10].iter().sum();
    let last: f32 = speeds[40..].iter().sum();
    assert!(
        last <= first.max(1e-4 * 10.0),
        "speed crept up from {first:.2e} to {last:.2e} (sums over ten seconds)"
    );
    let d = diagnostics::density_report(&particles, &params, 2.0 * params.support_radius);
    // The bar: compression (mean density and surface height) within
    // 3% of rest at real gravity, where WCSPH at k = 50 would compress ~25%.
    assert!(
        d.interior_mean_error.abs() < 0.03,
        "interior density {:+.2}% off rest",
        d.interior_mean_error * 100.0
    );
    let rest_height = 1.3;
    assert!(
        (d.surface / rest_height - 1.0).abs() < 0.03,
        "surface at {:.3} m, rest height {rest_height} m",
        d.surface
    );
    // No clumps: separation keeps every interior particle below +10%.
    assert!(
        d.interior_max_error < 0.10,
        "an interior particle reads {:+.1}% over rest",
        d.interior_max_error * 100.0
    );
}

#[test]
fn the_common_dam_break_comes_back_together() {
    // 4,900 particles, a 2 x 2 m block in a 4 x 4 m box, frictionless,
    // undamped: WCSPH with clamped pressure leaves a gas 29% under rest here.
    let mut params = Params::default();
    params.wall_friction = 1.0;
    params.depth_damping.enabled = false;
    let mut particles = scenario::collapse_box(&mut params, 4900);
    let mut solver = Solver::for_params(&params);
    for _ in 0..900 {
        solver.step_frame(&mut particles, &params, FRAME);
    }
    assert_eq!(solver.counters.diverged, 0);
    let d = diagnostics::density_report(&particles, &params, 2.0 * params.support_radius);
    // Interior: more than two support radii from the walls and the surface.
    assert!(
        d.interior > 2500,
        "only {} interior particles: the water did not pool",
        d.interior
    );
    assert!(
        d.interior_mean_error.abs() < 0.03,
        "interior density {:+.2}% off rest after 15 s",
        d.interior_mean_error * 100.0
    );
    // Pooled: 4,900 particles at 2.9 cm cover 4 m to about 1 m deep.
    assert!(
        d.surface < 1.4,
        "mean surface at {:.2} m: the water has not come down",
        d.surface
    );
}

#[test]
fn substeps_follow_the_flow_not_the_speed_of_sound() {
    let mut params = Params::default();
    let mut particles = scenario::falling_block(&mut params, 2000);
    let mut solver = Solver::for_params(&params);
    let first = solver.step_frame(&mut particles, &params, FRAME);
    assert_eq!(first.substeps, 1, "a block at rest needs one substep");
    let cell = params.flip.cell_size * params.particle_spacing;
    let mut total = 0;
    for f in 0..90 {
        let fastest = particles
            .vel()
            .iter()
            .map(|v| v.length())
            .fold(0.0, f32::max);
        let r = solver.step_frame(&mut particles, &params, FRAME);
        // No more substeps than moving the fastest particle (plus what
        // gravity adds in the frame) `flip.cfl` cells each asks for.
        let travel = (fastest + 9.81 * FRAME) * FRAME / (params.flip.cfl * cell);
        assert!(
            r.substeps as f32 <= travel.ceil().max(1.0),
            "frame {f}: {} substeps for a fastest particle of {fastest:.2} m/s",
            r.substeps
        );
        total += r.substeps;
    }
    // WCSPH at k = 50 takes 12-13 a frame even at rest.
    assert!(total < 90 * 8, "{total} substeps in 90 frames");
}
