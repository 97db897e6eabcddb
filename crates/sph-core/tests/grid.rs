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
        for (k, &i) in grid.order.iter().enumerate() {
            prop_assert!(!seen[i as usize]);
            seen[i as usize] = true;
            prop_assert_eq!(grid.rank[i as usize] as usize, k);
            prop_assert_eq!(grid.sorted_cell[k], grid.cell_of[i as usize]);
        }
        prop_assert!(grid.sorted_cell.windows(2).all(|w| w[0] <= w[1]));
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
        prop_assert_eq!(&columns.order, &vectors.order);
        prop_assert_eq!(&columns.cell_start, &vectors.cell_start);
        prop_assert_eq!(&columns.sorted_cell, &vectors.sorted_cell);
        prop_assert_eq!(&columns.rank, &vectors.rank);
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
