//! Verlet lists over the cell grid: each pair once, in slabs summed in two colours.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;

use super::slot_entries::{stored_length, Entry, Slab, SlabEntries};
use super::{forward_part, CellGrid};
use crate::vector::Vector;

/// Neighbour lists are padded to a whole number of this many entries: the pair loop takes
/// neighbours this many at a time, one per SIMD lane.
pub const LANES: usize = 4;

/// Verlet neighbour lists that hold each pair once, grouped in slabs for a parallel loop that
/// adds each pair to both its particles.
///
/// A slot's list holds the slots in the forward half of its stencil (see
/// `CellGrid::forward_stencil`) within the kernel support plus a skin: of the two particles of
/// a pair within that radius, exactly one lists the other. While no particle has moved more
/// than half the skin since the lists were built, every pair within the support is in them, so
/// the evaluations of a step (two for the symplectic scheme, six for RKF45) and of the steps
/// after it share one grid search (a step moves a particle a few hundredths of h), and the pair
/// loop runs over a short list with no distance test to mispredict: beyond the support the
/// kernel gradient is zero and the pair adds nothing. Entries name slots (places in cell order),
/// not particle indices, so that data kept in slot order is read nearly sequentially; each is
/// stored in 16 bits as its distance ahead of the slot that lists it where the whole slab's
/// fit (see `slot_entries`), halving the largest arrays of a run.
///
/// The slots are grouped in slabs, runs of at least two layers of cells along the last axis. A
/// forward neighbour lies at most two layers further on, so slab s lists slots of slabs s and
/// s + 1 only (of slab 0 after the last one where that axis is periodic; their count is then
/// even). The slabs of one colour (s even, or s odd) thus touch disjoint slots: they can be
/// summed in parallel, each pair added to both its particles, in an order that does not depend
/// on the threads. Empty slabs are dropped two at a time (`drop_empty_slab_pairs`), which keeps
/// every other slab's colour.
pub struct NeighbourLists<const D: usize> {
    skin: f64,
    radius: f64,
    /// Slab s is the slots `slab_start[s]..slab_start[s + 1]`.
    slab_start: Vec<usize>,
    /// Per slab, its slots' lists one after another, each padded to whole lanes with the slot
    /// itself (a pair of a particle with itself adds exactly nothing: r_ij = 0, v_ij = 0).
    entries: Vec<SlabEntries>,
    /// Per slot, its list's length in chunks of `LANES` entries, or `LONG` (see `Slab`): one
    /// byte a particle, where each list's start took four. The pair loops walk a slab's lists
    /// in slot order, so each list begins where the one before it ends.
    lengths: Vec<u8>,
    /// Per slab, the lengths of its lists of `LONG` chunks or more, in slot order.
    long: Vec<Vec<u32>>,
    /// Positions when the lists were built, by slot.
    reference: Vec<Vector<D>>,
    builds: u64,
}

impl<const D: usize> NeighbourLists<D> {
    /// Lists for a kernel of support `support` with a skin `skin` (both m).
    pub fn new(support: f64, skin: f64) -> Self {
        Self {
            skin,
            radius: support + skin,
            // One empty slab until the first build: a pair loop may run before any particle
            // exists (a nozzle that opens later), and each slab has its entries.
            slab_start: vec![0, 0],
            entries: vec![SlabEntries::default()],
            lengths: Vec::new(),
            long: vec![Vec::new()],
            reference: Vec::new(),
            builds: 0,
        }
    }

    /// The radius the lists search: the support plus the skin, m.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// How often the lists were built.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Marks the lists stale: the particle set changed (fed, removed), so their slots no
    /// longer name the same particles.
    pub fn invalidate(&mut self) {
        self.reference.clear();
    }

    /// The square of the farthest a particle may move from where it was when the lists were
    /// built, half the skin, m^2.
    pub fn drift_limit_squared(&self) -> f64 {
        0.25 * self.skin * self.skin
    }

    /// Positions when the lists were built, by slot; empty when they are stale.
    pub fn reference(&self) -> &[Vector<D>] {
        &self.reference
    }

    /// Whether the lists built last on `grid` still hold every pair for `positions` (by
    /// particle): the same particles, none moved more than half the skin since.
    pub fn holds(&self, grid: &CellGrid<D>, positions: &[Vector<D>]) -> bool {
        let limit = self.drift_limit_squared();
        let order = grid.cell_order();
        self.reference.len() == positions.len()
            && order.len() == positions.len()
            && self
                .reference
                .par_iter()
                .zip(order.par_iter())
                .with_min_len(4096)
                .all(|(a, &i)| (*a - positions[i as usize]).norm_squared() <= limit)
    }

    /// The number of slabs.
    pub fn slabs(&self) -> usize {
        self.slab_start.len() - 1
    }

    /// The slots of slab `s`.
    pub fn slab(&self, s: usize) -> std::ops::Range<usize> {
        self.slab_start[s]..self.slab_start[s + 1]
    }

    /// The lists of slab `s`'s slots, in the form that slab is stored in: a pair loop matches
    /// on it once per slab and runs an instance for each form (`Slab::list` gives a slot's).
    #[inline(always)]
    pub fn slab_lists(&self, s: usize) -> SlabLists<'_> {
        let slots = self.slab(s);
        let lengths = &self.lengths[slots.clone()];
        let long = &self.long[s];
        match &self.entries[s] {
            SlabEntries::Near(entries) => SlabLists::Near(Slab {
                first: slots.start,
                lengths,
                long,
                entries,
            }),
            SlabEntries::Far(entries) => SlabLists::Far(Slab {
                first: slots.start,
                lengths,
                long,
                entries,
            }),
        }
    }

    /// One pass over every pair in two colours, the schedule every pair loop shares: the even
    /// slabs in parallel, and each odd one once the even ones beside it are done (see
    /// `in_two_colours_prepared`). For an even slab s, `clear(slots)` first clears
    /// the sums of slabs s and s + 1, which only this task and the odd slab's touch; then
    /// `pairs(s)` adds slab s's pairs to the slots of slabs s and s + 1; `finish(slots)` is
    /// called once for each slab, as soon as no pair is left to add to it (slab 0 in the first
    /// colour when the last axis does not wrap; otherwise each odd slab and the next, from the
    /// odd slab's task). What the finishes return is combined with `combine` (an associative
    /// and commutative operation: the result does not depend on the threads).
    pub fn in_two_colours<R: Send>(
        &self,
        wraps: bool,
        clear: impl Fn(std::ops::Range<usize>) + Sync,
        pairs: impl Fn(usize) + Sync,
        finish: impl Fn(std::ops::Range<usize>) -> R + Sync,
        none: impl Fn() -> R + Sync,
        combine: impl Fn(R, R) -> R + Sync,
    ) -> R {
        let prepare = |slots| {
            clear(slots);
            true
        };
        self.in_two_colours_prepared(wraps, prepare, pairs, finish, none, combine)
            .expect("a clear never stops the pass")
    }

    /// `in_two_colours` with a `prepare(slots)` in place of the clear, which may also make
    /// what the pairs of those slots read (the slots of slabs s and s + 1, which only this
    /// task reads until it ends): the records of a rate evaluation, filled in the first
    /// colour's tasks rather than in a parallel pass of their own before them. Where a
    /// `prepare` returns false, the first colour's tasks that have not prepared yet skip their
    /// slabs, no second-colour task waiting on a skipped one runs, and the pass returns
    /// `None`: what it wrote is then to be thrown away.
    ///
    /// The two colours are one parallel pass, with no wait for the whole first colour between
    /// them: an odd slab's task touches the slots of its own slab and the next only, which
    /// only the first-colour tasks of the slabs on either side of it touch besides (and of
    /// slab 0, after the last slab, where the last axis wraps), so it runs as soon as those
    /// have ended, on the thread that ends the last of them. Each slot's sums are then added
    /// in the same order as in two passes one after the other: its first-colour task's pairs,
    /// then its second-colour task's.
    pub fn in_two_colours_prepared<R: Send>(
        &self,
        wraps: bool,
        prepare: impl Fn(std::ops::Range<usize>) -> bool + Sync,
        pairs: impl Fn(usize) + Sync,
        finish: impl Fn(std::ops::Range<usize>) -> R + Sync,
        none: impl Fn() -> R + Sync,
        combine: impl Fn(R, R) -> R + Sync,
    ) -> Option<R> {
        let slabs = self.slabs();
        let stopped = AtomicBool::new(false);
        // How many first-colour tasks each odd slab's task waits for (`waits_for`).
        let waiting: Vec<AtomicUsize> = (1..slabs)
            .step_by(2)
            .map(|s| AtomicUsize::new(waits_for(s, slabs, wraps).iter().flatten().count()))
            .collect();
        let odd = |s: usize| {
            pairs(s);
            let mut found = finish(self.slab(s));
            let next = if s + 1 < slabs {
                Some(s + 1)
            } else {
                wraps.then_some(0)
            };
            if let Some(next) = next {
                found = combine(found, finish(self.slab(next)));
            }
            found
        };
        let found = (0..slabs.div_ceil(2))
            .into_par_iter()
            .with_min_len(1)
            .map(|t| {
                let s = 2 * t;
                if stopped.load(Ordering::Relaxed)
                    || !prepare(self.slab(s).start..self.slab((s + 1).min(slabs - 1)).end)
                {
                    stopped.store(true, Ordering::Relaxed);
                    return none();
                }
                pairs(s);
                let mut found = if s == 0 && !wraps {
                    finish(self.slab(0))
                } else {
                    none()
                };
                for odd_slab in waited_on_by(s, slabs, wraps).into_iter().flatten() {
                    // The last of an odd task's first-colour tasks to end runs it; the
                    // acquire sees everything the other one wrote.
                    if waiting[odd_slab / 2].fetch_sub(1, Ordering::AcqRel) == 1 {
                        found = combine(found, odd(odd_slab));
                    }
                }
                found
            })
            .reduce(&none, &combine);
        // The join of the tasks orders their stores before this load.
        (!stopped.load(Ordering::Relaxed)).then_some(found)
    }

    /// Builds the lists on `grid`, which is current for the particles, whose positions in
    /// slot order `position_of(slot)` gives (copied first into the reference positions, in a
    /// pass of their own): the tests' way to build lists for positions in any order. A run
    /// builds them for storage sorted by cell (`build_in_slot_order`) or within a record fill
    /// (`build_writing_reference`).
    #[cfg(test)]
    pub fn build(&mut self, grid: &CellGrid<D>, position_of: impl Fn(usize) -> Vector<D> + Sync) {
        self.build_writing_reference(grid, |reference| {
            const CHUNK: usize = 4096;
            reference
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(chunk, xs)| {
                    for (k, x) in (chunk * CHUNK..).zip(xs) {
                        *x = position_of(k);
                    }
                });
        });
    }

    /// `build`, with the positions by slot `write(reference)` writes into the reference
    /// positions (every slot's): a caller that passes over the slots anyway (a rebuild's
    /// record fill) writes them there, with no pass (and join) of their own.
    pub fn build_writing_reference(
        &mut self,
        grid: &CellGrid<D>,
        write: impl FnOnce(&mut [Vector<D>]),
    ) {
        self.reference
            .resize(grid.cell_order().len(), Vector::zero());
        write(&mut self.reference);
        self.search(grid, None);
    }

    /// `build` for positions stored in slot order, `positions[slot]` (the particle storage
    /// once it is sorted by cell): each slab's task copies its own slots' into the reference
    /// positions, with no pass of their own.
    pub fn build_in_slot_order(&mut self, grid: &CellGrid<D>, positions: &[Vector<D>]) {
        assert_eq!(
            positions.len(),
            grid.cell_order().len(),
            "a position for each slot"
        );
        self.search(grid, Some(positions));
    }

    /// The search of `build`, in the slot positions `copied` (copied into the reference
    /// positions as each slab is searched), or without them in the reference positions,
    /// already written.
    fn search(&mut self, grid: &CellGrid<D>, copied: Option<&[Vector<D>]>) {
        let n = grid.cell_order().len();
        let layers = grid.layers();
        let wraps = grid.wraps_last_axis();
        let mut count = (layers / 2).max(1);
        if wraps && count % 2 == 1 {
            // An even count keeps the last slab, which lists slots of slab 0, apart in colour
            // from it; a periodic axis has at least five layers, so two slabs or more remain.
            count -= 1;
        }
        assert!(!wraps || count >= 2, "a periodic axis needs two slabs");
        self.slab_start.clear();
        self.slab_start
            .extend((0..count).map(|s| grid.layer_start(2 * s)));
        self.slab_start.push(n);
        if !wraps {
            drop_empty_slab_pairs(&mut self.slab_start);
        }
        let count = self.slabs();
        self.entries.resize_with(count, SlabEntries::default);
        self.long.resize_with(count, Vec::new);
        self.lengths.resize(n, 0);

        let radius = self.radius;
        let slab_start = &self.slab_start;
        let lengths = split_at_bounds(&mut self.lengths, slab_start);
        // The search reads the positions contiguous in slot order (16 bytes a slot in 2D, 24
        // in 3D, where the records a rebuild makes take 64 and 96), each row of candidates
        // one slice with one bounds check. Copied, each slab's task writes its own slots'
        // reference positions from them.
        let (positions, mut references): (&[Vector<D>], Vec<Option<&mut [Vector<D>]>>) =
            match copied {
                Some(positions) => {
                    self.reference.resize(n, Vector::zero());
                    let pieces = split_at_bounds(&mut self.reference, slab_start);
                    (positions, pieces.into_iter().map(Some).collect())
                }
                None => {
                    debug_assert_eq!(self.reference.len(), n);
                    (&self.reference, (0..count).map(|_| None).collect())
                }
            };
        // Each slab is searched into its own storage, kept from build to build (no allocation
        // once the run has reached its size, and no second copy of any list). A narrow slab
        // where some slot it would list does not fit is searched again, wide, and stays wide:
        // that is a periodic side's slab, whose slots across the side never fit, and searching
        // it narrow on every build would throw that search away each time. Either form lists
        // the same slots in the same order, so the sums do not depend on it. Each task checks
        // its slab as soon as it is built (`slab_strays`, `near_slab_strays`), while its lists
        // are in cache, and with no parallel pass (and join) of its own.
        let bad = self
            .entries
            .par_iter_mut()
            .zip(self.long.par_iter_mut())
            .zip(lengths)
            .zip(references.par_iter_mut())
            .zip(slab_start.par_windows(2))
            .enumerate()
            .with_min_len(1)
            .map(|(s, ((((entries, long), lengths), reference), bounds))| {
                let slots = bounds[0]..bounds[1];
                if let Some(reference) = reference {
                    reference.copy_from_slice(&positions[slots.clone()]);
                }
                let mut far = match std::mem::take(entries) {
                    SlabEntries::Near(mut near) => {
                        let (list, slots) = (&mut near, slots.clone());
                        if build_slab(grid, radius, positions, list, lengths, long, slots) {
                            let slab = Slab {
                                first: bounds[0],
                                lengths,
                                long,
                                entries: &near,
                            };
                            let bad = near_slab_strays(slab_start, s, n, wraps, slab);
                            *entries = SlabEntries::Near(near);
                            return bad.then_some(s);
                        }
                        Vec::new()
                    }
                    SlabEntries::Far(far) => far,
                };
                let fits = build_slab(grid, radius, positions, &mut far, lengths, long, slots);
                assert!(fits, "a slot beyond 32 bits");
                let slab = Slab {
                    first: bounds[0],
                    lengths,
                    long,
                    entries: &far,
                };
                let bad = slab_strays(slab_start, s, n, wraps, slab);
                *entries = SlabEntries::Far(far);
                bad.then_some(s)
            })
            .reduce(
                || None,
                |a, b| match (a, b) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                },
            );
        assert!(
            bad.is_none(),
            "slab {bad:?} lists a slot beyond its neighbour slab"
        );
        self.builds += 1;
    }
}

/// The slots slab s's lists may name, of those `slab_start` bounds: `lo..hi`, its own and the
/// next slab's, and below `wrapped`, slab 0's after the last slab where the last axis `wraps`
/// (0 otherwise).
fn listable(slab_start: &[usize], s: usize, wraps: bool) -> (usize, usize, usize) {
    let count = slab_start.len() - 1;
    let wrapped = if wraps && s + 1 == count {
        slab_start[1]
    } else {
        0
    };
    (slab_start[s], slab_start[(s + 2).min(count)], wrapped)
}

/// Whether slab s (of those `slab_start` bounds, over `n` slots) lists a slot beyond the next
/// slab (beyond slab 0 after the last one where the last axis `wraps`), or has lengths that do
/// not cover its entries exactly: the property that makes the pair loop's parallel writes
/// disjoint, checked on every build, as the loop's safety rests on it.
fn slab_strays<E: Entry>(
    slab_start: &[usize],
    s: usize,
    n: usize,
    wraps: bool,
    slab: Slab<'_, E>,
) -> bool {
    let (lo, hi, wrapped) = listable(slab_start, s, wraps);
    let outside = |j: usize| !(j < n && ((lo..hi).contains(&j) || j < wrapped));
    let mut listed = 0;
    let bad = slab.lists().any(|list| {
        listed += list.entry_count();
        list.slots().any(outside)
    });
    bad || listed != slab.entries.len()
}

/// `slab_strays` for a slab of 16-bit entries, list by list rather than entry by entry: each
/// such entry is its slot's distance ahead of the slot that lists it, so a list lists no slot
/// before its owner (which is in slab s), and lists none beyond the slots allowed if its
/// largest entry does not reach past them. The largest of a list's entries is one fold over
/// them, which the compiler vectorizes, where the test entry by entry took a dozen
/// instructions each (3.5 % of the developed 2D flow's instructions).
fn near_slab_strays(
    slab_start: &[usize],
    s: usize,
    n: usize,
    wraps: bool,
    slab: Slab<'_, u16>,
) -> bool {
    let (_, hi, wrapped) = listable(slab_start, s, wraps);
    // Of the slots from slab s's first on, those `slab_strays` admits: before the end of slab
    // s + 1, or of slab 0 after the last slab where the axis wraps, and below n.
    let limit = n.min(hi.max(wrapped));
    let mut listed = 0;
    let bad = slab.lists().any(|list| {
        let entries = list.entries();
        listed += entries.len();
        let farthest = entries.iter().fold(0, |a, &e| a.max(e));
        !entries.is_empty() && list.owner() + farthest as usize >= limit
    });
    bad || listed != slab.entries.len()
}

/// The lists of the slots `slots` of one slab into `list`, each slot's length into `lengths`
/// and those of `LONG` chunks or more into `long` (see `Slab`), every slot's position in
/// `positions` (by slot); false, with the lists unfinished, as soon as a candidate cannot be
/// an entry of type `E`.
// Never inlined: the search shows in a profile under its own name.
#[inline(never)]
fn build_slab<const D: usize, E: Entry>(
    grid: &CellGrid<D>,
    radius: f64,
    positions: &[Vector<D>],
    list: &mut Vec<E>,
    lengths: &mut [u8],
    long: &mut Vec<u32>,
    slots: std::ops::Range<usize>,
) -> bool {
    let radius_squared = radius * radius;
    list.clear();
    long.clear();
    // The forward rows of the cell of the slot before (`CellGrid::forward_rows`), each range
    // with its shift and whether it is in that cell's own row: the slots of a cell follow one
    // another, and share them. The slots before `cell_end` are in that cell (the grid is
    // current for these positions: each slot is in the cell of its position), so a slot's
    // cell is computed from its position only where a new cell begins.
    let mut cell_end = 0;
    let mut rows: Vec<(std::ops::Range<usize>, Vector<D>, bool)> = Vec::new();
    // The most entries a slot of that cell can write: the slots of its rows, and the padding.
    let mut most = 0;
    for (length, k) in lengths.iter_mut().zip(slots) {
        let x_k = positions[k];
        if k >= cell_end {
            let home = grid.cell_coords(x_k);
            cell_end = grid.start(grid.linear(home) + 1);
            debug_assert!(k < cell_end, "slot {k} lies in the cell of its position");
            rows.clear();
            let mut stencil = grid.forward_rows(x_k, radius);
            while let Some((range, shift)) = stencil.next() {
                rows.push((range, shift, stencil.in_own_row()));
            }
            most = rows.iter().map(|(range, _, _)| range.len()).sum::<usize>() + LANES - 1;
        }
        // Room for all of them made once a slot, not once a row.
        if list.capacity() - list.len() < most {
            // Grown by an eighth, not doubled: the storage is kept from build to build, so
            // doubling would leave up to half of the largest array of a run unused (a quarter
            // on average); an eighth leaves at most that, for a copy of each entry about eight
            // times over in the first build only.
            list.reserve_exact(most.max(list.capacity() / 8));
        }
        let start = list.len();
        let spare = &mut list.spare_capacity_mut()[..most];
        let mut found = 0;
        for (range, shift, in_own_row) in &rows {
            let candidates = forward_part(range.clone(), *in_own_row, k);
            if !E::holds(k, &candidates) {
                return false;
            }
            // The distance test passes at random (about one candidate in two in 2D, one in
            // three in 3D): each candidate is written, and the length moves on only if it
            // passed, with no branch to mispredict.
            let x_shifted = x_k - *shift;
            for (m, x_m) in candidates.clone().zip(&positions[candidates]) {
                // SAFETY: `found` counts the candidates before this one that passed, so it is
                // below the count of the candidates up to this one, which are part of the
                // rows' slots (`forward_part`): below `spare`'s length, `most`.
                unsafe { spare.get_unchecked_mut(found) }.write(E::of(m, k));
                found += ((x_shifted - *x_m).norm_squared() < radius_squared) as usize;
            }
        }
        // Padded to whole lanes with the slot itself: the LANES - 1 entries after the list
        // are written whatever its length (`found` is at most the rows' slots, so they are
        // within `spare`), and the length takes those it needs, with no loop over a count
        // that changes from slot to slot.
        for pad in &mut spare[found..found + LANES - 1] {
            pad.write(E::of(k, k));
        }
        let chunks = found.div_ceil(LANES);
        // SAFETY: the entries up to `start + LANES * chunks`, at most LANES - 1 past the
        // list's end, were written.
        unsafe { list.set_len(start + LANES * chunks) };
        let is_long;
        (*length, is_long) = stored_length(chunks);
        if is_long {
            long.push(chunks as u32);
        }
    }
    true
}

/// One slab's lists, borrowed in the form they are stored in (see `slot_entries`).
pub enum SlabLists<'a> {
    /// Each entry 16 bits, the distance ahead of its slot.
    Near(Slab<'a, u16>),
    /// Each entry the 32-bit slot, where some distance did not fit in 16 bits.
    Far(Slab<'a, u32>),
}

/// The first-colour (even) slabs whose tasks odd slab `s`'s task waits for, of `slabs`: those
/// that touch the slots of slabs s and s + 1, each once (with two slabs and a wrapping axis,
/// slab 0 is both the one before slab 1 and the one after it).
fn waits_for(s: usize, slabs: usize, wraps: bool) -> [Option<usize>; 2] {
    let after = if s + 1 < slabs {
        Some(s + 1)
    } else {
        (wraps && s != 1).then_some(0)
    };
    [Some(s - 1), after]
}

/// The odd slabs whose tasks wait for even slab `e`'s (the inverse of `waits_for`).
fn waited_on_by(e: usize, slabs: usize, wraps: bool) -> [Option<usize>; 2] {
    let before = if e > 0 {
        Some(e - 1)
    } else {
        (wraps && slabs > 2).then_some(slabs - 1)
    };
    [(e + 1 < slabs).then_some(e + 1), before]
}

/// Drops empty slabs two at a time from the bounds `slab_start` (a run of empty slabs keeps one
/// if its length is odd). A jet crosses a domain it barely fills, and each slab is a task of
/// each colour, empty or not; dropping them in pairs keeps every other slab's colour, so each
/// slot's sums are still taken in the same order, bit for bit. What remains still satisfies
/// the colouring: a slab next to an empty one lists none of that slab's slots, so it lists
/// slots of its own slab only, wherever the next slab now starts.
fn drop_empty_slab_pairs(slab_start: &mut Vec<usize>) {
    let count = slab_start.len() - 1;
    let empty = |s: usize| s < count && slab_start[s] == slab_start[s + 1];
    let mut kept = Vec::with_capacity(slab_start.len());
    let mut s = 0;
    while s < count {
        if empty(s) && empty(s + 1) {
            s += 2;
        } else {
            kept.push(slab_start[s]);
            s += 1;
        }
    }
    kept.push(slab_start[count]);
    if kept.len() == 1 {
        // No particles (every slab empty, an even number of them): one empty slab, as before
        // the first build.
        kept.insert(0, 0);
    }
    *slab_start = kept;
}

/// `slice` cut at `bounds` (ascending, from 0 to its length) into disjoint pieces.
fn split_at_bounds<'a, T>(mut slice: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut pieces = Vec::with_capacity(bounds.len().saturating_sub(1));
    for pair in bounds.windows(2) {
        let (piece, rest) = slice.split_at_mut(pair[1] - pair[0]);
        pieces.push(piece);
        slice = rest;
    }
    pieces
}

#[cfg(test)]
mod tests;
