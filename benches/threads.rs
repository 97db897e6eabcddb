//! Two threads against one, frame by frame: solver frames are stepped
//! alternately in a one-thread and a two-thread rayon pool (in pairs, which
//! pool goes first alternating; each timed frame follows untimed ones on its
//! pool, [`LEAD_IN`]), so both halves of a pair see the same state of the machine and
//! nearly the same state of the water. A machine whose
//! speed drifts by tens of percent within a minute (shared hosts do) then
//! still gives a steady ratio: the median of the pairs' ratios. Each stage's
//! time comes from the solver's own counters, so the per-pass split is of the
//! real frame. Cases whose frame fits the display's tick are also stepped
//! as the exhibition paces them, a frame a tick (the `paced 60 Hz` row).
//!
//! `cargo bench --bench threads` (under a minute after the build);
//! `RUTSUBO_BENCH_QUICK=1 cargo bench --bench threads` for fewer, smaller
//! cases; `cargo bench --bench threads -- flip` runs the cases whose name
//! holds `flip`. Cases: WCSPH's falling block at 100,000 (the `simulate --scenario
//! block` scene) and its dam break at 6,144 (one body), FLIP's settled tank
//! 1.3 m deep at 50,000 and 400,000, the same tank at 50,000 stirred (its
//! particles' index order shuffled, as in water that has mixed for long, and
//! put in cell order every 60 frames as the show's tank does), and FLIP's
//! dam break in its flow at 50,000.

mod common;

use common::{filter_words, median, names};
use sph_core::{Material, NewParticle, Params, Particles, Solver, scenario};
use std::time::{Duration, Instant};

const FRAME: f32 = 1.0 / 60.0;

struct Case {
    name: String,
    params: Params,
    particles: Particles,
    /// Frames stepped before timing (on two threads).
    warm_up: usize,
    /// Pairs of timed frames.
    pairs: usize,
    /// Whether the particles are put in the solver's cell order every
    /// [`REORDER_EVERY`] frames, untimed, as the show's tank does.
    reorder: bool,
}

/// Frames between two reorders (the show's `tank::REORDER_EVERY`).
const REORDER_EVERY: usize = 60;

/// `particles` with their index order shuffled (from a fixed seed): water
/// that has mixed for long holds its particles in no order.
fn stirred(particles: &Particles, rest_density: f32) -> Particles {
    let mut out = Particles::default();
    out.spawn_body(
        scenario::stirred_order(particles.len(), 1)
            .into_iter()
            .map(|i| NewParticle {
                pos: particles.pos()[i],
                vel: particles.vel()[i],
                color: particles.color()[i],
            }),
        Material::Water,
        rest_density,
    );
    out
}

fn cases(quick: bool) -> Vec<Case> {
    let mut out = Vec::new();
    let scale = |full: usize| if quick { full.div_ceil(3) } else { full };
    let wcsph = |n: usize, block: bool, pairs: usize| {
        let mut params = Params::paper_wcsph();
        let particles = if block {
            scenario::falling_block(&mut params, n)
        } else {
            scenario::dam_break_with(&mut params, n)
        };
        let scene = if block { "falling block" } else { "dam break" };
        Case {
            name: format!("wcsph {scene} {n}"),
            params,
            particles,
            warm_up: 5,
            pairs,
            reorder: false,
        }
    };
    let flip_settled = |n: usize, pairs: usize, stir: bool| {
        let mut params = Params::default();
        let s = params.particle_spacing;
        params.tank.width = n as f32 * s * s / 1.3;
        params.tank.height = 1.5 * 1.3;
        let mut particles = scenario::settled_tank_with(&mut params, n);
        if stir {
            particles = stirred(&particles, params.rest_density);
        }
        Case {
            name: format!("flip {} tank {n}", if stir { "stirred" } else { "settled" }),
            params,
            particles,
            warm_up: 30,
            pairs,
            reorder: stir,
        }
    };
    if quick {
        out.push(wcsph(25_000, true, scale(20)));
    } else {
        out.push(wcsph(100_000, true, 20));
    }
    out.push(wcsph(6144, false, scale(40)));
    out.push(flip_settled(50_000, scale(40), false));
    if !quick {
        out.push(flip_settled(400_000, 16, false));
    }
    out.push(flip_settled(50_000, scale(40), true));
    let mut params = Params::default();
    let particles = scenario::dam_break_with(&mut params, 50_000);
    out.push(Case {
        name: "flip dam break 50000".into(),
        params,
        particles,
        warm_up: 10,
        pairs: scale(40),
        reorder: false,
    });
    out
}

/// One timed frame: its wall time and each stage's.
struct Sample {
    frame: Duration,
    stages: Vec<(&'static str, Duration)>,
}

/// Work a pool steps, untimed, before each timed frame. Frames follow each
/// other on one pool in the exhibition, and a pool that sat idle through
/// the other pool's frames pays for waking its threads at first. On a
/// virtual machine the host also takes a while to give an idle virtual core
/// its full share again: after 17 frames of the one-thread pool, FLIP's
/// settled 50,000 took 5.5, 7.0, 7.1, 6.6, 6.6, 5.9, 5.3, 5.1, 5.0 and then
/// 4.8-5.0 ms a frame on two threads (means of 30 switches), steady from
/// about 50 ms on. With one lead-in frame, as this bench had, the timed
/// frame was the second, and the ratio read 1.16-1.50x where five lead-in
/// frames gave 1.80-1.83x, in back-to-back runs.
const LEAD_IN: Duration = Duration::from_millis(60);

/// One timed frame on `pool`, after untimed ones on the same pool for at
/// least [`LEAD_IN`] (and at least one); also the frames stepped in all.
fn step(pool: &rayon::ThreadPool, solver: &mut Solver, case: &mut Case) -> (Sample, usize) {
    let lead_in = Instant::now();
    let mut frames = 1;
    pool.install(|| solver.step_frame(&mut case.particles, &case.params, FRAME));
    while lead_in.elapsed() < LEAD_IN {
        pool.install(|| solver.step_frame(&mut case.particles, &case.params, FRAME));
        frames += 1;
    }
    solver.counters.reset();
    let t = Instant::now();
    pool.install(|| solver.step_frame(&mut case.particles, &case.params, FRAME));
    let sample = Sample {
        frame: t.elapsed(),
        stages: solver.counters.stages().to_vec(),
    };
    (sample, frames + 1)
}

/// A frame on `pool` as the exhibition steps it when the solver is faster
/// than the display: each frame starts on the display's tick, so the pool's
/// threads sit idle for the rest of the tick. Three such frames, the third
/// timed.
fn paced_step(pool: &rayon::ThreadPool, solver: &mut Solver, case: &mut Case) -> Duration {
    let tick = Duration::from_secs_f32(FRAME);
    let mut elapsed = Duration::ZERO;
    for _ in 0..3 {
        std::thread::sleep(tick.saturating_sub(elapsed));
        let t = Instant::now();
        pool.install(|| solver.step_frame(&mut case.particles, &case.params, FRAME));
        elapsed = t.elapsed();
    }
    elapsed
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Prints one row: the two medians and the median of the pairs' ratios.
fn row(label: &str, one: &[f64], two: &[f64]) {
    let mut ratios: Vec<f64> = one
        .iter()
        .zip(two)
        .filter(|(_, b)| **b > 0.0)
        .map(|(a, b)| a / b)
        .collect();
    let (lo, hi) = ratios.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
        (lo.min(*r), hi.max(*r))
    });
    eprintln!(
        "  {label:<11} {:>9.3} ms {:>9.3} ms   {:>5.2}x  (pairs {lo:.2}-{hi:.2}x)",
        median(&mut one.to_vec()),
        median(&mut two.to_vec()),
        median(&mut ratios),
    );
}

fn run(case: &mut Case, pools: &[rayon::ThreadPool; 2]) {
    let mut solver = Solver::for_params(&case.params);
    for _ in 0..case.warm_up {
        pools[1].install(|| solver.step_frame(&mut case.particles, &case.params, FRAME));
    }
    let mut samples: [Vec<Sample>; 2] = [Vec::new(), Vec::new()];
    let mut substeps = 0;
    let mut frames = 0;
    let mut next_reorder = 0;
    for pair in 0..case.pairs {
        let first = pair % 2;
        for p in [first, 1 - first] {
            // The reorder between steps, untimed.
            if case.reorder && frames >= next_reorder {
                solver
                    .reorder(&mut case.particles)
                    .expect("the solver's last order covers the tank");
                next_reorder = frames + REORDER_EVERY;
            }
            let (s, stepped) = step(&pools[p], &mut solver, case);
            frames += stepped;
            substeps += solver.counters.substeps;
            samples[p].push(s);
        }
    }
    let n = case.particles.len();
    eprintln!(
        "threads: {} ({n} particles, {:.1} substeps a frame): {} pairs of frames, 1 thread | 2 threads | median ratio of the pairs",
        case.name,
        substeps as f64 / (2 * case.pairs) as f64,
        case.pairs,
    );
    let column =
        |p: usize, f: &dyn Fn(&Sample) -> f64| samples[p].iter().map(f).collect::<Vec<_>>();
    row(
        "frame",
        &column(0, &|s| ms(s.frame)),
        &column(1, &|s| ms(s.frame)),
    );
    let names: Vec<&'static str> = samples[1]
        .first()
        .map_or(Vec::new(), |s| s.stages.iter().map(|(n, _)| *n).collect());
    for name in names {
        let stage = |s: &Sample| {
            s.stages
                .iter()
                .find(|(n, _)| *n == name)
                .map_or(0.0, |(_, d)| ms(*d))
        };
        row(name, &column(0, &stage), &column(1, &stage));
    }
    let frames_two = median(&mut column(1, &|s| s.frame.as_secs_f64()));
    eprintln!(
        "  {:.2e} particle-substeps/s on 2 threads (median frame)",
        n as f64 * substeps as f64 / (2 * case.pairs) as f64 / frames_two
    );
    // Frames that fit the display's tick, also as the exhibition paces them.
    if frames_two < f64::from(FRAME) {
        let mut paced: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
        for pair in 0..case.pairs {
            let first = pair % 2;
            for p in [first, 1 - first] {
                paced[p].push(ms(paced_step(&pools[p], &mut solver, case)));
            }
        }
        row("paced 60 Hz", &paced[0], &paced[1]);
    }
}

fn main() {
    // A filter names this bench (all cases) or words of case names
    // (`cargo bench --bench threads -- flip`); one naming another bench
    // skips it.
    let words = filter_words();
    let all = names(&words, "threads");
    let wanted = |name: &str| all || names(&words, name);
    let quick = std::env::var_os("RUTSUBO_BENCH_QUICK").is_some();
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .expect("a rayon pool")
    };
    let pools = [pool(1), pool(2)];
    for mut case in cases(quick).into_iter().filter(|c| wanted(&c.name)) {
        run(&mut case, &pools);
    }
}
