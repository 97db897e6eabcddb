//! The optimised passes against plain references: WCSPH's vectorised density
//! and force loops against an O(n²) sum of the kernel functions (eqs. 2-5),
//! and the shared substep planner and depth damping against their rules.

use sph_core::passes::{damping_factor, plan_substeps};
use sph_core::solvers::wcsph::Wcsph;
use sph_core::{DepthDamping, Kernels, NewParticle, Params, Particles, Vec2};

/// A disordered cloud of `n` particles about 1.2 spacings apart, with a
/// swirl, from a fixed seed.
fn cloud(params: &Params, n: usize) -> Particles {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let s = params.particle_spacing;
    let side = (n as f32).sqrt().ceil() as usize;
    let mut p = Particles::default();
    let it: Vec<NewParticle> = (0..n)
        .map(|k| {
            let base = Vec2::new(0.3 + (k % side) as f32, 0.3 + (k / side) as f32) * 0.9 * s;
            let pos = Vec2::new(0.3, 0.3) + base + Vec2::new(next() - 0.5, next() - 0.5) * 0.6 * s;
            NewParticle {
                pos,
                vel: Vec2::new(next() - 0.5, next() - 0.5),
                color: [1.0; 3],
            }
        })
        .collect();
    p.spawn_body(it, sph_core::Material::Water, params.rest_density);
    p
}

fn params() -> Params {
    let mut params = Params::paper_wcsph();
    // The reference has no walls: keep the cloud away from them and count
    // no wall density.
    params.wcsph.wall_compensation = false;
    params.tank.width = 1.0;
    params.tank.height = 1.0;
    params
}

#[test]
fn vectorised_density_and_forces_match_a_brute_force_sum_of_the_kernels() {
    let params = params();
    let mut particles = cloud(&params, 900);
    let n = particles.len();
    let mass = params.particle_mass();
    let kern = Kernels::new(params.support_radius, params.kernel_norm);
    let mut wcsph = Wcsph::default();
    wcsph.load(&particles);
    wcsph.neighbour_stage(&params);
    wcsph.density_stage(&params, mass);
    wcsph.force_stage(&params, mass);
    wcsph.store(&mut particles);

    let (pos, vel) = (particles.pos(), particles.vel());
    // eq. (2): ρ_i = Σ_j m W(r_ij), the particle itself included.
    let rho: Vec<f64> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| (mass * kern.poly6((pos[i] - pos[j]).length())) as f64)
                .sum()
        })
        .collect();
    // eq. (3), negative pressure clamped as configured.
    let k = params.wcsph.pressure_stiffness as f64;
    let p: Vec<f64> = rho
        .iter()
        .map(|r| (k * (r - params.rest_density as f64)).max(0.0))
        .collect();
    let worst_rho = particles
        .density()
        .iter()
        .zip(&rho)
        .map(|(got, want)| (*got as f64 - want).abs() / want)
        .fold(0.0f64, f64::max);
    // f32 sums of ~12 terms in another order: a few ulps.
    assert!(worst_rho < 1e-5, "density off by {worst_rho:e} (relative)");

    // eqs. (4)-(5) in the symmetric form (the printed 1/2 dropped, see
    // `PressureForm`), plus gravity.
    let mu = params.wcsph.viscosity as f64;
    let acc = wcsph.accelerations();
    let (mut worst, mut scale) = (0.0f64, 0.0f64);
    for i in 0..n {
        let (mut fx, mut fy) = (0.0f64, 0.0f64);
        for j in 0..n {
            if i == j {
                continue;
            }
            let d = pos[i] - pos[j];
            let g = kern.spiky_grad(d.x, d.y);
            let press = -(mass as f64) * (p[i] + p[j]) / rho[j];
            fx += press * g[0] as f64;
            fy += press * g[1] as f64;
            let lap = kern.visc_lap(d.length()) as f64;
            let visc = mu * mass as f64 * lap / rho[j];
            fx += visc * (vel[j].x - vel[i].x) as f64;
            fy += visc * (vel[j].y - vel[i].y) as f64;
        }
        let ax = fx / rho[i] + params.gravity.x as f64;
        let ay = fy / rho[i] + params.gravity.y as f64;
        scale = scale.max(ax.hypot(ay));
        worst = worst.max((acc[i].x as f64 - ax).hypot(acc[i].y as f64 - ay));
    }
    assert!(
        worst < 1e-4 * scale,
        "acceleration off by {worst:e} m/s² against a largest {scale:e}"
    );
}

#[test]
fn the_planner_cuts_a_frame_into_the_fewest_equal_substeps_up_to_the_cap() {
    let frame = 1.0 / 60.0;
    let r = plan_substeps(frame, frame / 10.0, 30);
    assert_eq!((r.substeps, r.capped), (10, false));
    assert!((r.dt - frame / 10.0).abs() < 1e-9);
    // Just over a tenth of the frame: eleven substeps, never a longer one.
    assert_eq!(plan_substeps(frame, frame / 10.0 * 0.999, 30).substeps, 11);
    // A limit longer than the frame: one substep of the whole frame.
    let one = plan_substeps(frame, 1.0, 30);
    assert_eq!((one.substeps, one.dt), (1, frame));
    // Past the cap the substeps get longer and the report says so.
    let capped = plan_substeps(frame, frame / 100.0, 30);
    assert_eq!((capped.substeps, capped.capped), (30, true));
    assert!(
        (capped.dt * 30.0 - frame).abs() < 1e-7,
        "the frame keeps its length"
    );
    // No limit at all (a zero or negative one) takes the cap.
    assert_eq!(plan_substeps(frame, 0.0, 7).substeps, 7);
}

#[test]
fn depth_damping_ramps_from_nothing_to_halving_every_half_life() {
    let d = DepthDamping::default();
    let dt = 0.01;
    assert_eq!(
        damping_factor(&d, 0.0, dt),
        1.0,
        "the surface is not damped"
    );
    assert_eq!(damping_factor(&d, d.start_depth, dt), 1.0);
    let full = damping_factor(&d, d.full_depth + 1.0, dt);
    assert!((full - (-dt / d.half_life).exp2()).abs() < 1e-7, "{full}");
    // Half way down the ramp: half the rate.
    let mid = damping_factor(&d, 0.5 * (d.start_depth + d.full_depth), dt);
    assert!(
        (mid - (-0.5 * dt / d.half_life).exp2()).abs() < 1e-6,
        "{mid}"
    );
    // Over one half-life at full depth a speed halves.
    let steps = (d.half_life / dt).round() as i32;
    let v = (0..steps).fold(1.0f32, |v, _| v * full);
    assert!((v - 0.5).abs() < 1e-4, "{v}");
}
