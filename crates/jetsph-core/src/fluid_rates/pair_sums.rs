//! The pair loop: the terms of eqs. (1) and (3), the laminar term and density diffusion, for
//! each listed pair once, four neighbours at a time, added to both particles.

use wide::f64x4;

use super::FluidModel;
use crate::continuum_surface_force::passes::gather_rows;
use crate::continuum_surface_force::unless_self;
use crate::kernel::Kernel;
use crate::lanes;
use crate::neighbours::{CellGrid, Entry, List, NeighbourLists, SlabLists, LANES};
use crate::vector::Vector;

/// The pair sums, shared by the threads of one colour: each adds only to the slots of its own
/// slab and the next (see `NeighbourLists`), which no other thread of the colour touches.
#[derive(Clone, Copy)]
pub(crate) struct SharedSums(*mut f64x4, usize);

// SAFETY: the threads of one colour add to disjoint slots (checked when the lists are built).
unsafe impl Sync for SharedSums {}
unsafe impl Send for SharedSums {}

impl SharedSums {
    /// The sums held in `values`, shared.
    pub(crate) fn of(values: &mut [f64x4]) -> Self {
        Self(values.as_mut_ptr(), values.len())
    }

    /// Clears the sums of `slots`.
    ///
    /// # Safety
    /// No other thread may touch those slots meanwhile.
    #[inline(always)]
    pub(crate) unsafe fn clear(self, slots: std::ops::Range<usize>) {
        debug_assert!(slots.end <= self.1);
        // An empty range would still call memset.
        if !slots.is_empty() {
            unsafe { std::ptr::write_bytes(self.0.add(slots.start), 0, slots.len()) };
        }
    }

    /// Slot `k`'s sums.
    ///
    /// # Safety
    /// No other thread may write slot `k` meanwhile.
    #[inline(always)]
    pub(crate) unsafe fn get(self, k: usize) -> f64x4 {
        debug_assert!(k < self.1);
        unsafe { *self.0.add(k) }
    }

    /// Sets slot `k`'s sums.
    ///
    /// # Safety
    /// No other thread may touch slot `k` meanwhile.
    #[inline(always)]
    pub(crate) unsafe fn set(self, k: usize, value: f64x4) {
        debug_assert!(k < self.1);
        unsafe { self.0.add(k).write(value) };
    }

    /// Adds `value` to the sums of the slot whose block lies `bytes` (`lanes::block_bytes`)
    /// past slot `base`'s.
    ///
    /// # Safety
    /// As `add`, for that slot.
    #[inline(always)]
    pub(crate) unsafe fn add_at(self, base: usize, bytes: usize, value: f64x4) {
        debug_assert!(
            base * std::mem::size_of::<f64x4>() + bytes < self.1 * std::mem::size_of::<f64x4>()
        );
        let sum = unsafe { &mut *self.0.add(base).byte_add(bytes) };
        *sum += value;
    }

    /// Adds `value` to slot `k`'s sums.
    ///
    /// # Safety
    /// No other thread may touch slot `k` meanwhile.
    #[inline(always)]
    pub(crate) unsafe fn add(self, k: usize, value: f64x4) {
        debug_assert!(k < self.1);
        let sum = unsafe { &mut *self.0.add(k) };
        *sum += value;
    }
}

/// The records, shared by the threads of a pass through a pointer: in a pass that fills them
/// (`NeighbourLists::in_two_colours_prepared`), each task of the first colour writes its own
/// slots' records while the others read theirs, so no reference may span the whole array.
#[derive(Clone, Copy)]
pub(crate) struct SharedRecords<const D: usize>(*mut f64x4, usize);

// SAFETY: the threads write only the records of their own slots, and read records no thread
// writes meanwhile (see `NeighbourLists`).
unsafe impl<const D: usize> Sync for SharedRecords<D> {}
unsafe impl<const D: usize> Send for SharedRecords<D> {}

impl<const D: usize> SharedRecords<D> {
    /// The records held in `values`, shared.
    pub(crate) fn of(values: &mut [f64x4]) -> Self {
        Self(values.as_mut_ptr(), values.len())
    }

    /// The records of `slots`, one after another.
    ///
    /// # Safety
    /// They exist, and no thread writes them while the slice is used.
    #[inline(always)]
    pub(crate) unsafe fn slots<'a>(self, slots: std::ops::Range<usize>) -> &'a [f64x4] {
        let b = lanes::blocks::<D>();
        debug_assert!(slots.start <= slots.end && b * slots.end <= self.1);
        unsafe { std::slice::from_raw_parts(self.0.add(b * slots.start), b * slots.len()) }
    }

    /// The records of the slots whose sum blocks lie `bytes` (`lanes::block_bytes`) past slot
    /// `base`'s, lane by lane (`lanes::gather_at`).
    ///
    /// # Safety
    /// As `slots`, for each of those slots.
    #[inline(always)]
    pub(crate) unsafe fn gather_at(self, base: usize, bytes: [usize; 4]) -> lanes::Lanes<D> {
        let b = lanes::blocks::<D>();
        debug_assert!(bytes
            .iter()
            .all(|&t| b * (base + 1) * std::mem::size_of::<f64x4>() + b * t
                <= self.1 * std::mem::size_of::<f64x4>()));
        unsafe { lanes::gather_at::<D>(self.0.add(b * base), bytes) }
    }

    /// `gather_at` relative to a particle's record (`lanes::relative_at`).
    ///
    /// # Safety
    /// As `gather_at`.
    #[inline(always)]
    pub(crate) unsafe fn relative_at(
        self,
        base: usize,
        bytes: [usize; 4],
        mine: &[f64x4; 3],
    ) -> lanes::Lanes<D> {
        let b = lanes::blocks::<D>();
        debug_assert!(bytes
            .iter()
            .all(|&t| b * (base + 1) * std::mem::size_of::<f64x4>() + b * t
                <= self.1 * std::mem::size_of::<f64x4>()));
        unsafe { lanes::relative_at::<D>(self.0.add(b * base), bytes, mine) }
    }

    /// Slot `k`'s record.
    ///
    /// # Safety
    /// As `slots`.
    #[inline(always)]
    pub(crate) unsafe fn slot<'a>(self, k: usize) -> &'a [f64x4] {
        unsafe { self.slots(k..k + 1) }
    }

    /// The records of `slots`, to write.
    ///
    /// # Safety
    /// They exist, and no other thread touches them while the slice is used.
    #[inline(always)]
    pub(crate) unsafe fn slots_mut<'a>(self, slots: std::ops::Range<usize>) -> &'a mut [f64x4] {
        let b = lanes::blocks::<D>();
        debug_assert!(slots.start <= slots.end && b * slots.end <= self.1);
        unsafe { std::slice::from_raw_parts_mut(self.0.add(b * slots.start), b * slots.len()) }
    }
}

/// Everything the pair loop reads, gathered so that one particle's sums are one function whose
/// accumulators live in registers.
pub(super) struct PairSums<'a, const D: usize, K: Kernel> {
    pub(super) kernel: K,
    pub(super) model: &'a FluidModel<D>,
    pub(super) grid: &'a CellGrid<D>,
    pub(super) records: SharedRecords<D>,
    pub(super) sums: SharedSums,
    pub(super) capillary: Option<PairCapillary<'a>>,
}

/// What a chunk's terms need of its head (see `PairSums::head`).
struct Head<'l, const D: usize, E: Entry> {
    /// Its entries, from which the terms read its offsets again: one register carried from
    /// the head to the terms where the offsets took four, which spilled.
    chunk: &'l [E; LANES],
    other: lanes::Lanes<D>,
    r_ji: [f64x4; D],
    v_ji: [f64x4; D],
    v_dot_r: f64x4,
    r2: f64x4,
    r: f64x4,
    rho_sum: f64x4,
    p_sum: f64x4,
    c_sum: f64x4,
    softened_sum: f64x4,
    shared: f64x4,
}

/// What the surface force's smoothing reads and writes in the pair loop.
pub(super) struct PairCapillary<'a> {
    /// [interface curvature, reliability] by slot.
    pub(super) curvature: &'a [f64x4],
    pub(super) smoothing: SharedSums,
}

/// The constants of the pair terms, made once per slab from the model (see `PairSums::lists`).
// Made once per list before the loop ran on across lists, to keep the chunk loop's accumulators
// in registers (made per slab, they spilled them: branch `speed28-constants-attempt`); the one
// loop over the slab's chunks now has no list of its own to make them in, and reads them from
// the stack as memory operands where the loop before read them from the model.
#[derive(Clone, Copy)]
struct Terms<'a, const D: usize, K: Kernel> {
    /// m F(r) per pair: the mass is in the kernel.
    kernel: K,
    h: f64,
    alpha: f64,
    beta: f64,
    eta_squared: f64,
    nu: f64,
    laminar_eps: f64,
    diffusion: f64,
    /// Below any real separation; keeps the pad lanes (r = 0) finite.
    smallest_r2: f64,
    /// (L, 1/L) by axis, (0, 0) for an axis that does not wrap.
    period: [(f64, f64); D],
    curvature: &'a [f64x4],
    smoothing: Option<SharedSums>,
}

/// What a list's chunks need of the particle that owns it.
#[derive(Clone, Copy)]
struct Own<const D: usize> {
    k: usize,
    /// The slot its neighbours are addressed from (`List::base`), each by one byte offset
    /// (`lanes::block_bytes`).
    base: usize,
    me: lanes::Record<D>,
    /// Its record made ready for `lanes::relative_at`.
    mine: [f64x4; 3],
    rho_i: f64x4,
    p_i: f64x4,
    c_i: f64x4,
    inverse_rho_i: f64x4,
    my_kappa: f64,
    my_weight: f64,
}

/// A particle's sums over its list, lane by lane.
#[derive(Clone, Copy)]
struct Accumulators<const D: usize> {
    a: [f64x4; D],
    drho: f64x4,
    /// The curvature smoothing: sum_j V_j W_ij w_j kappa_j and sum_j V_j W_ij w_j.
    weighted: f64x4,
    weights: f64x4,
}

impl<const D: usize, K: Kernel> PairSums<'_, D, K> {
    /// The pairs listed by the slots of slab `s`.
    // One function per slab with each particle's sums inlined into its loop; never inlined
    // itself, so that it shows in a profile.
    #[inline(never)]
    pub(super) fn slab<
        const PERIODIC: bool,
        const EXTRAS: bool,
        const SURFACE: bool,
        const LINEAR: bool,
    >(
        &self,
        lists: &NeighbourLists<D>,
        s: usize,
    ) {
        match lists.slab_lists(s) {
            SlabLists::Near(slab) => {
                self.lists::<PERIODIC, EXTRAS, SURFACE, LINEAR, _>(slab.lists());
            }
            SlabLists::Far(slab) => {
                self.lists::<PERIODIC, EXTRAS, SURFACE, LINEAR, _>(slab.lists());
            }
        }
    }

    /// The terms of eqs. (1) and (3) for each of `lists`' slots k and each slot it lists,
    /// `LANES` at a time, added to both. `PERIODIC` folds separations to their nearest image;
    /// `EXTRAS` adds the laminar term and density diffusion (each with a zero coefficient when
    /// the case leaves it out); `SURFACE` the smoothing of the interface curvature for the
    /// surface force (see `continuum_surface_force`); `LINEAR` says that beta is zero (the
    /// artificial viscosity is then linear in mu), where the loop would otherwise test it once
    /// per four pairs (five instructions of about 120, which the optimiser did not hoist). Each
    /// is a separate instance, so that the common case carries none of them.
    ///
    /// Software pipelined: each chunk's head (`head`: its records, r and the shared division,
    /// the long chain of latencies the rest waits on) is issued before the terms of the chunk
    /// before it (`tail`), so that its square root and division run while those wait on the
    /// last ones (on the 2D dam break a quarter of the loop's samples sat just after them).
    /// The pipeline runs on from one list into the next: a 2D list is only three or four
    /// chunks long, so its first chunk would otherwise overlap nothing. The terms of every
    /// chunk, and each particle's own sums after its last, are still added in list order, and
    /// the heads only read records, which no thread writes meanwhile: every sum is the same,
    /// bit for bit.
    // Measured against the pipeline that stopped at each list's end (stop 31, one thread, user
    // seconds): the 2D dam break 5.1 -> 4.6 s and the plane jet's first 0.1 s 3.93 -> 3.62 s,
    // with 4% and 3% more instructions; the 3D dam break, whose lists are about ten chunks
    // long, 3.4 -> 3.5 s with 11% more (the list change spills the particle's record blocks
    // and sums). The same loop in 3D kept per list ran 10% slower still, and even the old
    // loop's very instructions, rebuilt beside the 2D change, ran 4% slower: the 3D figures
    // move with the code's layout by that much.
    #[inline(always)]
    fn lists<
        'l,
        const PERIODIC: bool,
        const EXTRAS: bool,
        const SURFACE: bool,
        const LINEAR: bool,
        E: Entry,
    >(
        &self,
        mut lists: impl Iterator<Item = List<'l, E>>,
    ) {
        let terms = self.terms::<PERIODIC, SURFACE, LINEAR>();
        let zero = Accumulators {
            a: [f64x4::ZERO; D],
            drho: f64x4::ZERO,
            weighted: f64x4::ZERO,
            weights: f64x4::ZERO,
        };
        let Some((mut ahead, mut chunks, first)) = self.next_list::<SURFACE, E>(&terms, &mut lists)
        else {
            return;
        };
        // One loop over the slab's chunks, list after list, with the head of the next chunk
        // issued before the terms of this one: `ahead` is the particle of the next chunk,
        // `behind` that of this one and `sums` its sums so far.
        let mut current = self.head::<PERIODIC, EXTRAS, SURFACE, E>(&terms, &ahead, first);
        let mut behind = ahead;
        let mut sums = zero;
        loop {
            let chunk = match chunks.split_first_chunk() {
                Some((chunk, rest)) => {
                    chunks = rest;
                    chunk
                }
                None => match self.next_list::<SURFACE, E>(&terms, &mut lists) {
                    Some((own, rest, first)) => {
                        (ahead, chunks) = (own, rest);
                        first
                    }
                    None => break,
                },
            };
            let next = self.head::<PERIODIC, EXTRAS, SURFACE, E>(&terms, &ahead, chunk);
            self.tail::<EXTRAS, SURFACE, LINEAR, E>(&terms, &behind, &mut sums, current);
            if ahead.k != behind.k {
                self.finish::<SURFACE>(&terms, &behind, &sums);
                (behind, sums) = (ahead, zero);
            }
            current = next;
        }
        self.tail::<EXTRAS, SURFACE, LINEAR, E>(&terms, &behind, &mut sums, current);
        self.finish::<SURFACE>(&terms, &behind, &sums);
    }

    /// The next of `lists` with a chunk: its particle, its first chunk and the rest, past those
    /// with none. An empty list adds exactly nothing to its slot's sums (+0.0 to a sum that
    /// began at +0.0, and so can never be -0.0), so those are left out.
    #[inline(always)]
    fn next_list<'l, const SURFACE: bool, E: Entry>(
        &self,
        terms: &Terms<'_, D, K>,
        lists: &mut impl Iterator<Item = List<'l, E>>,
    ) -> Option<(Own<D>, List<'l, E>, &'l [E; LANES])> {
        for list in lists {
            if let Some((first, rest)) = list.split_first_chunk() {
                return Some((self.own::<SURFACE, E>(terms, &list), rest, first));
            }
        }
        None
    }

    /// The constants of the pair terms.
    #[inline(always)]
    fn terms<const PERIODIC: bool, const SURFACE: bool, const LINEAR: bool>(
        &self,
    ) -> Terms<'_, D, K> {
        let model = self.model;
        debug_assert!(!LINEAR || model.beta == 0.0, "a linear viscosity with beta");
        let h = model.smoothing_length;
        let mut period = [(0.0, 0.0); D];
        if PERIODIC {
            for (axis, p) in period.iter_mut().enumerate() {
                *p = self.grid.period(axis).map_or((0.0, 0.0), |l| (l, 1.0 / l));
            }
        }
        let (curvature, smoothing) = match &self.capillary {
            Some(c) if SURFACE => (c.curvature, Some(c.smoothing)),
            _ => (&[][..], None),
        };
        Terms {
            kernel: self.kernel.scaled(model.mass),
            h,
            alpha: model.alpha,
            beta: model.beta,
            eta_squared: model.eta_squared,
            nu: model.kinematic_viscosity,
            laminar_eps: 0.01 * h * h,
            diffusion: model
                .delta
                .map_or(0.0, |delta| delta * h * model.eos.sound_speed),
            smallest_r2: 1e-24 * h * h,
            period,
            curvature,
            smoothing,
        }
    }

    /// What `list`'s chunks need of its particle.
    #[inline(always)]
    fn own<const SURFACE: bool, E: Entry>(
        &self,
        terms: &Terms<'_, D, K>,
        list: &List<'_, E>,
    ) -> Own<D> {
        let k = list.owner();
        // SAFETY: slot k is in this slab, whose records no thread writes meanwhile.
        let my_record = unsafe { self.records.slot(k) };
        let me = lanes::unpack::<D>(my_record);
        let splat = f64x4::splat;
        let [my_kappa, my_weight, _, _] = if SURFACE {
            terms.curvature[k].to_array()
        } else {
            [0.0; 4]
        };
        Own {
            k,
            base: list.base(),
            me,
            mine: lanes::relative_blocks::<D>(my_record),
            rho_i: splat(me.density),
            p_i: splat(me.pressure_term),
            c_i: splat(me.sound_speed),
            inverse_rho_i: splat(me.inverse_density),
            my_kappa,
            my_weight,
        }
    }

    /// The head of a chunk: its records, separations, r and the shared division, the long
    /// chain of latencies (two loads, the square root, the division) that the rest waits on.
    ///
    /// One division serves the pair: 1 / (r (r^2 + eta^2) (rho_i + rho_j)) gives both 1/r for
    /// the kernel and the artificial viscosity's 1 / ((r^2 + eta^2) rho_mean).
    #[inline(always)]
    fn head<'l, const PERIODIC: bool, const EXTRAS: bool, const SURFACE: bool, E: Entry>(
        &self,
        terms: &Terms<'_, D, K>,
        own: &Own<D>,
        chunk: &'l [E; LANES],
    ) -> Head<'l, D, E> {
        let splat = f64x4::splat;
        let records = self.records;
        let (base, me) = (own.base, &own.me);
        let bytes = chunk.map(E::offset).map(lanes::block_bytes);
        let mut r_ji = [f64x4::ZERO; D];
        let mut v_ji = [f64x4::ZERO; D];
        // The laminar term, density diffusion and the curvature smoothing read the
        // neighbour's own density and 1/rho; the rest only its differences from the
        // particle and the sums, which one subtraction a block gives (`lanes::relative_at`;
        // `other` then holds those).
        let (other, rho_sum, p_sum, c_sum) = if EXTRAS || SURFACE {
            // SAFETY: every listed slot is below the particle count and in this slab or
            // the next (checked when the lists are built), whose records are made and which
            // no thread writes meanwhile.
            let other = unsafe { records.gather_at(base, bytes) };
            // r_ji = -r_ij and v_ji = -v_ij, each exactly (rounding to nearest is
            // symmetric, and so is the periodic fold): the neighbour's lanes minus the
            // particle's splat. Their products are those of r_ij and v_ij, bit for bit.
            for k in 0..D {
                r_ji[k] = other.position[k] - splat(me.position[k]);
                v_ji[k] = other.velocity[k] - splat(me.velocity[k]);
            }
            // Sums, not means: the halves are in the constants.
            let rho_sum = own.rho_i + other.density;
            (
                other,
                rho_sum,
                own.p_i + other.pressure_term,
                own.c_i + other.sound_speed,
            )
        } else {
            // SAFETY: as above.
            let relative = unsafe { records.relative_at(base, bytes, &own.mine) };
            r_ji = relative.position;
            v_ji = relative.velocity;
            (
                relative,
                relative.density,
                relative.pressure_term,
                relative.sound_speed,
            )
        };
        if PERIODIC {
            for (k, p) in terms.period.iter().enumerate() {
                if p.0 > 0.0 {
                    r_ji[k] -= splat(p.0) * (r_ji[k] * splat(p.1)).round();
                }
            }
        }
        let mut r2 = r_ji[0] * r_ji[0];
        let mut v_dot_r = v_ji[0] * r_ji[0];
        for k in 1..D {
            r2 = r_ji[k].mul_add(r_ji[k], r2);
            v_dot_r = v_ji[k].mul_add(r_ji[k], v_dot_r);
        }
        let r2 = r2.fast_max(splat(terms.smallest_r2));
        let r = r2.sqrt();
        let softened_sum = (r2 + splat(terms.eta_squared)) * rho_sum;
        // Kept here, a chunk ahead of its terms, by the barrier: left to itself, the optimiser
        // merges this division in the first chunk's head and in the loop's into one after the
        // loop's back edge, just before the terms that wait on it.
        let shared = lanes::opaque(splat(1.0) / (r * softened_sum));
        Head {
            chunk,
            other,
            r_ji,
            v_ji,
            v_dot_r,
            r2,
            r,
            rho_sum,
            p_sum,
            c_sum,
            softened_sum,
            shared,
        }
    }

    /// The terms of a chunk from its head, added to both particles of each pair: to `sums` for
    /// the list's particle, to their slots for the neighbours.
    ///
    /// The viscosity is selected, not branched on: whether a pair approaches is a coin toss in
    /// a moving flow (whether beta is zero is the same for every pair, and costs no
    /// misprediction).
    #[inline(always)]
    fn tail<const EXTRAS: bool, const SURFACE: bool, const LINEAR: bool, E: Entry>(
        &self,
        terms: &Terms<'_, D, K>,
        own: &Own<D>,
        sums: &mut Accumulators<D>,
        chunk: Head<'_, D, E>,
    ) {
        let splat = f64x4::splat;
        let Terms {
            kernel, h, alpha, ..
        } = *terms;
        let (base, rho_i, inverse_rho_i) = (own.base, own.rho_i, own.inverse_rho_i);
        let Head {
            chunk,
            other,
            r_ji,
            v_ji,
            v_dot_r,
            r2,
            r,
            rho_sum,
            p_sum,
            c_sum,
            softened_sum,
            shared,
        } = chunk;
        let offsets = chunk.map(E::offset);
        let bytes = offsets.map(lanes::block_bytes);
        // m F(r), zero beyond the support (the list's skin): the pair then adds nothing.
        let f = kernel.gradient_factors(r, shared * softened_sum);
        // Monaghan's Pi_ij for approaching pairs, mu = h v.r / (r^2 + eta^2):
        // (beta mu - alpha c_mean) mu / rho_mean, with mu_over_rho = mu / rho_mean.
        let mu_over_rho = splat(2.0 * h) * v_dot_r * (shared * r);
        let viscosity = if LINEAR || terms.beta == 0.0 {
            splat(-0.5 * alpha) * c_sum * mu_over_rho
        } else {
            (splat(0.5 * terms.beta) * rho_sum).mul_add(mu_over_rho, splat(-0.5 * alpha) * c_sum)
                * mu_over_rho
        };
        let approaching = v_dot_r.simd_lt(f64x4::ZERO);
        let momentum = p_sum + (viscosity & approaching);
        // -(momentum F), exactly: times r_ji, it gives r_ij momentum F bit for bit.
        let pull = -(momentum * f);
        let continuity = v_dot_r * f;
        // What the pair adds to i is subtracted from j (momentum), or added to it
        // (continuity).
        let mut a_j = [f64x4::ZERO; D];
        for k in 0..D {
            a_j[k] = r_ji[k] * pull;
            sums.a[k] -= a_j[k];
        }
        let mut drho_j = continuity;
        sums.drho += continuity;
        if EXTRAS {
            let laminar = splat(terms.nu) * (inverse_rho_i + other.inverse_density) * (r2 * f)
                / (r2 + splat(terms.laminar_eps));
            for k in 0..D {
                // v_ji laminar, the negated term: subtracted from i, added to j.
                let term = v_ji[k] * laminar;
                sums.a[k] -= term;
                a_j[k] += term;
            }
            // m (rho_j - rho_i) F r^2 / (r^2 + eta^2), the last factor from the shared
            // division.
            let psi = splat(-2.0 * terms.diffusion)
                * (other.density - rho_i)
                * f
                * r2
                * (shared * r * rho_sum);
            sums.drho += psi * other.inverse_density;
            drho_j -= psi * inverse_rho_i;
        }
        let by_lane = lanes::sums_by_lane(a_j, drho_j);
        for lane in 0..LANES {
            // SAFETY: slot j[lane] is in this slab or the next (`NeighbourLists`), which no
            // other thread of this colour touches.
            unsafe { self.sums.add_at(base, bytes[lane], by_lane[lane]) };
        }
        if let (true, Some(smoothing)) = (SURFACE, terms.smoothing) {
            let curvature = terms.curvature;
            let j = offsets.map(|o| base + o);
            let theirs = gather_rows(curvature, j);
            let w = unless_self(kernel.values(r), own.k, j);
            let to_i = w * other.inverse_density * theirs[1];
            sums.weighted = to_i.mul_add(theirs[0], sums.weighted);
            sums.weights += to_i;
            let to_j = w * inverse_rho_i * splat(own.my_weight);
            let rows = [to_j * splat(own.my_kappa), to_j, f64x4::ZERO, f64x4::ZERO];
            let by_lane = lanes::transpose(rows);
            for lane in 0..LANES {
                // SAFETY: as above.
                unsafe { smoothing.add(j[lane], by_lane[lane]) };
            }
        }
    }

    /// Adds a particle's sums over its list, once its last chunk's terms are in, to its slot.
    #[inline(always)]
    fn finish<const SURFACE: bool>(
        &self,
        terms: &Terms<'_, D, K>,
        own: &Own<D>,
        sums: &Accumulators<D>,
    ) {
        // Lanes summed in a fixed order, the same on every target.
        let total = |lanes: f64x4| {
            let l = lanes.to_array();
            (l[0] + l[1]) + (l[2] + l[3])
        };
        let mut a = Vector::<D>::zero();
        for k in 0..D {
            a[k] = total(sums.a[k]);
        }
        // SAFETY: slot k is in this slab.
        unsafe { self.sums.add(own.k, lanes::sum_block(a, total(sums.drho))) };
        if let (true, Some(smoothing)) = (SURFACE, terms.smoothing) {
            let own_sums = f64x4::new([total(sums.weighted), total(sums.weights), 0.0, 0.0]);
            // SAFETY: slot k is in this slab.
            unsafe { smoothing.add(own.k, own_sums) };
        }
    }
}
