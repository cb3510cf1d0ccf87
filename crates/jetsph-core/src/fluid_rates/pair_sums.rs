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

/// What a chunk's terms need of its head (see `PairSums::pair_sums`).
struct Head<const D: usize> {
    offsets: [usize; LANES],
    bytes: [usize; LANES],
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

impl<const D: usize, K: Kernel> PairSums<'_, D, K> {
    /// The pairs listed by the slots of slab `s`.
    // One function per slab with each particle's sums inlined into its loop; never inlined
    // itself, so that it shows in a profile. The constants of the pair terms (the kernel's, the
    // viscosity's, their splats) are still read from the model and made for each particle
    // (about twenty instructions a particle): made once per slab, they stayed in registers
    // through the chunk loop, which then spilled its accumulators and ran 3% more instructions
    // in all on the 2D dam break (branch `speed28-constants-attempt`).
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
                for list in slab.lists() {
                    self.pair_sums::<PERIODIC, EXTRAS, SURFACE, LINEAR, _>(list);
                }
            }
            SlabLists::Far(slab) => {
                for list in slab.lists() {
                    self.pair_sums::<PERIODIC, EXTRAS, SURFACE, LINEAR, _>(list);
                }
            }
        }
    }

    /// The terms of eqs. (1) and (3) for slot k and each slot it lists, `LANES` at a time,
    /// added to both. `PERIODIC` folds separations to their nearest image; `EXTRAS` adds the
    /// laminar term and density diffusion (each with a zero coefficient when the case leaves it
    /// out); `SURFACE` the smoothing of the interface curvature for the surface force (see
    /// `continuum_surface_force`); `LINEAR` says that beta is zero (the artificial viscosity is
    /// then linear in mu), where the loop would otherwise test it once per four pairs (five
    /// instructions of about 120, which the optimiser did not hoist). Each is a separate
    /// instance, so that the common case carries none of them.
    ///
    /// One division serves the pair: 1 / (r (r^2 + eta^2) (rho_i + rho_j)) gives both 1/r for
    /// the kernel and the artificial viscosity's 1 / ((r^2 + eta^2) rho_mean), and the viscosity
    /// is selected, not branched on: whether a pair approaches is a coin toss in a moving flow
    /// (whether beta is zero is the same for every pair, and costs no misprediction).
    #[inline(always)]
    fn pair_sums<
        const PERIODIC: bool,
        const EXTRAS: bool,
        const SURFACE: bool,
        const LINEAR: bool,
        E: Entry,
    >(
        &self,
        list: List<'_, E>,
    ) {
        let k = list.owner();
        let model = self.model;
        debug_assert!(!LINEAR || model.beta == 0.0, "a linear viscosity with beta");
        // m F(r) per pair: the mass is in the kernel.
        let kernel = self.kernel.scaled(model.mass);
        let records = self.records;
        let h = model.smoothing_length;
        let (alpha, beta, eta_squared, nu) = (
            model.alpha,
            model.beta,
            model.eta_squared,
            model.kinematic_viscosity,
        );
        let laminar_eps = 0.01 * h * h;
        let diffusion = model
            .delta
            .map_or(0.0, |delta| delta * h * model.eos.sound_speed);
        // Below any real separation; keeps the pad lanes (r = 0) finite.
        let smallest_r2 = 1e-24 * h * h;
        let mut period = [(0.0, 0.0); D];
        if PERIODIC {
            for (axis, p) in period.iter_mut().enumerate() {
                *p = self.grid.period(axis).map_or((0.0, 0.0), |l| (l, 1.0 / l));
            }
        }
        // SAFETY: slot k is in this slab, whose records no thread writes meanwhile.
        let my_record = unsafe { records.slot(k) };
        let me = lanes::unpack::<D>(my_record);
        let mine = lanes::relative_blocks::<D>(my_record);

        let splat = f64x4::splat;
        let (rho_i, p_i, c_i, inverse_rho_i) = (
            splat(me.density),
            splat(me.pressure_term),
            splat(me.sound_speed),
            splat(me.inverse_density),
        );
        let mut sum_a = [f64x4::ZERO; D];
        let mut sum_drho = f64x4::ZERO;
        // The curvature smoothing: sum_j V_j W_ij w_j kappa_j and sum_j V_j W_ij w_j.
        let (curvature, smoothing) = match &self.capillary {
            Some(c) if SURFACE => (c.curvature, Some(c.smoothing)),
            _ => (&[][..], None),
        };
        let [my_kappa, my_weight, _, _] = if SURFACE {
            curvature[k].to_array()
        } else {
            [0.0; 4]
        };
        let (mut weighted, mut weights) = (f64x4::ZERO, f64x4::ZERO);
        // The neighbours' records and sums are addressed from the list's base, each by one
        // byte offset (`lanes::block_bytes`).
        let base = list.base();
        // The head of a chunk: its records, separations, r and the shared division, the long
        // chain of latencies (two loads, the square root, the division) that the rest waits on.
        let head = |offsets: [usize; LANES]| {
            let bytes = offsets.map(lanes::block_bytes);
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
                let rho_sum = rho_i + other.density;
                (
                    other,
                    rho_sum,
                    p_i + other.pressure_term,
                    c_i + other.sound_speed,
                )
            } else {
                // SAFETY: as above.
                let relative = unsafe { records.relative_at(base, bytes, &mine) };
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
                for (k, p) in period.iter().enumerate() {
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
            let r2 = r2.fast_max(splat(smallest_r2));
            let r = r2.sqrt();
            let softened_sum = (r2 + splat(eta_squared)) * rho_sum;
            let shared = splat(1.0) / (r * softened_sum);
            Head {
                offsets,
                bytes,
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
        };
        // The terms of a chunk from its head, added to both particles of each pair.
        let mut tail = |chunk: Head<D>| {
            let Head {
                offsets,
                bytes,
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
            // m F(r), zero beyond the support (the list's skin): the pair then adds nothing.
            let f = kernel.gradient_factors(r, shared * softened_sum);
            // Monaghan's Pi_ij for approaching pairs, mu = h v.r / (r^2 + eta^2):
            // (beta mu - alpha c_mean) mu / rho_mean, with mu_over_rho = mu / rho_mean.
            let mu_over_rho = splat(2.0 * h) * v_dot_r * (shared * r);
            let viscosity = if LINEAR || beta == 0.0 {
                splat(-0.5 * alpha) * c_sum * mu_over_rho
            } else {
                (splat(0.5 * beta) * rho_sum).mul_add(mu_over_rho, splat(-0.5 * alpha) * c_sum)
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
                sum_a[k] -= a_j[k];
            }
            let mut drho_j = continuity;
            sum_drho += continuity;
            if EXTRAS {
                let laminar = splat(nu) * (inverse_rho_i + other.inverse_density) * (r2 * f)
                    / (r2 + splat(laminar_eps));
                for k in 0..D {
                    // v_ji laminar, the negated term: subtracted from i, added to j.
                    let term = v_ji[k] * laminar;
                    sum_a[k] -= term;
                    a_j[k] += term;
                }
                // m (rho_j - rho_i) F r^2 / (r^2 + eta^2), the last factor from the shared
                // division.
                let psi = splat(-2.0 * diffusion)
                    * (other.density - rho_i)
                    * f
                    * r2
                    * (shared * r * rho_sum);
                sum_drho += psi * other.inverse_density;
                drho_j -= psi * inverse_rho_i;
            }
            let by_lane = lanes::sums_by_lane(a_j, drho_j);
            for lane in 0..LANES {
                // SAFETY: slot j[lane] is in this slab or the next (`NeighbourLists`), which no
                // other thread of this colour touches.
                unsafe { self.sums.add_at(base, bytes[lane], by_lane[lane]) };
            }
            if let (true, Some(smoothing)) = (SURFACE, smoothing) {
                let j = offsets.map(|o| base + o);
                let theirs = gather_rows(curvature, j);
                let w = unless_self(kernel.values(r), k, j);
                let to_i = w * other.inverse_density * theirs[1];
                weighted = to_i.mul_add(theirs[0], weighted);
                weights += to_i;
                let to_j = w * inverse_rho_i * splat(my_weight);
                let rows = [to_j * splat(my_kappa), to_j, f64x4::ZERO, f64x4::ZERO];
                let by_lane = lanes::transpose(rows);
                for lane in 0..LANES {
                    // SAFETY: as above.
                    unsafe { smoothing.add(j[lane], by_lane[lane]) };
                }
            }
        };
        // Software pipelined: the next chunk's head is issued before this chunk's terms, so
        // that its square root and division run while these wait on the last ones (on the 2D
        // dam break a quarter of the loop's samples sat just after them). Each chunk's terms
        // are still added in list order, so every sum is the same, bit for bit.
        let mut chunks = list.offset_chunks();
        if let Some(first) = chunks.next() {
            let mut current = head(first);
            for offsets in chunks {
                let next = head(offsets);
                tail(current);
                current = next;
            }
            tail(current);
        }
        // Lanes summed in a fixed order, the same on every target.
        let total = |lanes: f64x4| {
            let l = lanes.to_array();
            (l[0] + l[1]) + (l[2] + l[3])
        };
        let mut a = Vector::<D>::zero();
        for k in 0..D {
            a[k] = total(sum_a[k]);
        }
        // SAFETY: slot k is in this slab.
        unsafe { self.sums.add(k, lanes::sum_block(a, total(sum_drho))) };
        if let (true, Some(smoothing)) = (SURFACE, smoothing) {
            let own = f64x4::new([total(weighted), total(weights), 0.0, 0.0]);
            // SAFETY: slot k is in this slab.
            unsafe { smoothing.add(k, own) };
        }
    }
}
