use super::*;

/// A small deterministic generator, so tests need no crate and repeat exactly.
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

fn brute_force<const D: usize>(
    positions: &[Vector<D>],
    i: usize,
    radius: f64,
    periodic: [bool; D],
    period: Vector<D>,
) -> Vec<usize> {
    let mut found = Vec::new();
    for (j, &x_j) in positions.iter().enumerate() {
        let mut r = positions[i] - x_j;
        for k in 0..D {
            if periodic[k] {
                r[k] -= period[k] * (r[k] / period[k]).round();
            }
        }
        if r.norm_squared() < radius * radius {
            found.push(j);
        }
    }
    found
}

fn check<const D: usize>(periodic: [bool; D], seed: u64) {
    let mut state = seed;
    let min = Vector::<D>::splat(-0.5);
    let max = Vector::<D>::splat(0.5);
    let radius = 0.13;
    let mut positions: Vec<Vector<D>> = (0..600)
        .map(|_| {
            let mut p = Vector::zero();
            for k in 0..D {
                p[k] = -0.5 + lcg(&mut state);
            }
            p
        })
        .collect();
    // Pairs exactly at the cut-off (excluded: the test is r < radius) and just inside it,
    // and particles on cell faces.
    positions.push(Vector::zero());
    let mut at_cut = Vector::zero();
    at_cut[0] = radius;
    positions.push(at_cut);
    let mut inside = Vector::zero();
    inside[0] = -(radius - 1e-12);
    positions.push(inside);
    let mut edge = Vector::zero();
    edge[0] = 0.5 - 1e-9;
    positions.push(edge);
    // A particle outside an open grid, which must still be found by its neighbours (along
    // a periodic axis the solver wraps every particle into the box first).
    if !periodic[0] {
        let mut outside = Vector::zero();
        outside[0] = -0.55;
        positions.push(outside);
    }

    let mut grid = CellGrid::new(min, max, radius, periodic).unwrap();
    grid.rebuild(&positions);
    for i in 0..positions.len() {
        let mut found = Vec::new();
        grid.for_each_neighbour(positions[i], &positions, radius, |j, _, _| found.push(j));
        found.sort_unstable();
        let expected = brute_force(&positions, i, radius, periodic, max - min);
        assert_eq!(found, expected, "particle {i}");
    }
}

/// Particles in two clusters that fill a small part of the grid (near the low end of axis 0,
/// at both ends of axis 1), and queries from points all over it, against brute force: the
/// columns outside the particles' are empty, across a periodic side too.
fn check_clustered<const D: usize>(periodic: [bool; D], seed: u64) {
    let mut state = seed;
    let (min, max) = (Vector::<D>::splat(-0.5), Vector::<D>::splat(0.5));
    let radius = 0.13;
    let positions: Vec<Vector<D>> = (0..400)
        .map(|n| {
            let mut p = Vector::zero();
            for k in 0..D {
                p[k] = -0.5 + 0.25 * lcg(&mut state);
            }
            if n % 2 == 1 {
                p[1] = 0.5 - 0.2 * lcg(&mut state);
            }
            p
        })
        .collect();
    let mut grid = CellGrid::new(min, max, radius, periodic).unwrap();
    grid.rebuild(&positions);
    let cells: usize = grid.cells.iter().product();
    let span = grid.occupied.end() - grid.occupied.start();
    assert!(
        span * 2 < cells,
        "the starts a rebuild writes cover the particles' columns ({span} cells of {cells})"
    );
    let mut queries = positions.clone();
    queries.extend((0..200).map(|_| {
        let mut q = Vector::zero();
        for k in 0..D {
            q[k] = -0.5 + lcg(&mut state);
        }
        q
    }));
    for (n, &x) in queries.iter().enumerate() {
        let mut found = Vec::new();
        grid.for_each_neighbour(x, &positions, radius, |j, _, _| found.push(j));
        found.sort_unstable();
        let mut all = positions.clone();
        all.push(x);
        let mut expected = brute_force(&all, positions.len(), radius, periodic, max - min);
        expected.retain(|&j| j < positions.len());
        assert_eq!(found, expected, "query {n}");
    }
}

#[test]
fn matches_brute_force_where_the_particles_fill_a_small_box() {
    check_clustered::<2>([false, false], 11);
    check_clustered::<2>([true, true], 12);
    check_clustered::<3>([false, false, false], 13);
    check_clustered::<3>([true, true, false], 14);
}

#[test]
fn matches_brute_force_in_2d_and_3d() {
    check::<2>([false, false], 1);
    check::<3>([false, false, false], 2);
}

#[test]
fn matches_brute_force_across_periodic_axes() {
    check::<2>([true, false], 3);
    check::<2>([true, true], 4);
    check::<3>([false, true, true], 5);
}

#[test]
fn counting_sort_is_stable_and_complete() {
    let positions: Vec<Vector<2>> = (0..50)
        .map(|i| Vector([(i % 7) as f64 * 0.1, (i % 3) as f64 * 0.1]))
        .collect();
    let mut grid = CellGrid::new(Vector([0.0, 0.0]), Vector([1.0, 1.0]), 0.1, [false; 2]).unwrap();
    grid.rebuild(&positions);
    let mut order = grid.cell_order().to_vec();
    // Within each cell, indices ascend: the sort is stable.
    for c in 0..grid.cell_count() {
        let slice = &order[grid.start(c)..grid.start(c + 1)];
        assert!(slice.windows(2).all(|w| w[0] < w[1]));
    }
    order.sort_unstable();
    assert_eq!(order, (0..50).collect::<Vec<u32>>());
}

#[test]
fn short_periodic_axis_is_refused() {
    assert!(
        CellGrid::<2>::new(Vector([0.0, 0.0]), Vector([0.2, 1.0]), 0.1, [true, false]).is_err()
    );
    assert!(
        CellGrid::<2>::new(Vector([0.0, 0.0]), Vector([0.25, 1.0]), 0.1, [true, false]).is_ok()
    );
}
