//! The records: what a particle's neighbours read of it (position, velocity, density and the
//! equation of state's terms), filled once per evaluation in slot order from the state a
//! scheme asks for; and the views of the last evaluation's rates and lists.

use rayon::prelude::*;
use wide::f64x4;

use super::{StateSource, StateView};
use crate::equation_of_state::Tait;
use crate::lanes::{self, Record};
use crate::neighbours::{CellGrid, NeighbourLists};
use crate::particles::Role;
use crate::vector::Vector;

/// See `RateEvaluator::drift_check`.
pub struct DriftCheck<'a, const D: usize> {
    pub(super) reference: &'a [Vector<D>],
    pub(super) slots: Option<&'a [u32]>,
    pub(super) limit: f64,
    pub(super) stale: bool,
}

impl<const D: usize> DriftCheck<'_, D> {
    /// Whether particle i, now at `position`, has left the lists' reach (or the lists are
    /// stale for every particle).
    #[inline(always)]
    pub fn drifted(&self, i: usize, position: Vector<D>) -> bool {
        self.stale || {
            let k = self.slots.map_or(i, |s| s[i] as usize);
            (position - self.reference[k]).norm_squared() > self.limit
        }
    }
}

/// The rates of the last evaluation, by particle (see `RateEvaluator::last_rates`).
pub struct LastRates<'a, const D: usize> {
    pub(super) sums: &'a [f64x4],
    pub(super) records: &'a [f64x4],
    pub(super) slots: Option<&'a [u32]>,
}

impl<const D: usize> LastRates<'_, D> {
    /// dv/dt (m/s^2) and drho/dt (kg/(m^3 s)) of particle i.
    #[inline(always)]
    pub fn of(&self, i: usize) -> (Vector<D>, f64) {
        lanes::split_sums::<D>(self.sums[self.slot(i)])
    }

    /// The density particle i had in the evaluated state, kg/m^3.
    #[inline(always)]
    pub fn density(&self, i: usize) -> f64 {
        lanes::unpack::<D>(&self.records[lanes::blocks::<D>() * self.slot(i)..]).density
    }

    #[inline(always)]
    fn slot(&self, i: usize) -> usize {
        self.slots.map_or(i, |s| s[i] as usize)
    }
}

/// The midpoint state of `RateEvaluator::evaluate_kicked`, made from the base state and the
/// rates of its evaluation, which are in slot order (`old_slots`, `None` for the identity).
pub(super) struct Kicked<'a, const D: usize> {
    pub(super) base: &'a StateView<'a, D>,
    pub(super) sums: &'a [f64x4],
    pub(super) old_slots: Option<&'a [u32]>,
    pub(super) half_dt: f64,
}

impl<const D: usize> StateSource<D> for Kicked<'_, D> {
    fn len(&self) -> usize {
        self.base.len()
    }

    fn roles(&self) -> &[Role] {
        self.base.role
    }

    #[inline(always)]
    fn state(&self, i: usize) -> (Vector<D>, Vector<D>, f64) {
        let (x, v, rho) = self.base.state(i);
        let k = self.old_slots.map_or(i, |s| s[i] as usize);
        let (a, drho) = lanes::split_sums::<D>(self.sums[k]);
        // As `evaluate_kicked` makes it from the records, which hold x, v and rho exactly.
        (
            x + v * self.half_dt,
            v + a * self.half_dt,
            rho + drho * self.half_dt,
        )
    }
}

/// The record of a particle at position, velocity and density `state`.
#[inline(always)]
pub(super) fn record_of<const D: usize>(
    eos: &Tait,
    state: (Vector<D>, Vector<D>, f64),
) -> Record<D> {
    if eos.exponent == 7.0 {
        record_in::<D, true>(eos, state)
    } else {
        record_in::<D, false>(eos, state)
    }
}

/// `record_of`, with `SEVENTH` telling whether the exponent is 7 (see
/// `pressure_and_sound_speed`).
#[inline(always)]
fn record_in<const D: usize, const SEVENTH: bool>(
    eos: &Tait,
    state: (Vector<D>, Vector<D>, f64),
) -> Record<D> {
    let (x, v, rho) = state;
    let (pressure, sound_speed) = pressure_and_sound_speed::<SEVENTH>(eos, rho);
    Record {
        position: x,
        velocity: v,
        density: rho,
        pressure_term: pressure / (rho * rho),
        sound_speed,
        inverse_density: 1.0 / rho,
    }
}

/// Writes each slot's record from `state`, in the order `order` gives, and returns whether
/// every particle is still within half the skin of where the lists were built (stopping
/// early when one is not: everything is then rebuilt and refilled).
// Never inlined: each pass shows in a profile under its own name.
#[inline(never)]
pub(super) fn fill<const D: usize, S: StateSource<D>>(
    records: &mut Vec<f64x4>,
    order: &[u32],
    lists: &NeighbourLists<D>,
    eos: &Tait,
    state: &S,
) -> bool {
    let n = state.len();
    let blocks = lanes::blocks::<D>();
    records.resize(n * blocks, f64x4::ZERO);
    let reference = lists.reference();
    let limit = lists.drift_limit_squared();
    assert_eq!(order.len(), n, "the cell order is of another particle set");
    assert_eq!(reference.len(), n, "the lists are of another particle set");
    // A few microseconds of packing a task, so that a jet of a thousand or two particles still
    // splits across both threads (at 1024 every evaluation's fill ran on one). Each task is a
    // plain loop with its finding in a register: an `any` over the slots would test a shared
    // flag per slot (about 35 instructions a slot with its iterator adapters, a fifth of an
    // RKF45 stage's fill), to stop early in the one evaluation in ten or twenty that rebuilds.
    let moved = records
        .par_chunks_mut(blocks * CHUNK)
        .zip(order.par_chunks(CHUNK))
        .zip(reference.par_chunks(CHUNK))
        .map(|((records, order), reference)| fill_run(records, order, reference, limit, eos, state))
        .reduce(|| false, |a, b| a | b);
    !moved
}

/// The slots of a task of the fills (`fill`, `fill_with_positions`).
const CHUNK: usize = 256;

/// The records of a run of slots, whose particles `order` gives, into `records` (theirs
/// only); returns whether any particle has moved more than `limit` (squared, m^2) from its
/// position in `reference` (theirs too). A plain loop with its finding in a register, which
/// walks the references beside the records (no bounds check a slot).
#[inline(always)]
pub(super) fn fill_run<const D: usize, S: StateSource<D>>(
    records: &mut [f64x4],
    order: &[u32],
    reference: &[Vector<D>],
    limit: f64,
    eos: &Tait,
    state: &S,
) -> bool {
    // The equation of state's form told once a run, not once a slot.
    if eos.exponent == 7.0 {
        fill_run_with(records, order, reference, limit, state, |x| {
            record_in::<D, true>(eos, x)
        })
    } else {
        fill_run_with(records, order, reference, limit, state, |x| {
            record_in::<D, false>(eos, x)
        })
    }
}

/// `fill_run`, each record made of its particle's state by `make` (`record_in` for the
/// exponent's form, inlined in each instance).
#[inline(always)]
fn fill_run_with<const D: usize, S: StateSource<D>>(
    records: &mut [f64x4],
    order: &[u32],
    reference: &[Vector<D>],
    limit: f64,
    state: &S,
    make: impl Fn((Vector<D>, Vector<D>, f64)) -> Record<D>,
) -> bool {
    debug_assert_eq!(reference.len(), order.len());
    let records = records.chunks_exact_mut(lanes::blocks::<D>()).zip(order);
    let mut moved = false;
    for ((record, &i), reference) in records.zip(reference) {
        let x = state.state(i as usize);
        lanes::pack(&make(x), record);
        moved |= (x.0 - *reference).norm_squared() > limit;
    }
    moved
}

/// Re-sorts the grid for `state`, fills the records in the new order and builds the lists.
// Never inlined: each pass shows in a profile under its own name.
#[inline(never)]
pub(super) fn rebuild<const D: usize, S: StateSource<D>>(
    grid: &mut CellGrid<D>,
    lists: &mut NeighbourLists<D>,
    records: &mut Vec<f64x4>,
    eos: &Tait,
    state: &S,
) {
    grid.rebuild_with(state.len(), |i| state.state(i).0);
    let grid = &*grid;
    // The lists' reference positions are written in the records' fill, slot by slot beside
    // the records, with no pass of their own.
    lists.build_writing_reference(grid, |reference| {
        fill_with_positions(records, grid.cell_order(), reference, eos, state)
    });
}

/// `fill` with no drift check, each slot's position written into `positions` (by slot) too.
// Never inlined: each pass shows in a profile under its own name.
#[inline(never)]
fn fill_with_positions<const D: usize, S: StateSource<D>>(
    records: &mut Vec<f64x4>,
    order: &[u32],
    positions: &mut [Vector<D>],
    eos: &Tait,
    state: &S,
) {
    let n = state.len();
    let blocks = lanes::blocks::<D>();
    records.resize(n * blocks, f64x4::ZERO);
    assert!(
        order.len() == n && positions.len() == n,
        "the cell order is of another particle set"
    );
    records
        .par_chunks_mut(blocks * CHUNK)
        .zip(order.par_chunks(CHUNK))
        .zip(positions.par_chunks_mut(CHUNK))
        .for_each(|((records, order), positions)| {
            let slots = records.chunks_exact_mut(blocks).zip(order).zip(positions);
            if eos.exponent == 7.0 {
                for ((record, &i), position) in slots {
                    let x = state.state(i as usize);
                    lanes::pack(&record_in::<D, true>(eos, x), record);
                    *position = x.0;
                }
            } else {
                for ((record, &i), position) in slots {
                    let x = state.state(i as usize);
                    lanes::pack(&record_in::<D, false>(eos, x), record);
                    *position = x.0;
                }
            }
        });
}

/// P(rho) and c(rho), sharing the powers of rho / rho0 for the common gamma = 7 (the same
/// products, in the same order, as `Tait::pressure` and `Tait::local_sound_speed`);
/// `SEVENTH` says that the exponent is 7, told by the caller once for many particles.
#[inline(always)]
fn pressure_and_sound_speed<const SEVENTH: bool>(eos: &Tait, density: f64) -> (f64, f64) {
    debug_assert_eq!(SEVENTH, eos.exponent == 7.0);
    if SEVENTH {
        let ratio = density / eos.rest_density;
        let r2 = ratio * ratio;
        let r4 = r2 * r2;
        (
            eos.b * (ratio * r2 * r4 - 1.0),
            eos.sound_speed * r2 * ratio,
        )
    } else {
        (eos.pressure(density), eos.local_sound_speed(density))
    }
}
