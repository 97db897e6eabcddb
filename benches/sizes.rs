//! Cost per particle from one body to a full tank: WCSPH dam breaks of
//! 6,144 (one body), 25,000, 100,000 and 400,000 particles, each stepped a
//! few frames in turn, round after round, from the main thread as the app
//! steps them (on rayon's global pool: `RAYON_NUM_THREADS` sets its size).
//! Taking the sizes in turn gives each the same conditions on a machine whose
//! speed drifts; sizes timed one after the other (criterion's groups) do not.
//! Each size steps a number of frames that takes it through the same stage
//! of its collapse: a taller column falls more slowly (its time scale goes
//! as the square root of its height, and the height as the square root of
//! the count), so a size steps frames in proportion to the fourth root of
//! its count. (Stepping every size for the same time instead left the
//! smallest sloshing long after the largest had begun to fall: 1.36x against
//! 1.30x for 6,144 in back-to-back runs.)
//! It prints each size's median particle-substeps per second and its cost
//! per particle against the largest size's.
//!
//! `cargo bench --bench sizes` (about half a minute after the build);
//! `RUTSUBO_BENCH_QUICK=1` for fewer rounds.

mod common;

use common::{filter_words, median, names};
use sph_core::{Params, Particles, Solver, scenario};
use std::time::Instant;

const FRAME: f32 = 1.0 / 60.0;
const SIZES: [usize; 4] = [6144, 25_000, 100_000, 400_000];

struct Case {
    n: usize,
    params: Params,
    particles: Particles,
    solver: Solver,
    /// Particle-substeps per second of each round.
    rates: Vec<f64>,
}

fn main() {
    if !names(&filter_words(), "sizes") {
        return;
    }
    let quick = std::env::var_os("RUTSUBO_BENCH_QUICK").is_some();
    let rounds = if quick { 5 } else { 21 };
    let mut cases: Vec<Case> = SIZES
        .iter()
        .map(|&n| {
            let mut params = Params::paper_wcsph();
            let mut particles = scenario::dam_break_with(&mut params, n);
            let mut solver = Solver::for_params(&params);
            // Let the column start to fall: a moving, not a resting, state.
            for _ in 0..stage_frames(n, 10) {
                solver.step_frame(&mut particles, &params, FRAME);
            }
            Case {
                n,
                params,
                particles,
                solver,
                rates: Vec::new(),
            }
        })
        .collect();
    for _ in 0..rounds {
        for case in &mut cases {
            let frames = stage_frames(case.n, 4);
            case.solver.counters.reset();
            let t = Instant::now();
            for _ in 0..frames {
                case.solver
                    .step_frame(&mut case.particles, &case.params, FRAME);
            }
            let seconds = t.elapsed().as_secs_f64();
            let substeps = case.solver.counters.substeps as f64;
            case.rates.push(case.n as f64 * substeps / seconds);
        }
    }
    eprintln!(
        "sizes: WCSPH dam break on {} threads, {rounds} rounds: median particle-substeps/s, cost per particle against {}",
        rayon::current_num_threads(),
        SIZES[SIZES.len() - 1],
    );
    let largest = median(&mut cases[cases.len() - 1].rates.clone());
    for case in &cases {
        let rate = median(&mut case.rates.clone());
        eprintln!(
            "  {:>7} particles  {:>6.2} M/s  {:.2}x",
            case.n,
            rate / 1e6,
            largest / rate
        );
    }
}

/// Frames that take a dam break of `n` particles as far through its collapse
/// as `at_largest` frames take the largest size's.
fn stage_frames(n: usize, at_largest: usize) -> usize {
    let largest = SIZES[SIZES.len() - 1] as f64;
    let frames = at_largest as f64 * (n as f64 / largest).powf(0.25);
    (frames.round() as usize).max(1)
}
