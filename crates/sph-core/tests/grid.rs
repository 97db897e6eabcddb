//! The grid's neighbour search finds exactly the pairs of an O(n²) scan.

use proptest::prelude::*;
use sph_core::{Grid, Vec2};

fn brute_force(pos: &[Vec2], radius: f32) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for i in 0..pos.len() {
        for j in 0..pos.len() {
            if i != j && (pos[j] - pos[i]).length_squared() < radius * radius {
                pairs.push((i, j));
            }
        }
    }
    pairs
}

fn grid_pairs(pos: &[Vec2], w: f32, h: f32, radius: f32) -> Vec<(usize, usize)> {
    let mut grid = Grid::default();
    grid.build(pos, w, h, radius);
    let mut pairs = Vec::new();
    for i in 0..pos.len() {
        grid.for_each_neighbour(pos, i, radius, |j| pairs.push((i, j)));
    }
    pairs.sort_unstable();
    pairs
}

/// A point, often snapped onto a cell border or onto the tank walls.
fn point(w: f32, h: f32, cell: f32) -> impl Strategy<Value = Vec2> {
    (0.0..=w, 0.0..=h, 0u8..4).prop_map(move |(x, y, snap)| match snap {
        0 => Vec2::new((x / cell).round() * cell, y),
        1 => Vec2::new(x, (y / cell).round() * cell),
        2 => Vec2::new((x / cell).round() * cell, (y / cell).round() * cell).min(Vec2::new(w, h)),
        _ => Vec2::new(x, y),
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    #[test]
    fn grid_equals_brute_force(pos in prop::collection::vec(point(0.3, 0.2, 0.02), 0..400)) {
        let expected = brute_force(&pos, 0.02);
        let got = grid_pairs(&pos, 0.3, 0.2, 0.02);
        prop_assert_eq!(got, expected);
    }

    #[test]
    fn sorted_order_is_a_permutation_grouped_by_cell(pos in prop::collection::vec(point(0.1, 0.1, 0.02), 1..300)) {
        let mut grid = Grid::default();
        grid.build(&pos, 0.1, 0.1, 0.02);
        let mut seen = vec![false; pos.len()];
        for (k, &i) in grid.order().iter().enumerate() {
            prop_assert!(!seen[i as usize]);
            seen[i as usize] = true;
            prop_assert_eq!(grid.rank()[i as usize] as usize, k);
            prop_assert_eq!(grid.sorted_cell()[k], grid.cell_of()[i as usize]);
        }
        prop_assert!(grid.sorted_cell().windows(2).all(|w| w[0] <= w[1]));
    }

    /// The sort of points held as two columns (WCSPH's cell-ordered copy,
    /// sorted again each substep) is the sort of the same points as vectors,
    /// also when they come nearly in cell order already, as they do there.
    #[test]
    fn columns_sort_as_vectors_do(pos in prop::collection::vec(point(0.3, 0.2, 0.02), 0..400), presorted: bool) {
        let mut pos = pos;
        if presorted {
            pos.sort_by(|a, b| ((a.y / 0.02) as u32, a.x).partial_cmp(&((b.y / 0.02) as u32, b.x)).unwrap());
        }
        let (nx, ny) = (15, 10);
        let mut vectors = Grid::default();
        vectors.build_cells(&pos, nx, ny, 0.02);
        let x: Vec<f32> = pos.iter().map(|p| p.x).collect();
        let y: Vec<f32> = pos.iter().map(|p| p.y).collect();
        let mut columns = Grid::default();
        columns.build_cells_xy(&x, &y, nx, ny, 0.02);
        prop_assert_eq!(&columns.order(), &vectors.order());
        prop_assert_eq!(&columns.cell_start(), &vectors.cell_start());
        prop_assert_eq!(&columns.sorted_cell(), &vectors.sorted_cell());
        prop_assert!(columns.rank().is_empty(), "build_cells_xy leaves rank empty");
    }
}

#[test]
fn a_tank_not_a_multiple_of_the_cell_size_and_outside_points() {
    // Points on the far walls and slightly outside are clamped into border
    // cells and still find each other.
    let pos = vec![
        Vec2::new(0.305, 0.2),
        Vec2::new(0.3, 0.199),
        Vec2::new(-0.001, 0.0),
        Vec2::new(0.005, 0.003),
    ];
    assert_eq!(grid_pairs(&pos, 0.305, 0.2, 0.02), brute_force(&pos, 0.02));
}

/// Points outside the tank, NaN and infinite coordinates land in the border
/// cells, the same ones for both builders (`build_cells_xy` converts eight
/// coordinates at a time, `build_cells` one), in the vector part and in the
/// tail.
#[test]
fn outside_nan_and_infinite_points_land_in_border_cells_in_both_builders() {
    let (nx, ny, cell) = (15, 10, 0.02);
    let odd = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        -0.5,
        -1e-9,
        0.0,
        0.299_999,
        0.3,
        0.31,
        1e12,
        -1e12,
        0.1,
        0.019_999,
    ];
    let pos: Vec<Vec2> = odd
        .iter()
        .flat_map(|&x| odd.iter().map(move |&y| Vec2::new(x, y)))
        .collect();
    // The cell as `as usize` (saturating, NaN to 0) and a clamp give it.
    let expected = |p: &Vec2| {
        let cx = ((p.x / cell) as usize).min(nx - 1);
        let cy = ((p.y / cell) as usize).min(ny - 1);
        (cy * nx + cx) as u32
    };
    let mut vectors = Grid::default();
    vectors.build_cells(&pos, nx, ny, cell);
    let x: Vec<f32> = pos.iter().map(|p| p.x).collect();
    let y: Vec<f32> = pos.iter().map(|p| p.y).collect();
    let mut columns = Grid::default();
    columns.build_cells_xy(&x, &y, nx, ny, cell);
    for (i, p) in pos.iter().enumerate() {
        assert_eq!(vectors.cell_of()[i], expected(p), "build_cells at {p}");
        assert_eq!(columns.cell_of()[i], expected(p), "build_cells_xy at {p}");
    }
    assert_eq!(columns.order(), vectors.order());
}

/// Uniform numbers in [0, 1) from a fixed `seed` (xorshift32): the same
/// sequence on every run.
fn uniform(mut seed: u32) -> impl FnMut() -> f32 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        (seed >> 8) as f32 / (1 << 24) as f32
    }
}

/// The sort splits large inputs among as many tasks as there are threads,
/// each for its own range of cells: on any number of threads it gives the
/// order of a plain stable sort by cell, for points in no order and for
/// points nearly in cell order (as WCSPH's copy comes to it).
#[test]
fn the_parallel_sort_is_a_stable_sort_on_any_number_of_threads() {
    let (w, h, cell) = (0.6f32, 0.4f32, 0.01f32);
    let (nx, ny) = (60, 40);
    let mut unit = uniform(0x2545_f491);
    // Water in the lower half (most cells above stay empty), some outside.
    let scattered: Vec<Vec2> = (0..30_000)
        .map(|_| Vec2::new(unit() * w * 1.02 - 0.01, unit() * h * 0.5))
        .collect();
    let mut nearly = scattered.clone();
    let key = |p: &Vec2| ((p.y / cell) as u32, (p.x / cell) as u32);
    nearly.sort_by_key(key);
    for k in (0..nearly.len()).step_by(97) {
        let j = (k + 300).min(nearly.len() - 1);
        nearly.swap(k, j);
    }
    // A body in mid-air: the lowest and the highest cells are empty.
    let floating: Vec<Vec2> = nearly
        .iter()
        .map(|p| Vec2::new(p.x, p.y + 0.3 * h))
        .collect();
    for pos in [scattered, nearly, floating] {
        let mut reference = Grid::default();
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| reference.build_cells(&pos, nx, ny, cell));
        let mut expected: Vec<u32> = (0..pos.len() as u32).collect();
        expected.sort_by_key(|&i| reference.cell_of()[i as usize]);
        assert_eq!(reference.order(), expected, "one thread");
        // Each cell starts after the points of all cells before it.
        let mut starts = vec![0u32; nx * ny + 1];
        for &c in reference.cell_of() {
            starts[c as usize + 1] += 1;
        }
        for c in 0..nx * ny {
            starts[c + 1] += starts[c];
        }
        assert_eq!(reference.cell_start(), starts, "cell starts");
        for (k, &i) in reference.order().iter().enumerate() {
            assert_eq!(reference.rank()[i as usize], k as u32, "rank inverts order");
        }
        for threads in [2, 3, 7] {
            let mut grid = Grid::default();
            let mut vectors = Grid::default();
            let x: Vec<f32> = pos.iter().map(|p| p.x).collect();
            let y: Vec<f32> = pos.iter().map(|p| p.y).collect();
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| grid.build_cells_xy(&x, &y, nx, ny, cell));
            assert_eq!(grid.order(), expected, "{threads} threads");
            assert_eq!(
                grid.cell_start(),
                reference.cell_start(),
                "{threads} threads"
            );
            assert_eq!(
                grid.sorted_cell(),
                reference.sorted_cell(),
                "{threads} threads"
            );
            // The ranks are written by one task per range of particles.
            pool.install(|| vectors.build_cells(&pos, nx, ny, cell));
            assert_eq!(vectors.order(), expected, "{threads} threads");
            assert_eq!(vectors.rank(), reference.rank(), "{threads} threads");
        }
    }
}

/// Sorting from the last build's order: within a cell the particles keep
/// that order, on any number of threads; the first build, and one after a
/// build of another count, keep the index order.
#[test]
fn a_sort_from_the_last_order_is_a_stable_sort_of_that_order() {
    let (nx, ny, cell) = (60, 40, 0.01f32);
    let mut unit = uniform(0x9e37_79b9);
    // Water stirred for long: positions in no order, then moved by up to
    // half a cell (many change cells), then some points outside.
    let before: Vec<Vec2> = (0..20_000)
        .map(|_| Vec2::new(unit() * 0.6, unit() * 0.25))
        .collect();
    let mut after: Vec<Vec2> = before
        .iter()
        .map(|p| *p + Vec2::new(unit() - 0.5, unit() - 0.5) * cell)
        .collect();
    after[7] = Vec2::new(-1.0, f32::NAN);
    after[9] = Vec2::new(2.0, 1.0);
    let mut plain = Grid::default();
    plain.build_cells(&after, nx, ny, cell);
    for threads in [1, 2, 3, 7] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut grid = Grid::default();
        // Another count first: the index order.
        pool.install(|| grid.build_cells_from_last_order(&before[..500], nx, ny, cell));
        let mut first = Grid::default();
        first.build_cells(&before[..500], nx, ny, cell);
        assert_eq!(
            grid.order(),
            first.order(),
            "{threads} threads, first build"
        );
        pool.install(|| grid.build_cells_from_last_order(&before, nx, ny, cell));
        let last = grid.order().to_vec();
        pool.install(|| grid.build_cells_from_last_order(&after, nx, ny, cell));
        let mut expected = last.clone();
        expected.sort_by_key(|&i| plain.cell_of()[i as usize]);
        assert_eq!(grid.order(), expected, "{threads} threads");
        assert_eq!(grid.cell_of(), plain.cell_of(), "{threads} threads");
        assert_eq!(grid.cell_start(), plain.cell_start(), "{threads} threads");
        assert_eq!(grid.sorted_cell(), plain.sorted_cell(), "{threads} threads");
        for (k, &i) in grid.order().iter().enumerate() {
            assert_eq!(grid.rank()[i as usize], k as u32, "rank inverts order");
        }
        assert_ne!(
            grid.order(),
            plain.order(),
            "the within-cell order is the last one's"
        );
    }
}

/// One grid sorting one body after another gives each the starts a fresh
/// grid gives it: the body moving up the tank, down, to one side, emptied,
/// another count, another shape. (The sort writes the starts outside the
/// occupied cells only where the last sort left them otherwise.)
#[test]
fn a_grid_used_again_gives_the_starts_of_a_fresh_one() {
    let cell = 0.01f32;
    let mut unit = uniform(0x5151_2323);
    let body = |n: usize, (x0, y0): (f32, f32), unit: &mut dyn FnMut() -> f32| -> Vec<Vec2> {
        (0..n)
            .map(|_| Vec2::new(x0 + unit() * 0.1, y0 + unit() * 0.05))
            .collect()
    };
    let mut grid = Grid::default();
    let scenes = [
        (3000, (0.1, 0.02), 60, 40),
        (3000, (0.1, 0.3), 60, 40),
        (3000, (0.4, 0.15), 60, 40),
        (3000, (0.05, 0.01), 60, 40),
        (0, (0.0, 0.0), 60, 40),
        (3000, (0.3, 0.2), 60, 40),
        (2000, (0.3, 0.1), 60, 40),
        (2000, (0.2, 0.05), 40, 60),
        (2000, (0.25, 0.3), 40, 60),
    ];
    for (k, &(n, at, nx, ny)) in scenes.iter().enumerate() {
        let pos = body(n, at, &mut unit);
        let (x, y): (Vec<f32>, Vec<f32>) = pos.iter().map(|p| (p.x, p.y)).unzip();
        let mut fresh = Grid::default();
        fresh.build_cells_xy(&x, &y, nx, ny, cell);
        grid.build_cells_xy(&x, &y, nx, ny, cell);
        assert_eq!(grid.cell_start(), fresh.cell_start(), "scene {k}: xy");
        let mut fresh = Grid::default();
        fresh.build_cells(&pos, nx, ny, cell);
        grid.build_cells(&pos, nx, ny, cell);
        assert_eq!(grid.cell_start(), fresh.cell_start(), "scene {k}");
        assert_eq!(grid.order(), fresh.order(), "scene {k}");
    }
}
