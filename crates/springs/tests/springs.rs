//! Springs: eq. (9) exactly, oscillation period, momentum, jelly against
//! water, bodies staying apart, link bookkeeping across removals, tearing.

// Tests start from the defaults and change one thing, which reads best as
// an assignment.
#![allow(clippy::field_reassign_with_default)]

use sph_core::{Frame, Material, NewParticle, Params, Particles, Solver, Tank, Vec2, scenario};
use springs::{SpringParams, Springs, Stiffness};

fn body(
    particles: &mut Particles,
    origin: Vec2,
    cols: usize,
    n: usize,
    s: f32,
    material: Material,
) -> std::ops::Range<usize> {
    particles
        .spawn_body(scenario::lattice(origin, cols, n, s), material, 1000.0)
        .1
}

#[test]
fn one_spring_force_is_equation_nine() {
    let mut p = Particles::default();
    let pts = [Vec2::new(0.0, 0.0), Vec2::new(0.01, 0.0)];
    p.spawn_body(
        pts.map(|pos| NewParticle {
            pos,
            vel: Vec2::ZERO,
            color: [1.0; 3],
        }),
        Material::Jelly,
        1000.0,
    );
    let mut springs = Springs::new(SpringParams {
        stiffness: Stiffness::SpringConstant(300.0),
        ..Default::default()
    });
    springs.link_body(&p, 0..2, 0.01);
    assert_eq!(springs.links().len(), 1);
    p.pos_mut()[1] = Vec2::new(0.013, 0.004);
    let mut f = Vec::new();
    springs.forces(&p, 0.1, &mut f);
    let r = p.pos()[0] - p.pos()[1];
    let expected = -300.0 * (r.length() - 0.01) * r / r.length();
    assert_eq!(f[0], expected, "f_0");
    assert_eq!(f[1], -expected, "f_1");
}

#[test]
fn two_particles_oscillate_with_the_predicted_period() {
    let mass = 0.1;
    let hz = 5.0;
    let mut p = Particles::default();
    let pts = [Vec2::ZERO, Vec2::new(0.01, 0.0)];
    p.spawn_body(
        pts.map(|pos| NewParticle {
            pos,
            vel: Vec2::ZERO,
            color: [1.0; 3],
        }),
        Material::Jelly,
        1000.0,
    );
    let mut springs = Springs::new(SpringParams {
        stiffness: Stiffness::FrequencyHz(hz),
        ..Default::default()
    });
    springs.link_body(&p, 0..2, 0.01);
    p.pos_mut()[1].x = 0.012;
    let dt = 1e-4;
    let mut f = Vec::new();
    let mut crossings = Vec::new();
    let mut prev = p.pos()[1].x - p.pos()[0].x - 0.01;
    for step in 0..20_000 {
        springs.forces(&p, mass, &mut f);
        let (pos, vel) = p.pos_vel_mut();
        for ((v, x), force) in vel.iter_mut().zip(pos.iter_mut()).zip(&f) {
            *v += *force / mass * dt;
            *x += *v * dt;
        }
        let ext = p.pos()[1].x - p.pos()[0].x - 0.01;
        if prev > 0.0 && ext <= 0.0 {
            crossings.push(step as f32 * dt);
        }
        prev = ext;
    }
    let periods: Vec<f32> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
    let mean = periods.iter().sum::<f32>() / periods.len() as f32;
    // k = (m/2)(2πf)² gives ω = sqrt(2k/m) = 2πf. Semi-implicit Euler at
    // ω·dt = 0.003 shifts the period by ~1e-6; zero crossings are resolved
    // to one step, 1e-4 s of 0.2 s: 0.1% tolerance.
    assert!(
        (mean - 1.0 / hz).abs() < 1e-3 / hz + dt,
        "period {mean} s, expected {} s",
        1.0 / hz
    );
    assert!(periods.len() >= 8);
}

#[test]
fn spring_forces_sum_to_zero() {
    let mut p = Particles::default();
    let r = body(&mut p, Vec2::new(0.1, 0.1), 20, 400, 0.01, Material::Jelly);
    let mut springs = Springs::new(SpringParams::default());
    springs.link_body(&p, r, 0.01);
    // Jiggle deterministically.
    for (i, x) in p.pos_mut().iter_mut().enumerate() {
        let t = i as f32 * 0.7;
        *x += Vec2::new(t.sin(), (1.3 * t).cos()) * 0.002;
    }
    let mut f = Vec::new();
    springs.forces(&p, 0.1, &mut f);
    let total = f.iter().fold(Vec2::ZERO, |a, b| a + *b);
    let scale: f32 = f.iter().map(|v| v.length()).sum();
    // Each link's two forces are computed from the same offset: only the
    // summation order differs, f32 rounding ~1e-6 relative.
    assert!(
        total.length() < 1e-5 * scale,
        "net spring force {total:?} against {scale}"
    );
}

/// Each solver at its own defaults: FLIP at real gravity (springs as
/// constraints), WCSPH as the paper ran it (springs as eq. 9 forces).
fn solvers() -> [Params; 2] {
    [Params::default(), Params::paper_wcsph()]
}

/// Drops a square of `material` on the floor and returns (width before, width after, mean strain).
fn drop_square(mut params: Params, material: Material) -> (f32, f32, f32) {
    params.tank = Tank {
        width: 1.6,
        height: 0.8,
    };
    let s = params.particle_spacing;
    let mut p = Particles::default();
    let r = body(&mut p, Vec2::new(0.65, 0.12), 30, 900, s, material);
    let mut springs = Springs::new(SpringParams::default());
    if material == Material::Jelly {
        springs.link_body(&p, r, s);
    }
    let width = |p: &Particles| {
        let (lo, hi) = p.pos().iter().fold((f32::MAX, f32::MIN), |(lo, hi), q| {
            (lo.min(q.x), hi.max(q.x))
        });
        hi - lo
    };
    let w0 = width(&p);
    let mut solver = Solver::for_params(&params);
    for _ in 0..180 {
        solver.step(Frame::new(&mut p, &params, 1.0 / 60.0).coupled(&mut springs));
        springs.tear(&p);
        assert!(
            p.vel().iter().all(|v| v.is_finite() && v.length() < 5.0),
            "{material:?} exploded ({:?})",
            params.solver
        );
    }
    (w0, width(&p), springs.mean_strain(&p))
}

#[test]
fn jelly_keeps_its_shape_where_water_spreads() {
    for params in solvers() {
        let kind = params.solver;
        let (w0, jelly, strain) = drop_square(params, Material::Jelly);
        let (_, water, _) = drop_square(params, Material::Water);
        eprintln!(
            "{kind:?}: jelly {w0:.3} -> {jelly:.3} m, water -> {water:.3} m, strain {strain:.3}"
        );
        // The jelly sags under its own weight but holds together.
        assert!(
            (jelly / w0 - 1.0).abs() < 0.2,
            "{kind:?}: jelly width {jelly} from {w0}"
        );
        assert!(strain < 0.1, "{kind:?}: mean link strain {strain}");
        // Water runs out into a layer several times wider.
        assert!(water > 2.0 * w0, "{kind:?}: water width {water} from {w0}");
    }
}

fn hull(points: &mut [Vec2]) -> Vec<Vec2> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp_dot(b - o);
    let mut lower: Vec<Vec2> = Vec::new();
    for &p in points.iter() {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<Vec2> = Vec::new();
    for &p in points.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Depth of `p` inside the convex polygon `h` (negative outside).
fn inside_depth(h: &[Vec2], p: Vec2) -> f32 {
    (0..h.len())
        .map(|i| {
            let (a, b) = (h[i], h[(i + 1) % h.len()]);
            (b - a).perp_dot(p - a) / (b - a).length()
        })
        .fold(f32::MAX, f32::min)
}

#[test]
fn two_jellies_dropped_on_each_other_stay_apart() {
    for params in solvers() {
        two_jellies_stay_apart(params);
    }
}

fn two_jellies_stay_apart(mut params: Params) {
    let kind = params.solver;
    params.tank = Tank {
        width: 1.0,
        height: 1.0,
    };
    let s = params.particle_spacing;
    let mut p = Particles::default();
    let mut springs = Springs::new(SpringParams::default());
    let a = body(&mut p, Vec2::new(0.35, 0.05), 25, 625, s, Material::Jelly);
    springs.link_body(&p, a.clone(), s);
    let b = body(&mut p, Vec2::new(0.4, 0.45), 25, 625, s, Material::Jelly);
    springs.link_body(&p, b.clone(), s);
    let mut solver = Solver::for_params(&params);
    for _ in 0..150 {
        solver.step(Frame::new(&mut p, &params, 1.0 / 60.0).coupled(&mut springs));
        springs.tear(&p);
    }
    assert!(
        p.vel().iter().all(|v| v.length() < 3.0),
        "{kind:?}: a body exploded"
    );
    let mut lower: Vec<Vec2> = p.pos()[a.clone()].to_vec();
    let lower_hull = hull(&mut lower);
    // SPH keeps particles about a spacing apart; a particle more than half a
    // spacing inside the other body's hull would mean they interpenetrate.
    let worst = p.pos()[b]
        .iter()
        .map(|&q| inside_depth(&lower_hull, q))
        .fold(f32::MIN, f32::max);
    assert!(
        worst < 0.5 * s,
        "{kind:?}: upper body reaches {worst} m into the lower one"
    );
    let top_of_lower = p.pos()[a].iter().map(|q| q.y).fold(0.0, f32::max);
    assert!(
        top_of_lower > 0.15,
        "{kind:?}: lower jelly flattened to {top_of_lower} m"
    );
}

#[test]
fn links_survive_random_removals() {
    let mut p = Particles::default();
    let mut springs = Springs::new(SpringParams::default());
    for k in 0..3 {
        let r = body(
            &mut p,
            Vec2::new(0.1 + 0.3 * k as f32, 0.1),
            15,
            300,
            0.01,
            Material::Jelly,
        );
        springs.link_body(&p, r, 0.01);
    }
    let mut seed = 12345u64;
    for _round in 0..20 {
        for _ in 0..25 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let i = (seed >> 33) as usize % p.len();
            p.mark_removed(i);
        }
        let remap = p.apply_removals().unwrap().to_vec();
        springs.remap(&remap);
        for l in springs.links() {
            assert!(
                (l.a as usize) < p.len() && (l.b as usize) < p.len(),
                "link {l:?} out of range ({})",
                p.len()
            );
            assert_eq!(
                p.body()[l.a as usize],
                p.body()[l.b as usize],
                "link {l:?} crosses bodies"
            );
            let d = (p.pos()[l.a as usize] - p.pos()[l.b as usize]).length();
            assert!(
                (d - l.rest).abs() < 1e-6,
                "link {l:?} joins particles {d} apart: not the original pair"
            );
        }
        let mut f = Vec::new();
        springs.forces(&p, 0.1, &mut f);
        assert_eq!(f.len(), p.len());
    }
}

#[test]
fn overstretched_links_tear_and_are_counted() {
    let mut p = Particles::default();
    let r = body(&mut p, Vec2::new(0.1, 0.1), 10, 100, 0.01, Material::Jelly);
    let mut springs = Springs::new(SpringParams {
        tear_strain: 0.5,
        ..Default::default()
    });
    springs.link_body(&p, r, 0.01);
    let before = springs.links().len();
    // 8-neighbourhood of a 10x10 lattice: 2·9·10 axial + 2·9·9 diagonal links.
    assert_eq!(before, 180 + 162);
    // Pull the right column away by 1.2 spacings: its horizontal and diagonal
    // links exceed 50% strain, its vertical links do not.
    for i in 0..100 {
        if i % 10 == 9 {
            p.pos_mut()[i].x += 0.012;
        }
    }
    let torn = springs.tear(&p);
    assert_eq!(torn, 10 + 2 * 9, "torn links");
    assert_eq!(springs.torn, 28);
    assert_eq!(springs.links().len(), before - 28);
}

/// Where a 10 x 10 jelly body of `density` (times water's) released in the
/// middle of a pool 0.4 m deep ends up: the mean height of its particles [m].
fn jelly_in_a_pool(density: f32) -> f32 {
    let mut params = Params::default();
    params.flip.jelly_density = density;
    params.tank.width = 0.5;
    params.tank.height = 0.7;
    let s = params.particle_spacing;
    let mut particles = scenario::settled_tank(&params, 0.4);
    // The body replaces the water where it goes.
    let (lo, hi) = (Vec2::new(0.2, 0.15), Vec2::new(0.3, 0.25));
    for i in 0..particles.len() {
        let p = particles.pos()[i];
        if p.x > lo.x && p.x < hi.x && p.y > lo.y && p.y < hi.y {
            particles.mark_removed(i);
        }
    }
    particles.apply_removals();
    let body = scenario::lattice(lo + Vec2::splat(0.5 * s), 10, 100, s);
    let (_, range) = particles.spawn_body(body, Material::Jelly, params.rest_density);
    let mut springs = Springs::new(SpringParams::default());
    springs.link_body(&particles, range.clone(), s);
    let mut solver = Solver::for_params(&params);
    for _ in 0..240 {
        solver.step(Frame::new(&mut particles, &params, 1.0 / 60.0).coupled(&mut springs));
        springs.tear(&particles);
    }
    particles.pos()[range.clone()]
        .iter()
        .map(|p| p.y)
        .sum::<f32>()
        / range.len() as f32
}

#[test]
fn a_jelly_body_floats_or_sinks_by_its_density() {
    let heavy = jelly_in_a_pool(2.0);
    let neutral = jelly_in_a_pool(1.0);
    let light = jelly_in_a_pool(0.5);
    eprintln!("body heights: density 2: {heavy:.3} m, 1: {neutral:.3} m, 0.5: {light:.3} m");
    // Released at 0.2 m in water 0.4 m deep; four seconds later the heavy one
    // lies on the floor, the light one at the surface.
    assert!(
        heavy < 0.1,
        "a body twice as dense as water sits at {heavy:.3} m"
    );
    assert!(
        light > 0.33,
        "a body half as dense as water sits at {light:.3} m"
    );
    assert!(
        heavy < neutral && neutral < light,
        "heights {heavy:.3} < {neutral:.3} < {light:.3} m expected"
    );
}

/// Heights [m] of a 20 x 30 jelly body (30 cm tall) with its bottom row at
/// `bottom` [m], once at the start and then after each frame for `frames`
/// frames (FLIP at real gravity), and its links (left, at the start).
fn heights_of_a_body(bottom: f32, frames: usize) -> (Vec<f32>, usize, usize) {
    let mut params = Params::default();
    params.tank = Tank {
        width: 1.0,
        height: 1.6,
    };
    let s = params.particle_spacing;
    let mut p = Particles::default();
    let r = body(&mut p, Vec2::new(0.4, bottom), 20, 600, s, Material::Jelly);
    let mut springs = Springs::new(SpringParams::default());
    springs.link_body(&p, r.clone(), s);
    let links = springs.links().len();
    let height = |p: &Particles| {
        let (lo, hi) = p.pos()[r.clone()]
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), q| {
                (lo.min(q.y), hi.max(q.y))
            });
        hi - lo
    };
    let mut solver = Solver::for_params(&params);
    let mut heights = vec![height(&p)];
    for _ in 0..frames {
        solver.step(Frame::new(&mut p, &params, 1.0 / 60.0).coupled(&mut springs));
        springs.tear(&p);
        heights.push(height(&p));
    }
    (heights, springs.links().len(), links)
}

#[test]
fn a_dropped_body_squashes_and_springs_back() {
    // Its height at rest: the same body set on the floor, after 1.5 s.
    let (lying, _, _) = heights_of_a_body(0.005, 120);
    let rest = lying[90..].iter().sum::<f32>() / lying[90..].len() as f32;
    // Dropped from 1 m it lands after sqrt(2 / g) = 0.45 s.
    let (h, left, links) = heights_of_a_body(1.0, 150);
    let land = 27;
    let lowest = h[land..land + 30].iter().copied().fold(f32::MAX, f32::min);
    let back = &h[land + 90..];
    let worst = back
        .iter()
        .map(|x| (x / rest - 1.0).abs())
        .fold(0.0, f32::max);
    eprintln!(
        "spawned {:.3} m, at rest {rest:.3} m; landing squashed it to {lowest:.3} m; \
         1.5 s after landing within {:.1}% of rest; links {left} of {links}",
        h[0],
        100.0 * worst
    );
    assert!(
        lowest < 0.9 * rest,
        "the landing squashed the body only to {lowest:.3} m of {rest:.3} m"
    );
    assert!(
        worst < 0.05,
        "1.5 s after landing the body's height is off its rest height by {:.1}%",
        100.0 * worst
    );
    assert_eq!(left, links, "the landing tore links");
    // Lying on the floor it keeps its height within the sag of its weight:
    // FLIP's pressure spreads its foot as it would a column of water's, and
    // the links and the shape hold it at 11% (80 Hz links, 8 Hz shape).
    assert!(
        rest > 0.85 * h[0],
        "lying on the floor the body sagged from {:.3} m to {rest:.3} m",
        h[0]
    );
}

/// Links torn when a 30 x 30 jelly body (30 cm) is thrown at `speed`
/// [m/s] into the right wall, of those it had (FLIP at real gravity).
fn thrown_at_the_wall(speed: f32) -> (usize, usize) {
    let mut params = Params::default();
    params.tank = Tank {
        width: 2.0,
        height: 1.0,
    };
    let s = params.particle_spacing;
    let mut p = Particles::default();
    let r = body(&mut p, Vec2::new(1.2, 0.3), 30, 900, s, Material::Jelly);
    for v in &mut p.vel_mut()[r.clone()] {
        *v = Vec2::new(speed, 0.0);
    }
    let mut springs = Springs::new(SpringParams::default());
    springs.link_body(&p, r, s);
    let links = springs.links().len();
    let mut solver = Solver::for_params(&params);
    for _ in 0..60 {
        solver.step(Frame::new(&mut p, &params, 1.0 / 60.0).coupled(&mut springs));
        springs.tear(&p);
    }
    (links - springs.links().len(), links)
}

#[test]
fn a_body_thrown_hard_into_a_wall_tears_and_a_soft_throw_does_not() {
    let (hard, links) = thrown_at_the_wall(15.0);
    let (soft, _) = thrown_at_the_wall(3.0);
    eprintln!("of {links} links, a throw at 15 m/s tore {hard}, at 3 m/s {soft}");
    assert!(
        hard > links / 100,
        "a throw at 15 m/s tore only {hard} of {links} links"
    );
    assert_eq!(soft, 0, "a throw at 3 m/s tore {soft} links");
}

/// A jelly body of 10,000 particles (a square 1 m a side: four bands of
/// its lattice solved side by side) dropped 20 cm, 40 frames on a pool of
/// `threads` threads: its positions, velocities and links.
fn big_body_on(threads: usize) -> (Vec<Vec2>, Vec<Vec2>, usize) {
    let mut params = Params::default();
    params.tank = Tank {
        width: 2.0,
        height: 1.6,
    };
    let s = params.particle_spacing;
    let mut p = Particles::default();
    let r = body(&mut p, Vec2::new(0.5, 0.2), 100, 10_000, s, Material::Jelly);
    let mut springs = Springs::new(SpringParams::default());
    springs.link_body(&p, r, s);
    let mut solver = Solver::for_params(&params);
    solver.use_own_pool(threads).unwrap();
    for _ in 0..40 {
        solver.step(Frame::new(&mut p, &params, 1.0 / 60.0).coupled(&mut springs));
        springs.tear(&p);
    }
    (p.pos().to_vec(), p.vel().to_vec(), springs.links().len())
}

#[test]
fn a_large_body_gives_the_same_bits_on_one_thread_and_on_two() {
    let one = big_body_on(1);
    let two = big_body_on(2);
    assert_eq!(one.2, two.2, "links kept");
    let bits = |v: &[Vec2]| {
        v.iter()
            .flat_map(|q| [q.x.to_bits(), q.y.to_bits()])
            .collect::<Vec<_>>()
    };
    assert!(
        bits(&one.0) == bits(&two.0),
        "positions differ between 1 and 2 threads"
    );
    assert!(
        bits(&one.1) == bits(&two.1),
        "velocities differ between 1 and 2 threads"
    );
    assert!(one.0.iter().all(|q| q.is_finite()));
}
