//! Physics invariants: of the paper's WCSPH (momentum, hydrostatics, energy,
//! as the paper ran it at slow-motion gravity), and of every solver behind the
//! seam (containment, determinism, the guard, parameter validation). FLIP's
//! own physics is in `flip.rs`.

// Tests start from the defaults and change one thing, which reads best as
// an assignment.
#![allow(clippy::field_reassign_with_default)]

use sph_core::solvers::wcsph::Wcsph;
use sph_core::{Counters, Params, Particles, PressureForm, Solver, Vec2, scenario};

/// A test case: the key a bad value must be reported under, and the edit.
type BadParam = (&'static str, fn(&mut Params));

const FRAME: f32 = 1.0 / 60.0;

/// A square blob of water moving in open space: no gravity, no wall reached,
/// no depth damping, so nothing but internal forces acts.
fn free_blob(form: PressureForm) -> (Params, Particles) {
    let mut params = Params::paper_wcsph();
    params.gravity = Vec2::ZERO;
    params.depth_damping.enabled = false;
    params.wcsph.pressure_form = form;
    params.wcsph.clamp_negative_pressure = false;
    params.tank = sph_core::Tank {
        width: 2.0,
        height: 2.0,
    };
    let s = params.particle_spacing;
    // Slightly compressed so pressures are uneven, with a shear flow.
    let mut particles = Particles::default();
    let it = scenario::lattice(Vec2::new(0.8, 0.8), 30, 900, 0.9 * s).map(|mut p| {
        p.vel = Vec2::new(0.2 * (p.pos.y - 0.93), 0.05 * (p.pos.x - 0.93));
        p
    });
    particles.spawn_body(it, sph_core::Material::Water, params.rest_density);
    (params, particles)
}

fn momentum_drift(form: PressureForm, steps: usize) -> f64 {
    let (params, mut particles) = free_blob(form);
    let mass = params.particle_mass();
    let mut solver = Wcsph::default();
    let mut counters = Counters::default();
    let p0 = particles.momentum(mass);
    let scale: f64 = particles
        .vel()
        .iter()
        .map(|v| v.length() as f64)
        .sum::<f64>()
        * mass as f64;
    let dt = 2e-4;
    for _ in 0..steps {
        solver.substep(
            &mut particles,
            &params,
            mass,
            dt,
            (&mut (), None),
            &mut counters,
        );
    }
    let p1 = particles.momentum(mass);
    ((p1[0] - p0[0]).powi(2) + (p1[1] - p0[1]).powi(2)).sqrt() / scale
}

#[test]
fn symmetric_form_conserves_momentum() {
    let drift = momentum_drift(PressureForm::Symmetric, 1000);
    // Pairwise forces cancel exactly in exact arithmetic; f32 rounding of the
    // two halves of each pair leaves a drift of order 1e-6.
    assert!(drift < 1e-4, "relative momentum drift {drift:e}");
}

#[test]
fn difference_form_does_not_conserve_momentum() {
    // The paper's form is not antisymmetric: the test documents why the
    // symmetric form is the default.
    let sym = momentum_drift(PressureForm::Symmetric, 200);
    let diff = momentum_drift(PressureForm::Difference, 200);
    assert!(
        diff > 1e-3 && diff > 100.0 * sym,
        "difference form drift {diff:e} vs symmetric {sym:e}"
    );
}

#[test]
fn dam_break_keeps_every_particle_inside_the_tank() {
    let mut params = Params::paper_wcsph();
    params.tank = sph_core::Tank {
        width: 1.2,
        height: 0.8,
    };
    let mut particles = scenario::dam_break(&params, 0.3, 0.5);
    let n = particles.len();
    let mut solver = Solver::for_params(&params);
    for frame in 0..600 {
        solver.step_frame(&mut particles, &params, FRAME);
        assert_eq!(
            particles.len(),
            n,
            "particle count changed at frame {frame}"
        );
        for (i, p) in particles.pos().iter().enumerate() {
            assert!(
                p.is_finite()
                    && (0.0..=params.tank.width).contains(&p.x)
                    && (0.0..=params.tank.height).contains(&p.y),
                "particle {i} at {p:?} left the tank at frame {frame}"
            );
        }
    }
    assert_eq!(
        particles.pending_removals(),
        0,
        "no particle should have diverged"
    );
    assert_eq!(solver.counters.diverged, 0);
    // The column has collapsed: water reached the far half of the tank.
    let far = particles.pos().iter().filter(|p| p.x > 0.6).count();
    assert!(
        far > n / 10,
        "only {far} of {n} particles flowed into the right half"
    );
}

fn settle(params: &Params, particles: &mut Particles, seconds: f32) -> Solver {
    let mut solver = Solver::for_params(params);
    for _ in 0..(seconds / FRAME) as usize {
        solver.step_frame(particles, params, FRAME);
    }
    solver
}

/// Least-squares slope of pressure against depth [Pa/m] over the interior
/// of a tank (away from the walls and from the free surface layer, where
/// pressure is clamped to zero).
fn pressure_slope(particles: &Particles) -> f64 {
    let surface = particles.pos().iter().map(|p| p.y).fold(0.0f32, f32::max);
    let (mut sx, mut sy, mut sxx, mut sxy, mut m) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (p, &pr) in particles.pos().iter().zip(particles.pressure()) {
        let depth = (surface - p.y) as f64;
        if depth > 0.05 && p.x > 0.05 && p.x < 0.55 {
            sx += depth;
            sy += pr as f64;
            sxx += depth * depth;
            sxy += depth * pr as f64;
            m += 1.0;
        }
    }
    (m * sxy - sx * sy) / (m * sxx - sx * sx)
}

#[test]
fn settled_tank_is_hydrostatic() {
    let mut params = Params::paper_wcsph();
    params.tank = sph_core::Tank {
        width: 0.6,
        height: 0.6,
    };
    let mut particles = scenario::settled_tank(&params, 0.4);
    let mut solver = settle(&params, &mut particles, 3.5);
    let n = particles.len() as f64;
    let mean = particles.density().iter().map(|&d| d as f64).sum::<f64>() / n;
    let err = mean / params.rest_density as f64 - 1.0;
    // Weak compressibility: g·depth/k ≈ 1.5·0.4/50 = 1.2% at the bottom.
    assert!(
        err.abs() < 0.03,
        "mean density {mean:.1} is {:.2}% off rest",
        err * 100.0
    );

    // Pressure against depth, averaged over ten instants of the last half
    // second. The slope at one instant swings between about 1,100 and 2,600
    // Pa/m with a period of about a quarter second (the tank's leftover
    // pressure oscillation), so one instant sat near either bound depending
    // on the last bits of the sums; the average over two periods was
    // 1,743-1,777 Pa/m across three builds that differ in those bits.
    let samples = 10;
    let mut slope = 0.0;
    for _ in 0..samples {
        for _ in 0..3 {
            solver.step_frame(&mut particles, &params, FRAME);
        }
        slope += pressure_slope(&particles) / samples as f64;
    }
    let expected = params.rest_density as f64 * -params.gravity.y as f64;
    // With h = 2 spacings (~12 neighbours) the SPH gradient sum falls short of
    // the exact gradient by ~10% on a lattice and more in a disordered
    // packing, so equilibrium pressure rises up to ~40% faster than ρ0·g.
    assert!(
        slope > 0.9 * expected && slope < 1.45 * expected,
        "pressure rises {slope:.0} Pa/m with depth, hydrostatic is {expected:.0}"
    );
}

#[test]
fn settled_tank_does_not_gain_energy() {
    let mut params = Params::paper_wcsph();
    params.tank = sph_core::Tank {
        width: 0.5,
        height: 0.5,
    };
    let mut particles = scenario::settled_tank(&params, 0.3);
    let mut solver = settle(&params, &mut particles, 3.0);
    let mass = params.particle_mass();
    let mut window = |frames: usize| {
        let mut sum = 0.0;
        let mut max: f64 = 0.0;
        for _ in 0..frames {
            solver.step_frame(&mut particles, &params, FRAME);
            let ke = particles.kinetic_energy(mass);
            sum += ke;
            max = max.max(ke);
        }
        (sum / frames as f64, max)
    };
    // Two-second windows two seconds apart: what is left after settling is
    // a floor of slow sloshing and acoustic jitter whose one-second means
    // wander by ±30% (0.80 to 1.54 thousandths of the scale below, measured
    // over 12 s), which neither viscosity nor depth damping takes out within
    // seconds. A change in the last bit of the arithmetic moves its phase, so
    // one-second windows compared within 10% (as this test did) pass or fail
    // by chance. An instability grows by orders of magnitude instead.
    let (early, early_max) = window(120);
    window(120);
    let (late, late_max) = window(120);
    // Scale: the potential energy of the column above its centre, N m g h/2.
    let scale = particles.len() as f64 * mass as f64 * 1.5 * 0.15;
    // The floor must not grow (50% allows for its wander: the two-second
    // means of those 12 s differ by up to 30%), and stay a small fraction
    // of the energy released while settling.
    assert!(
        late <= 1.5 * early,
        "mean kinetic energy rose from {early:e} to {late:e}"
    );
    assert!(
        early_max.max(late_max) < 5e-3 * scale,
        "kinetic energy {late_max:e} vs scale {scale:e}"
    );
}

/// Each solver at its own defaults.
fn solvers() -> [Params; 2] {
    [Params::default(), Params::paper_wcsph()]
}

fn run_with_threads(defaults: Params, threads: usize) -> Particles {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut params = defaults;
        let mut particles = scenario::dam_break_with(&mut params, 3000);
        let mut solver = Solver::for_params(&params);
        for _ in 0..30 {
            solver.step_frame(&mut particles, &params, FRAME);
        }
        particles
    })
}

/// The solver on a pool of its own (what the show does), called from a
/// thread outside any pool.
fn run_on_own_pool(defaults: Params, threads: usize) -> Particles {
    let mut params = defaults;
    let mut particles = scenario::dam_break_with(&mut params, 3000);
    let mut solver = Solver::for_params(&params);
    solver.use_own_pool(threads).unwrap();
    assert_eq!(solver.threads(), threads);
    for _ in 0..30 {
        solver.step_frame(&mut particles, &params, FRAME);
    }
    particles
}

#[test]
fn one_and_two_threads_give_identical_bits() {
    for params in solvers() {
        let kind = params.solver;
        let a = run_with_threads(params, 1);
        let b = run_with_threads(params, 2);
        let c = run_with_threads(params, 3);
        let own = run_on_own_pool(params, 3);
        for (name, other) in [("2 threads", &b), ("3 threads", &c), ("own pool", &own)] {
            for i in 0..a.len() {
                assert_eq!(
                    a.pos()[i].to_array().map(f32::to_bits),
                    other.pos()[i].to_array().map(f32::to_bits),
                    "{kind:?}: pos {i}, {name}"
                );
                assert_eq!(
                    a.vel()[i].to_array().map(f32::to_bits),
                    other.vel()[i].to_array().map(f32::to_bits),
                    "{kind:?}: vel {i}, {name}"
                );
                assert_eq!(
                    a.density()[i].to_bits(),
                    other.density()[i].to_bits(),
                    "{kind:?}: density {i}, {name}"
                );
            }
        }
    }
}

#[test]
fn bad_parameters_are_errors_naming_the_key() {
    let cases: [BadParam; 6] = [
        ("sph.support_radius", |p| p.support_radius = -1.0),
        ("sph.rest_density", |p| p.rest_density = 0.0),
        ("sph.wcsph.pressure_stiffness", |p| {
            p.wcsph.pressure_stiffness = f32::NAN
        }),
        ("sph.wall_friction", |p| p.wall_friction = 1.5),
        ("sph.tank.width", |p| p.tank.width = 0.0),
        ("sph.depth_damping.full_depth", |p| {
            p.depth_damping.full_depth = 0.0
        }),
    ];
    for (key, spoil) in cases {
        let mut p = Params::paper_wcsph();
        spoil(&mut p);
        let err = p.validate().expect_err(key);
        assert_eq!(err.key, key, "{err}");
        assert!(err.to_string().contains(key), "{err}");
    }
    assert!(Params::paper_wcsph().validate().is_ok());
}

#[test]
fn a_non_finite_particle_is_parked_and_queued_not_spread() {
    for params in solvers() {
        let kind = params.solver;
        let mut particles = scenario::dam_break(&params, 0.2, 0.2);
        particles.vel_mut()[7] = Vec2::new(f32::NAN, 0.0);
        let mut solver = Solver::for_params(&params);
        solver.step_frame(&mut particles, &params, FRAME);
        assert!(particles.is_marked(7), "{kind:?}");
        assert_eq!(solver.counters.diverged, 1, "{kind:?}");
        // Parked, it is not found again in the frames before the show
        // removes it: the count is of particles, not of detections.
        solver.step_frame(&mut particles, &params, FRAME);
        solver.step_frame(&mut particles, &params, FRAME);
        assert_eq!(solver.counters.diverged, 1, "{kind:?}: counted again");
        assert!(
            particles
                .pos()
                .iter()
                .chain(particles.vel())
                .all(|v| v.is_finite()),
            "{kind:?}: NaN spread"
        );
        let n = particles.len();
        let remap = particles.apply_removals().expect("one removal").to_vec();
        assert_eq!(particles.len(), n - 1);
        assert_eq!(remap[7], sph_core::REMOVED);
        assert_eq!(remap[8], 7);
    }
}

#[test]
fn absurd_speeds_are_clamped_by_the_guard() {
    for params in solvers() {
        let kind = params.solver;
        let mut particles = scenario::dam_break(&params, 0.2, 0.2);
        particles.vel_mut()[3] = Vec2::new(1e6, 0.0);
        let mut solver = Solver::for_params(&params);
        solver.step_frame(&mut particles, &params, FRAME);
        assert!(solver.counters.speed_clamped >= 1, "{kind:?}");
        assert!(
            particles
                .vel()
                .iter()
                .all(|v| v.length() <= params.max_speed * 1.0001),
            "{kind:?}"
        );
    }
}

#[test]
fn every_solver_runs_every_scenario_inside_the_tank() {
    use sph_core::ScenarioKind as K;
    for defaults in solvers() {
        for kind in [K::DamBreak, K::SettledTank, K::Block, K::CollapseBox] {
            let mut params = defaults;
            let scenario = sph_core::Scenario {
                kind,
                particles: 2000,
                ..Default::default()
            };
            let mut particles = scenario.build(&mut params);
            params.validate().expect("scenario params");
            let n = particles.len();
            let mut solver = Solver::for_params(&params);
            for _ in 0..30 {
                solver.step_frame(&mut particles, &params, FRAME);
            }
            let (w, h) = (params.tank.width, params.tank.height);
            assert_eq!(particles.len(), n);
            assert_eq!(
                particles.pending_removals(),
                0,
                "{:?} {kind:?}",
                params.solver
            );
            for (i, p) in particles.pos().iter().enumerate() {
                assert!(
                    p.is_finite() && p.x >= 0.0 && p.x <= w && p.y >= 0.0 && p.y <= h,
                    "{:?} {kind:?}: particle {i} at {p:?} outside the {w}x{h} tank",
                    params.solver
                );
            }
        }
    }
}

/// Particles put in the solver's cell order move on exactly as they would
/// have in their old order (each solver's next sort starts from its last
/// order, which follows them to their new indices), for both solvers, in
/// water whose index order was shuffled; a reorder that cannot apply
/// (a queued removal, an order that is no permutation) changes nothing.
#[test]
fn particles_put_in_cell_order_move_on_as_before() {
    for params in solvers() {
        let kind = params.solver;
        let spawned = scenario::dam_break(&params, 0.2, 0.2);
        let n = spawned.len();
        let index = scenario::stirred_order(n, 1);
        let stir = || {
            let mut p = Particles::default();
            p.spawn_body(
                index.iter().map(|&i| sph_core::NewParticle {
                    pos: spawned.pos()[i],
                    vel: spawned.vel()[i],
                    color: [i as f32 / n as f32, 0.0, 1.0],
                }),
                sph_core::Material::Water,
                params.rest_density,
            );
            p
        };
        let mut stirred = stir();
        let mut solver = Solver::for_params(&params);
        assert!(
            solver.reorder(&mut stirred.clone()).is_none(),
            "{kind:?}: no frame yet"
        );
        for _ in 0..10 {
            solver.step_frame(&mut stirred, &params, FRAME);
        }
        let (mut kept, mut kept_solver) = (stirred.clone(), Solver::for_params(&params));
        // The same history for the copy's solver.
        let mut replay = stir();
        for _ in 0..10 {
            kept_solver.step_frame(&mut replay, &params, FRAME);
        }
        assert_eq!(replay.pos(), kept.pos(), "{kind:?}: the same history");
        let remap = solver.reorder(&mut stirred).expect("an order").to_vec();
        // Every column moved together: a particle keeps its colour.
        for (old, &new) in remap.iter().enumerate() {
            let new = new as usize;
            assert_eq!(stirred.pos()[new], kept.pos()[old], "{kind:?}");
            assert_eq!(stirred.color()[new], kept.color()[old], "{kind:?}");
        }
        // Neighbours in the tank are now mostly neighbours in memory.
        let cell = 2.0 * params.support_radius;
        let near = |p: &Particles| {
            p.pos()
                .windows(2)
                .filter(|w| (w[0] - w[1]).length() < cell)
                .count()
        };
        assert!(
            near(&stirred) > 3 * near(&kept),
            "{kind:?}: {} against {}",
            near(&stirred),
            near(&kept)
        );
        for _ in 0..10 {
            solver.step_frame(&mut stirred, &params, FRAME);
            kept_solver.step_frame(&mut kept, &params, FRAME);
        }
        for (old, &new) in remap.iter().enumerate() {
            let (a, b) = (stirred.pos()[new as usize], kept.pos()[old]);
            assert!(
                a.x.to_bits() == b.x.to_bits() && a.y.to_bits() == b.y.to_bits(),
                "{kind:?}: particle {old} at {b} went to {a} after the reorder"
            );
        }
        // A reorder that cannot apply changes nothing.
        let before = stirred.pos().to_vec();
        assert!(stirred.reorder(&[0, 0]).is_none());
        let mut twice: Vec<u32> = (0..n as u32).collect();
        twice[1] = 0;
        assert!(
            stirred.reorder(&twice).is_none(),
            "{kind:?}: not a permutation"
        );
        stirred.mark_removed(3);
        assert!(
            solver.reorder(&mut stirred).is_none(),
            "{kind:?}: a removal queued"
        );
        assert_eq!(stirred.pos(), &before[..], "{kind:?}");
    }
}
