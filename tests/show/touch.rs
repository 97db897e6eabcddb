//! Visitors touch the water (issue 15): a scripted camera shows a dark block
//! on a white wall; the show turns it into the live shadow, a moving solid
//! in a settled pool. Checked for every solver: the water flows around the
//! block and takes its push, a still block leaves the water at rest, a block
//! that appears on top of water pushes it out and, when it goes, lets it
//! flow back.

use capture::{CaptureError, Frame, FrameSource};
use rutsubo::{CaptureMode, Config, Show, SpawnPolicy};
use sph_core::{SolverKind, scenario};

/// Frame size: 5 pixels a cell of the 32 x 48 grid.
const W: u32 = 160;
const H: u32 = 240;

/// A dark block `width` columns wide, standing on the frame's bottom edge and
/// `height` rows tall, its left column moving as `left(t)` says (`None`: no one).
struct Block {
    left: Pace,
    width: u32,
    height: u32,
}

impl FrameSource for Block {
    fn name(&self) -> String {
        "scripted block".into()
    }
    fn frame_at(&mut self, time: f64) -> Result<Option<Frame>, CaptureError> {
        let mut f = Frame::filled(W, H, [255, 255, 255]);
        if let Some(left) = (self.left)(time) {
            let x0 = (left * 5.0).round() as u32;
            for y in H - self.height * 5..H {
                for x in x0..(x0 + self.width * 5).min(W) {
                    let i = ((y * W + x) * 3) as usize;
                    f.rgb[i..i + 3].copy_from_slice(&[20, 20, 30]);
                }
            }
        }
        Ok(Some(f))
    }
}

/// A 1.6 x 0.8 m tank with a pool `depth` deep, a 32 x 48 silhouette (the
/// shadow 0.32 x 0.48 m), nothing spawned.
fn show(solver: SolverKind, depth: f32, block: Block) -> Show {
    let mut config = Config::default();
    if solver == SolverKind::Wcsph {
        // The paper's set-up: WCSPH at real gravity is far from rest even
        // without a visitor (about 10 cm/s of noise in this pool).
        config.sph = sph_core::Params::paper_wcsph();
    }
    config.sph.solver = solver;
    config.sph.tank.width = 1.6;
    config.sph.tank.height = 0.8;
    config.capture.cols = 32;
    config.capture.rows = 48;
    config.capture.mirror = false;
    config.show.spawn = SpawnPolicy::Key;
    config.show.reset_fps = 0.0;
    let pool = scenario::settled_tank(&config.sph, depth);
    let mut show = Show::new(config, Box::new(block), None, CaptureMode::Inline);
    show.load_scene(pool);
    show
}

fn run(show: &mut Show, frames: u32) {
    for _ in 0..frames {
        let f = (show.time() * 60.0).round();
        show.frame(f / 60.0);
        check(show);
    }
}

/// After every frame: finite, inside the tank, and (within a tenth of a
/// spacing: walls run after the push) nothing inside the shadow.
fn check(show: &Show) {
    let p = show.particles();
    let sph = &show.config().sph;
    let (w, h) = (sph.tank.width, sph.tank.height);
    for (x, v) in p.pos().iter().zip(p.vel()) {
        assert!(
            x.is_finite() && v.is_finite(),
            "t = {}: non-finite",
            show.time()
        );
        assert!(
            (0.0..=w).contains(&x.x) && (0.0..=h).contains(&x.y),
            "t = {}: {x} left the tank",
            show.time()
        );
    }
    if let Some(solid) = show.shadow() {
        let tol = 0.1 * sph.particle_spacing;
        let inside = p
            .pos()
            .iter()
            .filter(|x| solid.distance(**x).is_some_and(|d| d < -tol))
            .count();
        assert_eq!(
            inside,
            0,
            "t = {}: particles inside the shadow",
            show.time()
        );
    }
}

/// Where the block's left column is at time t (`None`: no one there).
type Pace = fn(f64) -> Option<f64>;

/// Shadow's x extent in the tank [m].
fn extent(show: &Show) -> (f32, f32) {
    let solid = show.shadow().expect("a shadow");
    let (cols, _, cell, _) = solid.layout();
    let inside: Vec<f32> = solid
        .distances()
        .iter()
        .enumerate()
        .filter(|(_, d)| **d < 0.0)
        .map(|(c, _)| solid.cell_centre(c % cols, c / cols).x)
        .collect();
    let lo = inside.iter().copied().fold(f32::MAX, f32::min) - 0.5 * cell;
    let hi = inside.iter().copied().fold(f32::MIN, f32::max) + 0.5 * cell;
    (lo, hi)
}

/// Height of the water surface over `x0..x1` [m]: the top of the column of
/// particles, as the 95th percentile of their heights.
fn surface(show: &Show, x0: f32, x1: f32) -> f32 {
    let mut ys: Vec<f32> = show
        .particles()
        .pos()
        .iter()
        .filter(|p| (x0..x1).contains(&p.x))
        .map(|p| p.y)
        .collect();
    ys.sort_by(f32::total_cmp);
    ys.get(ys.len() * 95 / 100).copied().unwrap_or(0.0)
}

fn mean_speed(show: &Show) -> f32 {
    let p = show.particles();
    p.vel().iter().map(|v| v.length()).sum::<f32>() / p.len() as f32
}

fn solvers() -> [SolverKind; 2] {
    [SolverKind::Flip, SolverKind::Wcsph]
}

/// Stands at column 4 from 0.5 s, moves right 12 columns over 0.5 s from 2 s.
fn sideways(t: f64) -> Option<f64> {
    (t >= 0.5).then(|| 4.0 + 12.0 * ((t - 2.0) / 0.5).clamp(0.0, 1.0))
}

#[test]
fn a_block_moved_through_a_pool_pushes_the_water_ahead_of_it() {
    for solver in solvers() {
        let mut show = show(
            solver,
            0.25,
            Block {
                left: sideways,
                width: 6,
                height: 40,
            },
        );
        run(&mut show, 120);
        let (lo, hi) = extent(&show);
        let ahead = |show: &Show, hi: f32| surface(show, hi + 0.02, hi + 0.12);
        let before = ahead(&show, hi);
        let px_before: f32 = show.particles().vel().iter().map(|v| v.x).sum();
        // 25 frames into the half-second move, the block near its end.
        run(&mut show, 25);
        let (lo2, hi2) = extent(&show);
        assert!(
            lo2 > lo + 0.3,
            "{solver:?}: the shadow moved from {lo} to {lo2}"
        );
        let after = ahead(&show, hi2);
        let px_after: f32 = show.particles().vel().iter().map(|v| v.x).sum();
        let n = show.particles().len() as f32;
        eprintln!(
            "{solver:?}: surface ahead {before:.3} -> {after:.3} m; mean vx {:.4} -> {:.4} m/s",
            px_before / n,
            px_after / n
        );
        // The block moves at 12 cells x 5 cm / 0.5 s: the water ahead rises
        // by more than a centimetre (two spacings; the pool is 25 cm deep) and
        // the water as a whole moves its way (momentum the block gave it).
        assert!(
            after > before + 0.02,
            "{solver:?}: ahead {before} -> {after}"
        );
        assert!(
            (px_after - px_before) / n > 0.02,
            "{solver:?}: mean vx {} -> {}",
            px_before / n,
            px_after / n
        );
    }
}

/// Appears at 0.5 s (on top of the water), leaves at 6 s.
fn stands_then_leaves(t: f64) -> Option<f64> {
    (0.5..6.0).contains(&t).then_some(13.0)
}

/// Stands at column 13 all along.
fn stands(_t: f64) -> Option<f64> {
    Some(13.0)
}

/// Nobody.
fn nobody(_t: f64) -> Option<f64> {
    None
}

/// Worst mean speed over frames 60..300 of a pool with `who` in it from the
/// start, the water where the shadow stands taken out beforehand.
fn worst_speed_beside(solver: SolverKind, who: fn(f64) -> Option<f64>) -> f32 {
    let mut show = show(
        solver,
        0.25,
        Block {
            left: who,
            width: 6,
            height: 40,
        },
    );
    let sph = show.config().sph;
    let mut pool = scenario::settled_tank(&sph, 0.25);
    // One frame on the empty tank places the shadow; then the pool, with a
    // hole where it stands.
    show.frame(0.0);
    if show.shadow().is_some() {
        let (lo, hi) = extent(&show);
        for i in 0..pool.len() {
            if (lo..hi).contains(&pool.pos()[i].x) {
                pool.mark_removed(i);
            }
        }
        pool.apply_removals();
    }
    show.load_scene(pool);
    run(&mut show, 60);
    let mut worst = 0.0f32;
    for _ in 0..240 {
        run(&mut show, 1);
        worst = worst.max(mean_speed(&show));
    }
    worst
}

#[test]
fn a_still_block_standing_in_a_pool_leaves_it_at_rest() {
    for solver in solvers() {
        let alone = worst_speed_beside(solver, nobody);
        let beside = worst_speed_beside(solver, stands);
        eprintln!(
            "{solver:?}: worst mean speed over 4 s: pool alone {alone:.4} m/s, beside a still block {beside:.4}"
        );
        // The pool's own noise (FLIP: 0.3 mm/s; WCSPH in the paper's
        // set-up: 1.7 cm/s), half as much again and 2 mm/s at most: a push
        // that jittered (a leaky or late wall) gives 1 to 10 cm/s.
        assert!(
            beside <= 1.5 * alone + 0.002,
            "{solver:?}: {beside} m/s beside a still block, {alone} alone"
        );
    }
}

#[test]
fn a_block_appearing_on_water_pushes_it_out_and_lets_it_back_when_it_goes() {
    for solver in solvers() {
        let mut show = show(
            solver,
            0.25,
            Block {
                left: stands_then_leaves,
                width: 6,
                height: 40,
            },
        );
        run(&mut show, 30);
        let n = show.particles().len();
        // It appears on top of the pool: the water inside is pushed out.
        run(&mut show, 2);
        let (lo, hi) = extent(&show);
        // Inside by more than half a spacing (the push leaves particles on
        // the surface).
        let (lo, hi) = (lo + 0.005, hi - 0.005);
        let in_hole = |show: &Show| {
            show.particles()
                .pos()
                .iter()
                .filter(|p| (lo..hi).contains(&p.x) && p.y < 0.15)
                .count()
        };
        assert_eq!(in_hole(&show), 0, "{solver:?}: water left inside the block");
        // The waves of its arrival die down.
        run(&mut show, 240);
        let settled = mean_speed(&show);
        let mut worst = 0.0f32;
        for _ in 0..60 {
            run(&mut show, 1);
            worst = worst.max(mean_speed(&show));
        }
        eprintln!(
            "{solver:?}: 4 s after the arrival {settled:.4} m/s, worst of the next second {worst:.4}"
        );
        // (WCSPH, at the paper's slow-motion gravity, still sloshes at 4 s;
        // its rest beside a still block is checked on its own above.)
        if solver == SolverKind::Flip {
            assert!(
                worst < 1.5 * settled + 1e-3,
                "{solver:?}: energy grows beside a still block"
            );
        }
        assert_eq!(show.particles().len(), n, "{solver:?}: particles lost");
        // The visitor leaves at 6 s: the water flows back into the hole.
        run(&mut show, 90);
        assert!(show.shadow().is_none());
        let rest = ((hi - lo) / show.config().sph.particle_spacing * 0.15
            / show.config().sph.particle_spacing) as usize;
        let back = in_hole(&show);
        assert!(
            back > rest / 2,
            "{solver:?}: {back} of {rest} particles back in the hole"
        );
    }
}

#[test]
fn touch_off_leaves_the_pool_alone() {
    let mut show = show(
        SolverKind::Flip,
        0.25,
        Block {
            left: stands_then_leaves,
            width: 6,
            height: 40,
        },
    );
    let mut config = show.config().clone();
    config.show.touch = false;
    show.apply_config(config);
    run(&mut show, 60);
    assert!(show.shadow().is_none());
    assert!(
        show.instances().len() == show.particles().len(),
        "no shadow drawn"
    );
}

/// As `sideways`, at a walking pace: 12 columns over 2 s.
fn walking(t: f64) -> Option<f64> {
    (t >= 0.5).then(|| 4.0 + 12.0 * ((t - 2.0) / 2.0).clamp(0.0, 1.0))
}

/// The pool `depth` deep with a 12 x 8 cm jelly body (density 1, water's)
/// on the floor from `x0` [m] in place of the water there, and no water
/// where the shadow stands (placed by a frame on the empty tank). The
/// body's columns stand where the pool's would for `x0` a whole number of
/// spacings plus a half, and a fraction of a spacing off that elsewhere, as
/// a spawned body lands among the water. Returns the number of links.
fn jelly_on_the_floor(show: &mut Show, depth: f32, x0: f32) -> usize {
    let sph = show.config().sph;
    let s = sph.particle_spacing;
    let mut pool = scenario::settled_tank(&sph, depth);
    show.frame(0.0);
    let shadow = show.shadow().map(|_| extent(show));
    // The body's 12 x 8 lattice points and half a spacing around them.
    let (x1, y1) = (x0 + 11.5 * s, 8.0 * s);
    for i in 0..pool.len() {
        let p = pool.pos()[i];
        let in_body = p.x > x0 - 0.5 * s && p.x < x1 && p.y < y1;
        let in_shadow = shadow.is_some_and(|(lo, hi)| (lo..hi).contains(&p.x));
        if in_body || in_shadow {
            pool.mark_removed(i);
        }
    }
    pool.apply_removals();
    let jelly = scenario::lattice(sph_core::Vec2::new(x0, 0.5 * s), 12, 96, s);
    pool.spawn_body(jelly, sph_core::Material::Jelly, sph.rest_density);
    show.load_scene(pool);
    show.tank().springs().links().len()
}

/// Centre of the jelly particles [m].
fn jelly_centre(show: &Show) -> sph_core::Vec2 {
    let p = show.particles();
    let (sum, n) = (0..p.len())
        .filter(|&i| p.kind()[i] == sph_core::Material::Jelly)
        .fold((sph_core::Vec2::ZERO, 0), |(sum, n), i| {
            (sum + p.pos()[i], n + 1)
        });
    sum / n as f32
}

#[test]
fn a_neutral_jelly_body_stays_where_it_was_placed() {
    // Alone in a still pool and 2 cm beside a still block (column 13, x =
    // 0.77..0.83 m), each at three placements: on the pool's columns, and a
    // quarter and half a spacing off them. Over 10 s its centre moves less
    // than 1 cm: the body has water's density, so nothing lifts or sinks
    // it, and the pool is at rest. (With the springs meeting the pressure
    // solve once a frame, it rose 4 to 18 cm and the pool stirred at 8 cm/s.)
    let cases: [(Pace, &str, f32); 2] = [
        (nobody, "alone", 0.5),
        (stands, "beside a still block", 0.63),
    ];
    for (who, name, x0) in cases {
        for off in [0.0, 0.0025, 0.005] {
            let mut show = show(
                SolverKind::Flip,
                0.25,
                Block {
                    left: who,
                    width: 6,
                    height: 40,
                },
            );
            jelly_on_the_floor(&mut show, 0.25, x0 + off);
            let start = jelly_centre(&show);
            let mut worst = sph_core::Vec2::ZERO;
            for _ in 0..10 {
                run(&mut show, 60);
                let d = (jelly_centre(&show) - start).abs();
                worst = worst.max(d);
            }
            eprintln!(
                "{name}, x0 = {:.4} m: moved {:.1} mm across, {:.1} mm up or down at most; pool at {:.2} mm/s",
                x0 + off,
                worst.x * 1e3,
                worst.y * 1e3,
                mean_speed(&show) * 1e3
            );
            assert!(
                worst.length() < 0.01,
                "{name}, x0 = {} m: the body moved {worst} m",
                x0 + off
            );
        }
    }
}

/// How a push of a jelly body went: its centre's move [m], the fraction of
/// its particles left behind the block, the fraction of its links kept.
#[derive(Debug)]
struct Push {
    moved: f32,
    behind: f32,
    kept: f32,
}

/// A 12 x 8 cm jelly body on the floor from `x0`, ahead of a block that
/// stands at x = 0.32 m and moves on at `pace` from 2 s; `frames` after it
/// set off.
fn push_jelly(pace: Pace, x0: f32, frames: u32) -> Push {
    let mut show = show(
        SolverKind::Flip,
        0.25,
        Block {
            left: pace,
            width: 6,
            height: 40,
        },
    );
    let links = jelly_on_the_floor(&mut show, 0.25, x0);
    assert!(links > 200, "{links} links");
    run(&mut show, 120);
    let before = jelly_centre(&show).x;
    run(&mut show, frames);
    let moved = jelly_centre(&show).x - before;
    let (lo, _) = extent(&show);
    let p = show.particles();
    let jelly: Vec<usize> = (0..p.len())
        .filter(|&i| p.kind()[i] == sph_core::Material::Jelly)
        .collect();
    let behind = jelly.iter().filter(|&&i| p.pos()[i].x < lo).count();
    Push {
        moved,
        behind: behind as f32 / jelly.len() as f32,
        kept: show.tank().springs().links().len() as f32 / links as f32,
    }
}

#[test]
fn a_moving_block_pushes_a_body_of_jelly_across_the_tank() {
    // At a walking pace (12 columns over 2 s) and at 1.2 m/s, faster than
    // half the block's width a frame (what it sweeps over, it must push
    // ahead, not let through). Where a body ends up after a blow is chaotic:
    // the test is an ensemble of six placements across one spacing, and five
    // of six must pass. A pass: the centre moved at least 20 cm (the block
    // moves 60 cm; pushed bodies move 53 to 75 cm), at most a tenth of the
    // particles are behind the block (torn-off bits a wave throws over its
    // top; a body swept over ends 9 cm behind its start), and at the walking
    // pace 80% of the links kept (all were, in every placement measured; at
    // 1.2 m/s the blow tears the jelly, as 60 Hz springs carry a push of a
    // few m/s, and 16 to 27% were kept).
    let s = 0.01;
    for (pace, name, frames, whole) in [
        (walking as Pace, "walking", 150, true),
        (sideways, "at 1.2 m/s", 60, false),
    ] {
        let mut passed = 0;
        for k in 0..6 {
            let x0 = 0.48 + s * k as f32 / 6.0;
            let push = push_jelly(pace, x0, frames);
            let ok = push.moved > 0.2 && push.behind <= 0.1 && (!whole || push.kept >= 0.8);
            eprintln!(
                "{name}, x0 = {x0:.4} m: {push:?}{}",
                if ok { "" } else { " FAILED" }
            );
            passed += ok as u32;
        }
        assert!(passed >= 5, "{name}: {passed} of 6 placements passed");
    }
}
