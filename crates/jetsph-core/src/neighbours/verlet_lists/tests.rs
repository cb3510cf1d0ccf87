use super::{
    drop_empty_slab_pairs, near_slab_strays, slab_strays, CellGrid, Entry, NeighbourLists, Slab,
    SlabLists, LANES,
};
use crate::neighbours::slot_entries::stored_length;
use crate::vector::Vector;

/// Positions scattered over the unit box, from a fixed generator (the tests repeat).
fn scattered<const D: usize>(count: usize, mut state: u64) -> Vec<Vector<D>> {
    (0..count)
        .map(|_| {
            let mut x = Vector::<D>::zero();
            for k in 0..D {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                x[k] = (state >> 11) as f64 / (1u64 << 53) as f64;
            }
            x
        })
        .collect()
}

/// Each slot's listed slots (the padding, the slot itself, left out), and how many of
/// the slabs are stored wide.
fn listed<const D: usize>(lists: &NeighbourLists<D>, count: usize) -> (Vec<Vec<usize>>, usize) {
    fn add<E: Entry>(slab: Slab<'_, E>, slots: std::ops::Range<usize>, out: &mut [Vec<usize>]) {
        let walked: Vec<_> = slab.lists().collect();
        assert_eq!(walked.len(), slots.len(), "a list for each slot");
        for (list, k) in walked.into_iter().zip(slots) {
            assert_eq!(list.owner(), k);
            assert_eq!(
                list.entry_count() % LANES,
                0,
                "slot {k}'s list is padded to whole lanes"
            );
            out[k].extend(list.slots().filter(|&j| j != k));
        }
    }
    let mut out = vec![Vec::new(); count];
    let mut wide = 0;
    for s in 0..lists.slabs() {
        match lists.slab_lists(s) {
            SlabLists::Near(slab) => add(slab, lists.slab(s), &mut out),
            SlabLists::Far(slab) => {
                wide += 1;
                add(slab, lists.slab(s), &mut out)
            }
        }
    }
    (out, wide)
}

/// Every pair of slots closer than the lists' radius is listed exactly once and no other
/// is, over builds of more particles than before (a slab's lists grow) and of fewer
/// (they shrink); returns how many slabs were stored wide.
fn lists_hold_each_pair_once<const D: usize>(periodic: [bool; D]) -> usize {
    let (support, skin) = (0.1, 0.01);
    let radius = support + skin;
    let mut lists = NeighbourLists::<D>::new(support, skin);
    let mut grid = CellGrid::new(Vector::zero(), Vector::splat(1.0), radius, periodic).unwrap();
    let mut wide = 0;
    for (count, seed) in [(900, 7), (1500, 8), (400, 9)] {
        let positions = scattered::<D>(count, seed);
        grid.rebuild(&positions);
        let order = grid.cell_order().to_vec();
        let at = |k: usize| positions[order[k] as usize];
        lists.build(&grid, at);
        let (listed, wide_slabs) = listed(&lists, count);
        wide += wide_slabs;
        for k in 0..count {
            for j in 0..count {
                if j == k {
                    continue;
                }
                let r = grid.minimum_image(at(k) - at(j));
                let times = listed[k].iter().filter(|&&m| m == j).count()
                    + listed[j].iter().filter(|&&m| m == k).count();
                let expected = usize::from(r.norm_squared() < radius * radius);
                assert_eq!(times, expected, "{count} particles: slots {k} and {j}");
            }
        }
    }
    wide
}

#[test]
fn lists_hold_each_pair_once_in_either_form() {
    // Open axes: every listed slot is a little ahead of its owner, so every slab is narrow.
    assert_eq!(lists_hold_each_pair_once::<2>([false, false]), 0);
    assert_eq!(lists_hold_each_pair_once::<3>([false, false, false]), 0);
    // Across a periodic side a slot lists slots behind it, which only the wide form holds.
    assert!(lists_hold_each_pair_once::<2>([true, true]) > 0);
    assert!(lists_hold_each_pair_once::<3>([false, true, true]) > 0);
}

#[test]
fn slots_that_share_a_cell_list_what_their_own_searches_find_in_the_same_order() {
    // The build walks a cell's forward rows once for all its slots; each slot's list must
    // be what a search of its own finds, entry for entry (the order of the pair sums
    // rests on it), with each slot's own row clipped after it. Scattered particles, a few
    // to a cell in 2D, on open and periodic axes (whose rows wrap cell by cell).
    fn check<const D: usize>(periodic: [bool; D]) {
        let (support, skin) = (0.1, 0.01);
        let radius = support + skin;
        let mut lists = NeighbourLists::<D>::new(support, skin);
        let mut grid = CellGrid::new(Vector::zero(), Vector::splat(1.0), radius, periodic).unwrap();
        let positions = scattered::<D>(1200, 21);
        grid.rebuild(&positions);
        let order = grid.cell_order().to_vec();
        let at = |k: usize| positions[order[k] as usize];
        lists.build(&grid, at);
        let (listed, _) = listed(&lists, positions.len());
        let mut shared = 0;
        for (k, listed) in listed.iter().enumerate() {
            let x_k = at(k);
            shared += usize::from(k > 0 && grid.cell_coords(at(k - 1)) == grid.cell_coords(x_k));
            let mut own = Vec::new();
            let mut stencil = grid.forward_rows(x_k, radius);
            while let Some((range, shift)) = stencil.next() {
                for m in super::forward_part(range, stencil.in_own_row(), k) {
                    if (x_k - shift - at(m)).norm_squared() < radius * radius {
                        own.push(m);
                    }
                }
            }
            assert_eq!(*listed, own, "slot {k}");
        }
        assert!(shared > 50, "slots share cells ({shared})");
    }
    check::<2>([false, false]);
    check::<2>([true, true]);
    check::<3>([true, false, true]);
}

#[test]
fn lists_of_more_than_a_byte_of_chunks_hold_each_pair_once() {
    // 2,600 particles in a corner a tenth of the radius across: each lists every one after
    // it in its cell, so the first lists run to hundreds of chunks, past a byte's lengths.
    let (support, skin) = (0.1, 0.01);
    let radius = support + skin;
    let count = 2600;
    let positions: Vec<Vector<2>> = scattered::<2>(count, 12)
        .into_iter()
        .map(|x| x * (0.1 * radius) + Vector::splat(0.5))
        .collect();
    let mut grid = CellGrid::new(Vector::zero(), Vector::splat(1.0), radius, [false; 2]).unwrap();
    grid.rebuild(&positions);
    let mut lists = NeighbourLists::<2>::new(support, skin);
    let order = grid.cell_order().to_vec();
    lists.build(&grid, |k| positions[order[k] as usize]);
    assert!(
        lists.long.iter().any(|long| !long.is_empty()),
        "some list is long"
    );
    let (listed, _) = listed(&lists, count);
    let mut times = vec![0u8; count * count];
    for (k, slots) in listed.iter().enumerate() {
        for &j in slots {
            times[k.min(j) * count + k.max(j)] += 1;
        }
    }
    for k in 0..count {
        for j in k + 1..count {
            assert_eq!(times[k * count + j], 1, "slots {k} and {j}");
        }
    }
}

#[test]
fn empty_slabs_are_dropped_in_pairs_so_that_the_others_keep_their_colour() {
    // Slabs: [0, 3) [3, 3) [3, 3) [3, 3) [3, 7) [7, 7) [7, 7) [7, 9) [9, 9).
    let before = vec![0, 3, 3, 3, 3, 7, 7, 7, 9, 9];
    let mut starts = before.clone();
    drop_empty_slab_pairs(&mut starts);
    // A run of three keeps one (slab 3), a run of two none, the last (alone) stays.
    assert_eq!(starts, vec![0, 3, 3, 7, 9, 9]);
    // Every slab that holds particles is still there, at an index of its old parity.
    let slabs =
        |s: &[usize]| -> Vec<(usize, usize)> { s.windows(2).map(|w| (w[0], w[1])).collect() };
    let (old, new) = (slabs(&before), slabs(&starts));
    for (k, slab) in old.iter().enumerate().filter(|(_, (a, b))| a < b) {
        let at = new
            .iter()
            .position(|s| s == slab)
            .expect("a slab with particles is kept");
        assert_eq!(k % 2, at % 2, "slab {k}, now {at}, keeps its colour");
    }
    let mut none = vec![0, 0, 0];
    drop_empty_slab_pairs(&mut none);
    assert_eq!(
        none,
        vec![0, 0],
        "one empty slab is left when there is nothing"
    );
}

#[test]
fn an_odd_slab_waits_for_the_even_ones_beside_it_and_a_failed_prepare_stops_the_pass() {
    use super::{waited_on_by, waits_for};
    use std::sync::atomic::{AtomicUsize, Ordering};
    // The waits and their inverse agree, for open and wrapping axes.
    for (slabs, wraps) in [(1, false), (2, false), (5, false), (2, true), (6, true)] {
        for odd in (1..slabs).step_by(2) {
            for even in (0..slabs).step_by(2) {
                assert_eq!(
                    waits_for(odd, slabs, wraps).contains(&Some(even)),
                    waited_on_by(even, slabs, wraps).contains(&Some(odd)),
                    "{slabs} slabs, wrapping {wraps}: {odd} and {even}"
                );
            }
        }
    }
    let (support, skin) = (0.1, 0.01);
    let mut lists = NeighbourLists::<2>::new(support, skin);
    let positions = scattered::<2>(900, 11);
    let mut grid = CellGrid::new(
        Vector::zero(),
        Vector::splat(1.0),
        support + skin,
        [false; 2],
    )
    .unwrap();
    grid.rebuild(&positions);
    let order = grid.cell_order().to_vec();
    lists.build(&grid, |k| positions[order[k] as usize]);
    let slabs = lists.slabs();
    assert!(
        slabs >= 6,
        "slabs of both colours on either side of the failing one"
    );
    let failing = 2 * (slabs / 4);
    for stop in [None, Some(lists.slab(failing).start)] {
        let clock = AtomicUsize::new(1);
        let tick = || clock.fetch_add(1, Ordering::SeqCst);
        let started: Vec<_> = (0..slabs).map(|_| AtomicUsize::new(0)).collect();
        let ended: Vec<_> = (0..slabs).map(|_| AtomicUsize::new(0)).collect();
        let prepared = AtomicUsize::new(0);
        let finished = AtomicUsize::new(0);
        let found = lists.in_two_colours_prepared(
            false,
            |slots| {
                prepared.fetch_add(slots.len(), Ordering::Relaxed);
                stop != Some(slots.start)
            },
            |s| {
                started[s].store(tick(), Ordering::SeqCst);
                ended[s].store(tick(), Ordering::SeqCst);
            },
            |slots| {
                finished.fetch_add(slots.len(), Ordering::Relaxed);
                slots.len()
            },
            || 0,
            |a, b| a + b,
        );
        let at = |ticks: &[AtomicUsize], s: usize| ticks[s].load(Ordering::SeqCst);
        if stop.is_none() {
            // Every slot prepared and finished once, every slab's pairs summed.
            assert_eq!(found, Some(900));
            assert_eq!(prepared.load(Ordering::Relaxed), 900);
            assert_eq!(finished.load(Ordering::Relaxed), 900);
            for odd in (1..slabs).step_by(2) {
                for even in waits_for(odd, slabs, false).into_iter().flatten() {
                    assert!(
                        at(&started, odd) > at(&ended, even),
                        "slab {odd} waits for slab {even}"
                    );
                }
            }
            assert!((0..slabs).all(|s| at(&started, s) > 0));
        } else {
            assert_eq!(found, None);
            // Neither the failed task's pairs nor those of the odd slabs beside it ran.
            for s in [failing - 1, failing, failing + 1] {
                assert_eq!(at(&started, s), 0, "slab {s}");
            }
        }
    }
}

#[test]
fn the_check_of_a_narrow_slab_list_by_list_finds_the_strays_the_check_entry_by_entry_finds() {
    // Three slabs of ten slots over 30: slab s may list slots up to the end of slab s + 1
    // (of slab 0 after the last, where the axis wraps). Each slot of slab s lists slots
    // `ahead` of it (and itself, the padding); the two checks must agree on every slab,
    // with strays just past the end of the next slab and past the last slot, and without.
    let slab_start: [usize; 4] = [0, 10, 20, 30];
    let n = 30;
    let mut found = [0; 2];
    for wraps in [false, true] {
        for s in 0..3 {
            let slots = slab_start[s]..slab_start[s + 1];
            let hi = slab_start[(s + 2).min(3)];
            let reach = hi - slots.start;
            for farthest in [0, 1, reach - 1, reach, n - 1 - slots.start, n - slots.start] {
                for stray_slot in slots.clone() {
                    let mut lengths = Vec::new();
                    let mut entries = Vec::new();
                    for k in slots.clone() {
                        // Slot `stray_slot` lists the slot `farthest` past the first of the
                        // slab; the others only slots within one of their own.
                        let ahead = if k == stray_slot {
                            (slots.start + farthest).saturating_sub(k)
                        } else {
                            1.min(n - 1 - k)
                        };
                        let list = [k, k + ahead, k, k];
                        lengths.push(stored_length(1).0);
                        entries.extend(list.iter().map(|&m| u16::of(m, k)));
                    }
                    let slab = Slab {
                        first: slots.start,
                        lengths: &lengths,
                        long: &[],
                        entries: &entries,
                    };
                    let by_entry = slab_strays(&slab_start, s, n, wraps, slab);
                    let by_list = near_slab_strays(&slab_start, s, n, wraps, slab);
                    found[by_entry as usize] += 1;
                    assert_eq!(
                        by_list, by_entry,
                        "slab {s}, wraps {wraps}, slot {stray_slot} lists {farthest} past the first"
                    );
                    // Entries the lengths do not cover are found by both.
                    let mut more = entries.clone();
                    more.extend([0; LANES]);
                    let slab = Slab {
                        entries: &more,
                        ..slab
                    };
                    assert!(slab_strays(&slab_start, s, n, wraps, slab));
                    assert!(near_slab_strays(&slab_start, s, n, wraps, slab));
                }
            }
        }
    }
    assert!(
        found[0] > 0 && found[1] > 0,
        "slabs with strays and without: {found:?}"
    );
}
