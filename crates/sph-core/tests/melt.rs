//! Colours that melt together where the water mixes ([`sph_core::melt`]),
//! judged on FLIP's water: a stirred pool's colours spread less and less
//! with melting on and not at all with it off, the pool's mean colour is
//! kept, still water keeps its streaks, jelly keeps its colours.

use sph_core::{Material, Melt, Params, Particles, Solver, scenario};

const FRAME: f32 = 1.0 / 60.0;

/// The sum over red, green and blue of the standard deviation of the water
/// particles' colours: how far from one hue the water is.
fn spread(p: &Particles) -> f64 {
    let water: Vec<[f32; 3]> = p
        .color()
        .iter()
        .zip(p.kind())
        .filter(|(_, k)| **k == Material::Water)
        .map(|(c, _)| *c)
        .collect();
    let n = water.len() as f64;
    (0..3)
        .map(|ch| {
            let mean = water.iter().map(|c| c[ch] as f64).sum::<f64>() / n;
            let var = water
                .iter()
                .map(|c| (c[ch] as f64 - mean).powi(2))
                .sum::<f64>()
                / n;
            var.sqrt()
        })
        .sum()
}

/// The water particles' mean colour.
fn mean(p: &Particles) -> [f64; 3] {
    let mut sum = [0.0; 3];
    let mut n = 0.0;
    for (c, k) in p.color().iter().zip(p.kind()) {
        if *k == Material::Water {
            for ch in 0..3 {
                sum[ch] += c[ch] as f64;
            }
            n += 1.0;
        }
    }
    sum.map(|s| s / n)
}

/// A dam break 0.6 m square in a tank 1.2 m wide, its left half red and
/// its right half blue, every tenth particle jelly (green): stirred by its
/// own collapse and the slosh after it.
fn two_colour_dam_break() -> (Params, Particles) {
    let mut params = Params::default();
    params.tank.width = 1.2;
    params.tank.height = 0.9;
    let mut p = scenario::dam_break(&params, 0.6, 0.6);
    let colors: Vec<[f32; 3]> = p
        .pos()
        .iter()
        .map(|x| {
            if x.x < 0.3 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            }
        })
        .collect();
    p.color_mut().copy_from_slice(&colors);
    for i in (0..p.len()).step_by(10) {
        p.kind_mut()[i] = Material::Jelly;
        p.color_mut()[i] = [0.0, 1.0, 0.0];
    }
    (params, p)
}

/// `seconds` of FLIP with the melting pass after each frame, as the tank
/// runs it; the spread every second.
fn run(params: &Params, p: &mut Particles, seconds: usize) -> Vec<f64> {
    let mut solver = Solver::for_params(params);
    let mut melt = Melt::default();
    let mut spreads = vec![spread(p)];
    for f in 1..=seconds * 60 {
        solver.step_frame(p, params, FRAME);
        melt.apply(p, params, FRAME);
        if f % 60 == 0 {
            spreads.push(spread(p));
        }
    }
    spreads
}

#[test]
fn a_stirred_pool_melts_into_one_hue_with_melting_on_and_keeps_its_colours_off() {
    let (mut params, start) = two_colour_dam_break();
    let mut on = start.clone();
    let spreads = run(&params, &mut on, 30);
    // The melting is an average whose weights sum to one both ways (a
    // doubly stochastic map), so the spread can only fall; the flow moves
    // colours and never changes them. Rounding aside (1e-6).
    for (t, pair) in spreads.windows(2).enumerate() {
        assert!(
            pair[1] <= pair[0] + 1e-6,
            "rose in second {}: {spreads:?}",
            t + 1
        );
    }
    // The first second of the collapse barely melts (the water moves as
    // one); half a minute of sloshing melts the two halves well on their
    // way to one hue (0.52 of the spread left at the defaults; 0.6 allows
    // for a change of the flow's details).
    assert!(spreads[1] > 0.95 * spreads[0], "{spreads:?}");
    assert!(spreads[30] < 0.6 * spreads[0], "{spreads:?}");
    // The water's mean colour is kept: the melting moves colour, it makes
    // none (float rounding over 1,800 passes of ~3,000 particles: 1e-4).
    let (before, after) = (mean(&start), mean(&on));
    for ch in 0..3 {
        assert!(
            (before[ch] - after[ch]).abs() < 1e-4,
            "{before:?} -> {after:?}"
        );
    }
    // Jelly keeps its own colour.
    for (c, k) in on.color().iter().zip(on.kind()) {
        if *k == Material::Jelly {
            assert_eq!(*c, [0.0, 1.0, 0.0]);
        }
    }
    params.melt.rate = 0.0;
    let mut off = start.clone();
    run(&params, &mut off, 2);
    assert_eq!(off.color(), start.color(), "melting off changed colours");
}

#[test]
fn still_water_keeps_its_streaks() {
    let mut params = Params::default();
    params.tank.width = 0.6;
    params.tank.height = 0.6;
    let mut p = scenario::settled_tank(&params, 0.4);
    // Horizontal streaks 4 cm high, red and blue in turn.
    let colors: Vec<[f32; 3]> = p
        .pos()
        .iter()
        .map(|x| {
            if (x.y / 0.04) as i32 % 2 == 0 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            }
        })
        .collect();
    p.color_mut().copy_from_slice(&colors);
    // Let it come to rest first, without melting.
    let mut solver = Solver::for_params(&params);
    for _ in 0..120 {
        solver.step_frame(&mut p, &params, FRAME);
    }
    let spreads = run(&params, &mut p, 10);
    // Ten seconds left still: the streaks are as sharp as they were, to a
    // percent (what stirs is the last settling of a lattice poured at rest).
    assert!(
        spreads[10] > 0.99 * spreads[0],
        "streaks faded: {:.3} -> {:.3}",
        spreads[0],
        spreads[10]
    );
}

#[test]
fn melting_gives_the_same_bits_on_one_thread_and_on_two() {
    let (params, start) = two_colour_dam_break();
    let mut stirred = start.clone();
    let mut solver = Solver::for_params(&params);
    for _ in 0..60 {
        solver.step_frame(&mut stirred, &params, FRAME);
    }
    let melted = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut p = stirred.clone();
        let mut melt = Melt::default();
        pool.install(|| {
            for _ in 0..20 {
                melt.apply(&mut p, &params, FRAME);
            }
        });
        p.color().to_vec()
    };
    let one = melted(1);
    assert_ne!(one, stirred.color(), "nothing melted");
    assert_eq!(one, melted(2));
}
