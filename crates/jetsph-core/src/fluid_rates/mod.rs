//! The right-hand side of the SPH equations: for every particle, dv/dt and drho/dt.
//!
//! - momentum, eq. (1): dv_i/dt = -sum_j m (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) grad_i W_ij + g,
//!   with Monaghan (1992)'s artificial viscosity Pi_ij;
//! - continuity, eq. (3): drho_i/dt = sum_j m (v_i - v_j) . grad_i W_ij;
//! - when nu > 0, the laminar viscous term of Morris, Fox & Zhu (1997):
//!   sum_j m (mu_i + mu_j) r_ij . grad_i W_ij / (rho_i rho_j (r_ij^2 + 0.01 h^2)) v_ij, mu = rho nu;
//! - optionally, delta-SPH density diffusion (Molteni & Colagrossi 2009):
//!   delta h c0 sum_j psi_ij . grad_i W_ij m / rho_j, psi_ij = 2 (rho_j - rho_i) (x_j - x_i) / r^2;
//! - the Lennard-Jones wall force, eq. (5) (see `lennard_jones`), and for no-slip walls the
//!   laminar term against the mirror images of the neighbours (Takeda et al. 1994), whose
//!   velocity is reflected about the wall's, so that the fluid is dragged to it.
//!
//! Each pair is computed once and added to both its particles: grad_i W_ij = -grad_j W_ji, so
//! the terms of i and of j are the same numbers, negated for the momentum and laminar terms (the
//! pair's forces are equal and opposite, and momentum is conserved to rounding), equal for
//! continuity, and for density diffusion the same but for the factor m / rho_j against
//! m / rho_i. The neighbour lists hold each pair once, in slabs summed in two colours (see
//! `NeighbourLists`): no two threads ever add to one particle at once, and every particle's sums
//! are taken in an order that does not depend on the thread count.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use wide::f64x4;

use crate::case::KernelKind;
use crate::continuum_surface_force::passes::{Capillary, Geometry};
use crate::continuum_surface_force::SurfaceTension;
use crate::equation_of_state::Tait;
use crate::kernel::{CubicSpline, Kernel, WendlandC2};
use crate::lanes;
use crate::lennard_jones::{LennardJones, WallFace};
use crate::neighbours::{CellGrid, NeighbourLists};
use crate::particles::Role;
use crate::vector::Vector;

mod face_screen;
mod own_terms;
mod pair_sums;
mod records;
#[cfg(test)]
pub(crate) mod tests;

pub use face_screen::Confinement;
pub(crate) use face_screen::FaceScreen;
use own_terms::{OwnCapillary, OwnTerms, SharedOut};
pub(crate) use pair_sums::SharedSums;
use pair_sums::{PairCapillary, PairSums, SharedRecords};
use records::{fill, fill_run, rebuild, record_of, Kicked};
pub use records::{DriftCheck, LastRates};

/// The fixed parameters of the equations.
#[derive(Clone, Debug)]
pub struct FluidModel<const D: usize> {
    /// m, kg (per unit depth in 2D).
    pub mass: f64,
    /// h, m.
    pub smoothing_length: f64,
    pub kernel: KernelKind,
    pub eos: Tait,
    pub alpha: f64,
    pub beta: f64,
    /// (eta h)^2, m^2.
    pub eta_squared: f64,
    /// nu, m^2/s.
    pub kinematic_viscosity: f64,
    pub delta: Option<f64>,
    pub gravity: Vector<D>,
    pub wall_model: LennardJones,
    pub faces: Vec<WallFace<D>>,
    /// The continuum surface force and the walls' wetting; `None` without surface tension,
    /// and then the evaluation is exactly the one without the model.
    pub surface_tension: Option<SurfaceTension>,
}

impl<const D: usize> FluidModel<D> {
    pub fn support_radius(&self) -> f64 {
        2.0 * self.smoothing_length
    }
}

/// Where the state at which the rates are wanted comes from: particle i's position, velocity
/// and density, computed when the evaluation reads it (so a scheme's intermediate state need
/// not be stored).
pub trait StateSource<const D: usize>: Sync {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Each particle's role: only free fluid gets rates (the others' motion is prescribed).
    fn roles(&self) -> &[Role];
    /// Whether particle i is free fluid.
    #[inline(always)]
    fn is_fluid(&self, i: usize) -> bool {
        self.roles()[i] == Role::Fluid
    }
    /// Position (m), velocity (m/s) and density (kg/m^3) of particle i.
    fn state(&self, i: usize) -> (Vector<D>, Vector<D>, f64);
}

/// A read-only view of a state stored in arrays.
#[derive(Clone, Copy)]
pub struct StateView<'a, const D: usize> {
    pub position: &'a [Vector<D>],
    pub velocity: &'a [Vector<D>],
    pub density: &'a [f64],
    pub role: &'a [Role],
}

impl<const D: usize> StateSource<D> for StateView<'_, D> {
    fn len(&self) -> usize {
        self.position.len()
    }

    fn roles(&self) -> &[Role] {
        self.role
    }

    #[inline(always)]
    fn state(&self, i: usize) -> (Vector<D>, Vector<D>, f64) {
        (self.position[i], self.velocity[i], self.density[i])
    }
}

/// What a caller takes of each fluid particle's rates as an evaluation's finish makes them,
/// reduced over the particles: a scheme whose next pass would read every particle's rates
/// again (RKF45's error estimate, after its last stage) does its part there instead, with
/// the rates still in registers, and saves that pass and its join.
pub trait RatesSeen: Sync {
    /// What is found over a run of particles; `merge` must be associative and commutative,
    /// so that the split of the particles among tasks changes nothing.
    type Found: Copy + Send;
    /// What is found over no particles.
    fn none(&self) -> Self::Found;
    /// `found`, with free fluid particle i's rates `rates` (one block: dv/dt then drho/dt, as
    /// written out) taken in.
    fn see(&self, i: usize, rates: f64x4, found: Self::Found) -> Self::Found;
    fn merge(a: Self::Found, b: Self::Found) -> Self::Found;
}

/// Takes nothing (every evaluation but those that are asked for something).
impl RatesSeen for () {
    type Found = ();
    #[inline(always)]
    fn none(&self) {}
    #[inline(always)]
    fn see(&self, _: usize, _: f64x4, _: ()) {}
    #[inline(always)]
    fn merge(_: (), _: ()) {}
}

/// The largest speed, local sound speed (at least c0) and acceleration over the fluid at the
/// state of an evaluation: what the stable time step depends on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateBounds {
    /// m/s
    pub speed: f64,
    /// m/s
    pub sound_speed: f64,
    /// m/s^2
    pub acceleration: f64,
}

impl RateBounds {
    /// Each bound the larger of the two. A NaN in `other` is passed over, as `f64::max` passes
    /// it; `self` is never NaN (bounds start from `OwnTerms::none`, finite, and only ever take
    /// a larger number), so one comparison serves where `f64::max` tests both for NaN.
    fn max(self, other: Self) -> Self {
        let larger = |mine: f64, theirs: f64| if theirs > mine { theirs } else { mine };
        Self {
            speed: larger(self.speed, other.speed),
            sound_speed: larger(self.sound_speed, other.sound_speed),
            acceleration: larger(self.acceleration, other.acceleration),
        }
    }
}

/// Evaluates the rates; owns the neighbour grid, the neighbour lists and the scratch they
/// need, allocated once. The rates of the last evaluation stay here, with the state they were
/// evaluated at (`last_rates`), so that a scheme can build its next state from them.
pub struct RateEvaluator<const D: usize> {
    pub model: FluidModel<D>,
    pub grid: CellGrid<D>,
    lists: NeighbourLists<D>,
    /// What a particle's neighbours read of it, computed once per evaluation (not once per
    /// pair), in slot order: `lanes::blocks::<D>()` blocks per slot (see `lanes`).
    records: Vec<f64x4>,
    /// Each slot's pair sums, one block (see `lanes`); after an evaluation, its rates.
    sums: Vec<f64x4>,
    /// The faces within whose reach a particle feels a wall: the Lennard-Jones force's, and
    /// for a no-slip face with a viscous fluid the kernel support.
    screen: FaceScreen<D>,
    confinement: Confinement<D>,
    /// With surface tension: the faces within the kernel's support, and the passes' scratch.
    capillary: Option<(FaceScreen<D>, Capillary)>,
    /// The particle (by index; `usize::MAX` for none) that had drifted farthest in the task
    /// that stopped the last pair pass to find the lists stale: the fastest of the flow, the
    /// first to leave them again. An evaluation that fills the records in its pair pass tests
    /// it alone first (see `evaluate_with`). Only a guess: any index stands for some
    /// particle, and the test only decides whether the pass runs at all.
    watch: AtomicUsize,
}

impl<const D: usize> RateEvaluator<D> {
    /// `grid` must allow queries up to `RateEvaluator::search_radius(&model)`.
    pub fn new(model: FluidModel<D>, grid: CellGrid<D>) -> Self {
        let lists = NeighbourLists::new(model.support_radius(), Self::skin(&model));
        let wall_reach = model.wall_model.reach();
        let viscous = model.kinematic_viscosity > 0.0;
        let screen = FaceScreen::new(&model.faces, |face| {
            if face.no_slip && viscous {
                wall_reach.max(model.support_radius())
            } else {
                wall_reach
            }
        });
        let confinement = Confinement::new(&model.faces);
        let capillary = model.surface_tension.as_ref().map(|tension| {
            let reach = tension.reach();
            (
                FaceScreen::new(&model.faces, |_| reach),
                Capillary::default(),
            )
        });
        Self {
            model,
            grid,
            lists,
            records: Vec::new(),
            sums: Vec::new(),
            screen,
            confinement,
            capillary,
            watch: AtomicUsize::new(usize::MAX),
        }
    }

    /// The radius the neighbour grid must serve: the kernel support plus the lists' skin.
    pub fn search_radius(model: &FluidModel<D>) -> f64 {
        model.support_radius() + Self::skin(model)
    }

    /// A tenth of h: a step moves a particle at most cfl h v / (c + v), a few hundredths of h.
    fn skin(model: &FluidModel<D>) -> f64 {
        0.1 * model.smoothing_length
    }

    /// Builds the neighbour lists for `positions`, stored in the grid's cell order (particle k
    /// in slot k), on the grid as it stands, which the caller has just made current for them
    /// and adopted that order of (as the simulation does when it sorts by cell).
    pub fn prepare(&mut self, positions: &[Vector<D>]) {
        assert!(
            self.grid.slots().is_none(),
            "prepare is for storage sorted by cell (`CellGrid::adopt_cell_order`)"
        );
        self.lists.build_in_slot_order(&self.grid, positions);
    }

    /// The grid's cell order, and the records' memory (at least `bytes` of it) lent as scratch
    /// between evaluations, for the particle storage to reorder through: the next evaluation
    /// refills every record, so nothing in them needs keeping. The rates of the last evaluation
    /// (`last_rates`) are no longer readable afterwards.
    pub fn cell_order_and_scratch(&mut self, bytes: usize) -> (&[u32], &mut [f64x4]) {
        let blocks = bytes.div_ceil(std::mem::size_of::<f64x4>());
        if self.records.len() < blocks {
            // Room for every particle's record, which the next evaluation fills: the memory
            // grown now is then the records' for good. Grown to the scratch alone, it was
            // moved a moment later, and the smaller block freed (16 bytes a particle in 2D)
            // stayed resident in the allocator's arena for the rest of the run.
            let records = self.grid.cell_order().len() * lanes::blocks::<D>();
            self.records
                .reserve_exact(records.max(blocks) - self.records.len());
            self.records.resize(blocks, f64x4::ZERO);
        }
        (self.grid.cell_order(), &mut self.records)
    }

    /// Whether the lists built last still hold every pair for `positions`: the same particles,
    /// none moved more than half the skin since.
    pub fn lists_hold(&self, positions: &[Vector<D>]) -> bool {
        self.lists.holds(&self.grid, positions)
    }

    /// Tells, particle by particle, whether the lists built last have gone stale (see
    /// `lists_hold`), for a caller that passes over the particles anyway.
    pub fn drift_check(&self, particles: usize) -> DriftCheck<'_, D> {
        let reference = self.lists.reference();
        DriftCheck {
            reference,
            slots: self.grid.slots(),
            limit: self.lists.drift_limit_squared(),
            stale: reference.len() != particles || self.grid.cell_order().len() != particles,
        }
    }

    /// Marks the lists stale: the particle set changed (fed, removed), so their indices no
    /// longer name the same particles.
    pub fn invalidate_lists(&mut self) {
        self.lists.invalidate();
    }

    /// How often the neighbour lists were rebuilt (for benchmarks and tests).
    pub fn list_builds(&self) -> u64 {
        self.lists.builds()
    }

    /// Evaluates the rates at `state` and returns the bounds the time step needs; the rates
    /// stay here (`last_rates`). Nozzle particles get zero rates: their motion is prescribed.
    pub fn evaluate<S: StateSource<D>>(&mut self, state: &S) -> RateBounds {
        self.evaluate_with(state, None, &()).0
    }

    /// `evaluate`, writing the rates out too, by particle: one block each, dv/dt then
    /// drho/dt, as `lanes::sum_block` lays them out (`lanes::split_sums` reads one). One
    /// 32-byte store a particle, and a reader that weighs rates (a Runge-Kutta stage) weighs
    /// the acceleration and the density rate together in one four-lane product.
    pub fn evaluate_into_blocks<S: StateSource<D>>(
        &mut self,
        state: &S,
        rates: &mut Vec<f64x4>,
    ) -> RateBounds {
        self.evaluate_into_blocks_seen(state, rates, &()).0
    }

    /// `evaluate_into_blocks`, handing each fluid particle's rates to `seen` too; returns
    /// what it found besides the bounds.
    pub fn evaluate_into_blocks_seen<S: StateSource<D>, W: RatesSeen>(
        &mut self,
        state: &S,
        rates: &mut Vec<f64x4>,
        seen: &W,
    ) -> (RateBounds, W::Found) {
        rates.resize(state.len(), f64x4::ZERO);
        self.evaluate_with(state, Some(rates), seen)
    }

    /// `evaluate_into_blocks`, with the rates split into dv/dt and drho/dt (for callers
    /// outside a scheme's loop: it goes through a block array of its own).
    pub fn evaluate_into<S: StateSource<D>>(
        &mut self,
        state: &S,
        acceleration: &mut Vec<Vector<D>>,
        density_rate: &mut Vec<f64>,
    ) -> RateBounds {
        let mut rates = Vec::new();
        let bounds = self.evaluate_into_blocks(state, &mut rates);
        (*acceleration, *density_rate) = rates.into_iter().map(lanes::split_sums::<D>).unzip();
        bounds
    }

    /// Evaluates the rates at the state `half_dt` on from the last evaluation's, which was at
    /// `base`: x + half_dt v, v + half_dt a and rho + half_dt drho/dt, with the rates of that
    /// evaluation (the symplectic scheme's midpoint). That state is made where it is read,
    /// from the last evaluation's records and rates, and never stored elsewhere.
    pub fn evaluate_kicked(&mut self, base: &StateView<'_, D>, half_dt: f64) -> RateBounds {
        let blocks = lanes::blocks::<D>();
        debug_assert_eq!(
            self.records.len(),
            blocks * base.len(),
            "kicked from another state"
        );
        let limit = self.lists.drift_limit_squared();
        let reference = self.lists.reference();
        let eos = self.model.eos;
        // In tasks of 256 slots, each a plain loop with its finding in a register (as `fill`).
        const CHUNK: usize = 256;
        let drifted = reference.len() != base.len()
            || self
                .records
                .par_chunks_mut(blocks * CHUNK)
                .zip(self.sums.par_chunks(CHUNK))
                .zip(reference.par_chunks(CHUNK))
                .map(|((records, sums), reference)| {
                    let mut drifted = false;
                    for ((record, sum), reference) in
                        records.chunks_exact_mut(blocks).zip(sums).zip(reference)
                    {
                        let me = lanes::unpack::<D>(&*record);
                        let (a, drho) = lanes::split_sums::<D>(*sum);
                        let kicked = (
                            me.position + me.velocity * half_dt,
                            me.velocity + a * half_dt,
                            me.density + drho * half_dt,
                        );
                        lanes::pack(&record_of(&eos, kicked), record);
                        drifted |= (kicked.0 - *reference).norm_squared() > limit;
                    }
                    drifted
                })
                .reduce(|| false, |a, b| a | b);
        if drifted {
            // The lists no longer hold at the midpoint: rebuild for it, with the same state
            // made from `base` and the rates, which are still in the old slot order.
            let old_slots = self.grid.take_slots();
            let source = Kicked {
                base,
                sums: &self.sums,
                old_slots: old_slots.as_deref(),
                half_dt,
            };
            rebuild(
                &mut self.grid,
                &mut self.lists,
                &mut self.records,
                &eos,
                &source,
            );
        }
        self.found(base.role, None, &()).0
    }

    /// The grid, lists and records rebuilt for `state`.
    fn rebuild_for<S: StateSource<D>>(&mut self, state: &S) {
        rebuild(
            &mut self.grid,
            &mut self.lists,
            &mut self.records,
            &self.model.eos,
            state,
        );
    }

    /// What keeps the fluid in front of the walls (for the schemes' final updates).
    pub fn confinement(&self) -> &Confinement<D> {
        &self.confinement
    }

    /// The rates of the last evaluation, and its densities, by particle.
    pub fn last_rates(&self) -> LastRates<'_, D> {
        LastRates {
            sums: &self.sums,
            records: &self.records,
            slots: self.grid.slots(),
        }
    }

    fn evaluate_with<S: StateSource<D>, W: RatesSeen>(
        &mut self,
        state: &S,
        out: Option<&mut [f64x4]>,
        seen: &W,
    ) -> (RateBounds, W::Found) {
        let n = state.len();
        let current = self.lists.reference().len() == n && self.grid.cell_order().len() == n;
        if current && self.fills_in_pair_pass() {
            // The records are filled in the pair pass's first colour, each task its own slots,
            // and the same tasks check that the lists still hold; when they do not, the pass
            // stops and what it wrote is thrown away: the grid and lists are rebuilt for this
            // state, and the rates found as below. The tasks notice only as they reach the
            // particles that drifted, so a stopped pass has done most of its pairs (on the
            // plane jet, 56 to 70 % of them: the first particle to leave the lists lies in the
            // first tenth of the slots or in the last fifth, seldom between). The watched
            // particle, the farthest drifted when a pass last stopped, is tested alone first:
            // where it has left the lists the pass would stop too, and is not run.
            self.records.resize(n * lanes::blocks::<D>(), f64x4::ZERO);
            let mut out = out;
            if !self.watched_drifted(state) {
                let again = out.as_deref_mut();
                if let Some(found) = self.rates(state.roles(), again, Some(state), seen) {
                    return found;
                }
            }
            self.rebuild_for(state);
            return self.found(state.roles(), out, seen);
        }
        // The records are filled in the grid's slot order, and the same pass checks that the
        // lists still hold; when they do not, the grid and lists are rebuilt for this state
        // and the records refilled in the new order.
        let current = current
            && fill(
                &mut self.records,
                self.grid.cell_order(),
                &self.lists,
                &self.model.eos,
                state,
            );
        if !current {
            self.rebuild_for(state);
        }
        self.found(state.roles(), out, seen)
    }

    /// Whether the watched particle (`watch`) has moved more than half the skin since the
    /// lists were built, at `state`, for which they are current: the test of `fill_run`.
    fn watched_drifted<S: StateSource<D>>(&self, state: &S) -> bool {
        let i = self.watch.load(Ordering::Relaxed);
        i < state.len() && {
            let k = self.grid.slots().map_or(i, |s| s[i] as usize);
            let reference = self.lists.reference()[k];
            (state.state(i).0 - reference).norm_squared() > self.lists.drift_limit_squared()
        }
    }

    /// Whether the pair pass may fill the records itself, in its first colour: each task
    /// there reads only the records of its own two slabs. Not with surface tension, whose
    /// passes read the records before the pair pass, nor with a no-slip wall and a viscous
    /// fluid, whose drag reads the records around a particle's mirror image, which may lie in
    /// a slab of another task.
    fn fills_in_pair_pass(&self) -> bool {
        let drag =
            self.model.kinematic_viscosity > 0.0 && self.model.faces.iter().any(|f| f.no_slip);
        self.model.surface_tension.is_none() && !drag
    }

    /// `rates` at the state in the records, which are made.
    fn found<W: RatesSeen>(
        &mut self,
        roles: &[Role],
        out: Option<&mut [f64x4]>,
        seen: &W,
    ) -> (RateBounds, W::Found) {
        self.rates(roles, out, None::<&StateView<'_, D>>, seen)
            .expect("a pass that does not fill the records runs to its end")
    }

    /// The rates at the state in the records, or with `fill` at that state, whose records the
    /// pair pass makes (`None` if the lists no longer hold for it): the pair sums, then each
    /// particle's own terms.
    fn rates<S: StateSource<D>, W: RatesSeen>(
        &mut self,
        roles: &[Role],
        out: Option<&mut [f64x4]>,
        fill: Option<&S>,
        seen: &W,
    ) -> Option<(RateBounds, W::Found)> {
        let n = self.records.len() / lanes::blocks::<D>();
        self.sums.resize(n, f64x4::ZERO);
        let h = self.model.smoothing_length;
        match self.model.kernel {
            KernelKind::CubicSpline => self.sum(CubicSpline::new(h, D), roles, out, fill, seen),
            KernelKind::WendlandC2 => self.sum(WendlandC2::new(h, D), roles, out, fill, seen),
        }
    }

    /// The pair sums, slab by slab in two colours (`NeighbourLists::in_two_colours`), and each
    /// particle's own terms once its sums are complete; returns the bounds over the fluid. With
    /// surface tension, the colour and curvature passes (`continuum_surface_force`) run first,
    /// in the same schedule, and this pass adds the force.
    // Never inlined: the pass shows in a profile under its own name.
    #[inline(never)]
    fn sum<K: Kernel, S: StateSource<D>, W: RatesSeen>(
        &mut self,
        kernel: K,
        roles: &[Role],
        out: Option<&mut [f64x4]>,
        fill: Option<&S>,
        seen: &W,
    ) -> Option<(RateBounds, W::Found)> {
        debug_assert!(fill.is_none() || self.fills_in_pair_pass());
        let surface = match (&self.model.surface_tension, &mut self.capillary) {
            (Some(tension), Some((screen, capillary))) => {
                let geometry = Geometry {
                    grid: &self.grid,
                    lists: &self.lists,
                    records: &self.records,
                    faces: &self.model.faces,
                    screen,
                    mass: self.model.mass,
                    smoothing_length: self.model.smoothing_length,
                };
                capillary.prepare(kernel, tension, &geometry);
                Some((tension, &*screen, capillary))
            }
            _ => None,
        };
        let sums = SharedSums::of(&mut self.sums);
        // Shared through a pointer from here on: with `fill`, the first colour's tasks write
        // them (see `SharedRecords`).
        let records = SharedRecords::<D>::of(&mut self.records);
        let (pair_capillary, own_capillary) = match surface {
            Some((tension, screen, capillary)) => {
                let smoothing = SharedSums::of(&mut capillary.smoothing);
                (
                    Some(PairCapillary {
                        curvature: &capillary.curvature,
                        smoothing,
                    }),
                    Some(OwnCapillary {
                        tension,
                        screen,
                        colour: &capillary.colour,
                        contact: &capillary.contact,
                        curvature: &capillary.curvature,
                        smoothing,
                        own_weight: kernel.value(0.0) * self.model.mass,
                    }),
                )
            }
            None => (None, None),
        };
        let surface = pair_capillary.is_some();
        let smoothing = pair_capillary.as_ref().map(|c| c.smoothing);
        let pairs = PairSums {
            kernel,
            model: &self.model,
            grid: &self.grid,
            records,
            sums,
            capillary: pair_capillary,
        };
        let own = OwnTerms {
            kernel,
            model: &self.model,
            screen: &self.screen,
            grid: &self.grid,
            records,
            sums,
            roles,
            out: out.map(|rates| SharedOut(rates.as_mut_ptr())),
            capillary: own_capillary,
        };
        let lists = &self.lists;
        let wraps = self.grid.wraps_last_axis();
        // The surface force's instance carries the laminar and diffusion terms too, with zero
        // coefficients where the case leaves them out (adding exactly nothing).
        let extras = surface || self.model.kinematic_viscosity > 0.0 || self.model.delta.is_some();
        let periodic = self.grid.is_periodic();
        let linear = self.model.beta == 0.0;
        let order = self.grid.cell_order();
        let (reference, limit) = (lists.reference(), lists.drift_limit_squared());
        let eos = &self.model.eos;
        let watch = &self.watch;
        // SAFETY (prepare, pairs): the schedule gives each task slots that no other task of its
        // colour touches, and in the first colour, the slots of the two slabs whose records
        // its pairs read (`NeighbourLists::in_two_colours_prepared`).
        let (bounds, found) = lists.in_two_colours_prepared(
            wraps,
            |slots| unsafe {
                if let Some(state) = fill {
                    let records = records.slots_mut(slots.clone());
                    let (order, reference) = (&order[slots.clone()], &reference[slots.clone()]);
                    if fill_run(records, order, reference, limit, eos, state) {
                        watch.store(farthest(order, reference, state), Ordering::Relaxed);
                        return false;
                    }
                }
                sums.clear(slots.clone());
                if let Some(smoothing) = smoothing {
                    smoothing.clear(slots);
                }
                true
            },
            // Only the instances without the extras know beta to be zero: the cases with
            // the extras are the rarer and costlier, and keep the test in their loop.
            |s| match (periodic, extras, surface, linear) {
                (false, false, _, true) => pairs.slab::<false, false, false, true>(lists, s),
                (false, false, _, false) => pairs.slab::<false, false, false, false>(lists, s),
                (false, true, false, _) => pairs.slab::<false, true, false, false>(lists, s),
                (true, false, _, true) => pairs.slab::<true, false, false, true>(lists, s),
                (true, false, _, false) => pairs.slab::<true, false, false, false>(lists, s),
                (true, true, false, _) => pairs.slab::<true, true, false, false>(lists, s),
                (false, true, true, _) => pairs.slab::<false, true, true, false>(lists, s),
                (true, true, true, _) => pairs.slab::<true, true, true, false>(lists, s),
            },
            |slots| own.finish(slots, seen),
            || (own.none(), seen.none()),
            |(a, x), (b, y)| (a.max(b), W::merge(x, y)),
        )?;
        let bounds = RateBounds {
            speed: bounds.speed.sqrt(),
            sound_speed: bounds.sound_speed,
            acceleration: bounds.acceleration.sqrt(),
        };
        Some((bounds, found))
    }
}

/// Of the particles `order` (by slot, with their positions `reference` when the lists were
/// built), the one that has moved farthest since at `state` (the first of equals).
fn farthest<const D: usize, S: StateSource<D>>(
    order: &[u32],
    reference: &[Vector<D>],
    state: &S,
) -> usize {
    let mut best = (f64::NEG_INFINITY, usize::MAX);
    for (&i, reference) in order.iter().zip(reference) {
        let drift = (state.state(i as usize).0 - *reference).norm_squared();
        if drift > best.0 {
            best = (drift, i as usize);
        }
    }
    best.1
}
