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
    left: fn(f64) -> Option<f64>,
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

#[test]
fn a_moving_block_pushes_a_body_of_jelly_across_the_tank() {
    // At a walking pace and at 1.2 m/s, faster than half the block's width
    // a frame (what it sweeps over, it must push ahead, not let through).
    // At 1.2 m/s the blow tears the jelly (60 Hz springs carry a push at a
    // few m/s), so only the walking body must stay whole.
    push_jelly(walking, 150, true);
    push_jelly(sideways, 60, false);
}

fn push_jelly(pace: fn(f64) -> Option<f64>, frames: u32, whole: bool) {
    let mut show = show(
        SolverKind::Flip,
        0.25,
        Block {
            left: pace,
            width: 6,
            height: 40,
        },
    );
    // A 12 x 8 cm jelly body on the floor ahead of the block, in place of
    // the water there.
    let sph = show.config().sph;
    let s = sph.particle_spacing;
    let mut pool = scenario::settled_tank(&sph, 0.25);
    let (x0, x1, y1) = (0.5, 0.62, 0.08);
    for i in 0..pool.len() {
        let p = pool.pos()[i];
        if p.x > x0 - 0.5 * s && p.x < x1 + 0.5 * s && p.y < y1 + 0.5 * s {
            pool.mark_removed(i);
        }
    }
    pool.apply_removals();
    let jelly = scenario::lattice(sph_core::Vec2::new(x0, 0.5 * s), 12, 96, s);
    pool.spawn_body(jelly, sph_core::Material::Jelly, sph.rest_density);
    show.load_scene(pool);
    let links = show.tank().springs().links().len();
    assert!(links > 200, "{links} links");
    let jelly_x = |show: &Show| {
        let p = show.particles();
        let xs: Vec<f32> = (0..p.len())
            .filter(|&i| p.kind()[i] == sph_core::Material::Jelly)
            .map(|i| p.pos()[i].x)
            .collect();
        xs.iter().sum::<f32>() / xs.len() as f32
    };
    run(&mut show, 120);
    let before = jelly_x(&show);
    // The block moves from x = 0.32 m to 0.92 m from 2 s on.
    run(&mut show, frames);
    let after = jelly_x(&show);
    let kept = show.tank().springs().links().len();
    eprintln!("jelly centre {before:.3} -> {after:.3} m, links {links} -> {kept}");
    assert!(after > before + 0.2, "jelly centre {before} -> {after}");
    // It was pushed, not swept over: at most a tenth of it is behind the
    // block (torn-off bits the wave throws over the block's top; before
    // the push went ahead, the body's centre ended 9 cm behind its start).
    let (lo, _) = extent(&show);
    let p = show.particles();
    let jelly = (0..p.len()).filter(|&i| p.kind()[i] == sph_core::Material::Jelly);
    let behind = jelly.clone().filter(|&i| p.pos()[i].x < lo).count();
    let total = jelly.count();
    assert!(
        behind * 10 <= total,
        "{behind} of {total} jelly particles behind the block"
    );
    if whole {
        assert!(
            kept * 10 >= links * 8,
            "the body tore apart: {kept} of {links} links"
        );
    }
}
