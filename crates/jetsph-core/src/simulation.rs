//! A simulation in `D` dimensions: the particles, the equations, the integrator, the nozzles.
//!
//! One step is a short list of named stages:
//! 1. `refresh_neighbours`: when the neighbour lists no longer hold every pair, reorder the
//!    particle storage by neighbour cell, for memory locality, and rebuild them;
//! 2. `integrate`: advance the state by one (adaptive) time step;
//! 3. `survey`, one pass over the particles: release the nozzle particles past the exit (they
//!    become fluid), wrap periodic axes, and find fluid that left the domain, a state no
//!    longer sound (the step then stops with a reason), and particles that moved out of the
//!    neighbour lists' reach (for stage 1 of the next step);
//! 4. `remove_leaving`: remove the fluid that left the domain;
//! 5. `feed_nozzles`: add a layer where the newest has moved one spacing.

use rayon::prelude::*;

use crate::case::{lattice, BlockShape, Case, IntegratorKind, KernelKind};
use crate::continuum_surface_force::SurfaceTension;
use crate::equation_of_state::Tait;
use crate::fluid_rates::{FluidModel, RateEvaluator};
use crate::integrators::{
    divergence, is_sound, Divergence, Integrator, Rkf45, StepOutcome, Symplectic,
};
use crate::kernel::{CubicSpline, WendlandC2};
use crate::lennard_jones::{to_vector, wall_faces, LennardJones};
use crate::neighbours::CellGrid;
use crate::nozzle::Nozzle;
use crate::particles::{IdsExhausted, NozzleIndex, Particles, Role};
use crate::vector::Vector;

/// Running totals over a run.
#[derive(Clone, Copy, Debug, Default)]
pub struct Counters {
    pub steps: u64,
    pub rejected_steps: u64,
    pub force_evaluations: u64,
    /// Fluid particles times rate evaluations.
    pub fluid_particle_updates: u64,
    pub injected: u64,
    pub removed: u64,
}

pub struct Simulation<const D: usize> {
    pub particles: Particles<D>,
    pub evaluator: RateEvaluator<D>,
    integrator: Integrator<D>,
    pub nozzles: Vec<Nozzle<D>>,
    domain_min: Vector<D>,
    domain_max: Vector<D>,
    periodic: [bool; D],
    cfl: f64,
    /// Simulated time, s.
    pub time: f64,
    pub counters: Counters,
    /// The last step taken, s.
    pub last_dt: f64,
    next_id: u32,
    /// Scratch for outflow: which particles stay.
    keep: Vec<bool>,
    /// Whether the neighbour lists must be checked (and perhaps rebuilt) before the next step.
    lists_stale: bool,
}

impl<const D: usize> Simulation<D> {
    /// Builds the initial state of a validated case.
    pub fn from_case(case: &Case) -> Result<Self, String> {
        if case.dimensions != D {
            return Err(format!("a {}D case cannot run in {D}D", case.dimensions));
        }
        let dx = case.particle_spacing;
        let h = case.smoothing_length();
        let eos = Tait::new(
            case.fluid.density,
            case.fluid.sound_speed,
            case.fluid.eos_exponent,
        );
        let gravity = to_vector::<D>(&case.gravity);
        let faces = wall_faces::<D>(&case.walls);
        let surface_tension = (case.fluid.surface_tension > 0.0).then(|| {
            let angles: Vec<f64> = faces
                .iter()
                .map(|face| case.walls[face.wall].contact_angle_deg())
                .collect();
            let sigma = case.fluid.surface_tension;
            match case.kernel {
                KernelKind::CubicSpline => {
                    SurfaceTension::new(sigma, &angles, &CubicSpline::new(h, D), D, dx)
                }
                KernelKind::WendlandC2 => {
                    SurfaceTension::new(sigma, &angles, &WendlandC2::new(h, D), D, dx)
                }
            }
        });
        let model = FluidModel {
            mass: case.particle_mass(),
            smoothing_length: h,
            kernel: case.kernel,
            eos,
            alpha: case.artificial_viscosity.alpha,
            beta: case.artificial_viscosity.beta,
            eta_squared: (case.artificial_viscosity.eta * h).powi(2),
            kinematic_viscosity: case.fluid.kinematic_viscosity,
            delta: case.density_diffusion.as_ref().map(|d| d.delta),
            gravity,
            wall_model: LennardJones::new(&case.boundary, dx),
            faces,
            surface_tension,
        };
        let support = model.support_radius();
        if case.inlets.len() > NozzleIndex::COUNT {
            return Err(format!("at most {} inlets", NozzleIndex::COUNT));
        }
        let nozzles: Vec<Nozzle<D>> = case
            .inlets
            .iter()
            .enumerate()
            .map(|(k, inlet)| Nozzle::new(k, inlet, dx, support))
            .collect();
        let domain_min = to_vector::<D>(&case.domain.min);
        let domain_max = to_vector::<D>(&case.domain.max);
        let mut periodic = [false; D];
        for (k, p) in case.domain.periodic.iter().enumerate().take(D) {
            periodic[k] = *p;
        }
        // The grid covers the domain and, along open axes, the nozzles' buffers behind it.
        let (mut grid_min, mut grid_max) = (domain_min, domain_max);
        for (nozzle, inlet) in nozzles.iter().zip(&case.inlets) {
            let tail = nozzle.center - nozzle.direction * nozzle.buffer_length();
            for k in 0..D {
                if !periodic[k] {
                    grid_min[k] = grid_min[k].min(tail[k] - inlet.size);
                    grid_max[k] = grid_max[k].max(tail[k] + inlet.size);
                }
            }
        }
        let grid = CellGrid::new(
            grid_min,
            grid_max,
            RateEvaluator::search_radius(&model),
            periodic,
        )?;
        let integrator = match case.time.integrator {
            IntegratorKind::Rkf45 => Integrator::Rkf45(Rkf45::new(case.time.tolerance)),
            IntegratorKind::Symplectic => Integrator::Symplectic(Symplectic::new()),
        };
        let mut simulation = Self {
            particles: Particles::default(),
            evaluator: RateEvaluator::new(model, grid),
            integrator,
            nozzles,
            domain_min,
            domain_max,
            periodic,
            cfl: case.time.cfl,
            time: 0.0,
            counters: Counters::default(),
            last_dt: 0.0,
            next_id: 0,
            keep: Vec::new(),
            lists_stale: true,
        };
        simulation.place_fluid_blocks(case, eos, gravity)?;
        simulation
            .feed_nozzles()
            .map_err(|exhausted| exhausted.to_string())?;
        Ok(simulation)
    }

    /// Fills each fluid block with a lattice of spacing dx, cell-centred in a box so that the
    /// block holds exactly its volume; in a ball, the lattice nodes inside it, centred on it.
    /// The nodes are `case::lattice`'s, which the particle estimate counts.
    /// Under gravity the density is hydrostatic from the block's own top, rho = rho0 (1 + rho0
    /// g depth / B)^(1/gamma), so that a tank starts at rest.
    fn place_fluid_blocks(
        &mut self,
        case: &Case,
        eos: Tait,
        gravity: Vector<D>,
    ) -> Result<(), String> {
        let dx = case.particle_spacing;
        let up = (-gravity).normalized();
        for block in &case.fluid_blocks {
            let mut nodes: Vec<Vector<D>> = Vec::new();
            let center = match &block.shape {
                BlockShape::Box { min, max } => {
                    let counts_by_axis = lattice::box_counts(min, max, dx);
                    let (min, max) = (to_vector::<D>(min), to_vector::<D>(max));
                    let mut counts = [0usize; D];
                    counts.copy_from_slice(&counts_by_axis[..D]);
                    for_each_index(counts, |index| {
                        let mut x = min;
                        for k in 0..D {
                            x[k] = lattice::box_node(min[k], index[k], dx);
                        }
                        nodes.push(x);
                    });
                    (min + max) * 0.5
                }
                BlockShape::Ball { center, radius } => {
                    let center = to_vector::<D>(center);
                    let reach = lattice::ball_reach(*radius, dx);
                    let counts = [(2 * reach + 1) as usize; D];
                    for_each_index(counts, |index| {
                        let mut x = center;
                        let mut offset_squared = 0;
                        for k in 0..D {
                            let offset = index[k] as i64 - reach;
                            offset_squared += offset * offset;
                            x[k] += offset as f64 * dx;
                        }
                        if lattice::ball_contains(offset_squared, *radius, dx) {
                            nodes.push(x);
                        }
                    });
                    center
                }
            };
            let velocity = to_vector::<D>(&block.velocity);
            let gradient = block.velocity_gradient.as_ref();
            let top = up.map(|up| {
                nodes
                    .iter()
                    .map(|x| x.dot(up))
                    .fold(f64::NEG_INFINITY, f64::max)
                    + 0.5 * dx
            });
            for x in nodes {
                let mut v = velocity;
                if let Some(g) = gradient {
                    let r = x - center;
                    for (row, values) in g.iter().enumerate().take(D) {
                        for (col, value) in values.iter().enumerate().take(D) {
                            v[row] += value * r[col];
                        }
                    }
                }
                let density = match (up, top) {
                    (Some(up), Some(top)) => {
                        let depth = (top - x.dot(up)).max(0.0);
                        eos.density_for_pressure(eos.rest_density * gravity.norm() * depth)
                    }
                    _ => eos.rest_density,
                };
                self.particles
                    .push(x, v, density, Role::Fluid, self.next_id);
                self.next_id = self
                    .next_id
                    .checked_add(1)
                    .ok_or_else(|| IdsExhausted.to_string())?;
                self.counters.injected += 1;
            }
        }
        Ok(())
    }

    pub fn model(&self) -> &FluidModel<D> {
        &self.evaluator.model
    }

    pub fn fluid_count(&self) -> usize {
        self.particles.fluid_count()
    }

    /// One time step of at most `max_dt`.
    pub fn step(&mut self, max_dt: f64) -> Result<StepOutcome, Divergence> {
        if self.lists_stale {
            self.refresh_neighbours();
        }
        let outcome = self.integrate(max_dt)?;
        let survey = self.survey();
        if let Some(i) = survey.unsound {
            return Err(divergence(
                &self.particles,
                i,
                self.evaluator.model.eos.rest_density,
            ));
        }
        let removed = if survey.leaving {
            self.remove_leaving()
        } else {
            0
        };
        let fed = self
            .feed_nozzles()
            .map_err(|exhausted| Divergence(exhausted.to_string()))?;
        self.lists_stale = survey.drifted || removed > 0 || fed > 0;
        if removed > 0 || fed > 0 {
            self.evaluator.invalidate_lists();
        }
        Ok(outcome)
    }

    /// The lists with their skin serve several steps (a step moves a particle a few hundredths
    /// of h, the skin is a tenth) until a particle has moved half the skin or the particle set
    /// changes. Then the storage is sorted by cell, a gather of every array that keeps
    /// neighbours next to each other in memory and the lists nearly sequential, and the lists
    /// are rebuilt on the grid the sort made.
    ///
    /// The lists are stale here only when the last step's survey found a particle out of their
    /// reach (`DriftCheck`, the test of `RateEvaluator::lists_hold` on the same positions) or
    /// the particle set changed (the lists were invalidated), so they never hold and are not
    /// tested again: that would be one more pass over the particles for every rebuild. (Lists
    /// of no particles always hold, as before a nozzle opens; rebuilding them costs nothing.)
    fn refresh_neighbours(&mut self) {
        self.lists_stale = false;
        debug_assert!(
            self.particles.is_empty() || !self.evaluator.lists_hold(&self.particles.position)
        );
        self.evaluator.grid.rebuild(&self.particles.position);
        let scratch_bytes = self.particles.len() * Particles::<D>::SCRATCH_BYTES_PER_PARTICLE;
        let (order, scratch) = self.evaluator.cell_order_and_scratch(scratch_bytes);
        self.particles.permute(order, scratch);
        self.evaluator.grid.adopt_cell_order();
        self.evaluator.prepare(&self.particles.position);
    }

    fn integrate(&mut self, max_dt: f64) -> Result<StepOutcome, Divergence> {
        let fluid = self.particles.fluid_count() as u64;
        let outcome =
            self.integrator
                .step(&mut self.particles, &mut self.evaluator, self.cfl, max_dt)?;
        self.time += outcome.dt;
        self.last_dt = outcome.dt;
        self.counters.steps += 1;
        self.counters.rejected_steps += outcome.rejected;
        self.counters.force_evaluations += outcome.evaluations;
        self.counters.fluid_particle_updates += outcome.evaluations * fluid;
        for nozzle in &mut self.nozzles {
            nozzle.advance(outcome.dt);
        }
        Ok(outcome)
    }

    /// One parallel pass over the particles after a step: releases the nozzle particles past
    /// the exit (they become fluid; here, not in a serial pass of their own over every
    /// particle), wraps periodic axes, and finds whether any fluid left the domain, the first
    /// particle whose state is not sound, and whether any has moved out of the neighbour
    /// lists' reach.
    fn survey(&mut self) -> Survey {
        let nozzles = &self.nozzles[..];
        let (min, max, periodic) = (self.domain_min, self.domain_max, self.periodic);
        let rest_density = self.evaluator.model.eos.rest_density;
        let drift = self.evaluator.drift_check(self.particles.len());
        // The bounds of the leaving test, open along periodic axes. A position there is
        // wrapped into the domain first, unless it is not finite: it then fails the test, but
        // its state is not sound either, and the step stops there with that reason.
        let (mut low, mut high) = (min, max);
        for k in 0..D {
            if periodic[k] {
                (low[k], high[k]) = (f64::NEG_INFINITY, f64::INFINITY);
            }
        }
        let Particles {
            position,
            velocity,
            density,
            role,
            ..
        } = &mut self.particles;
        // In chunks, so that each is a plain loop with its findings in registers.
        const CHUNK: usize = 1024;
        position
            .par_chunks_mut(CHUNK)
            .zip(velocity.par_chunks(CHUNK))
            .zip(density.par_chunks(CHUNK))
            .zip(role.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(chunk, (((xs, vs), rhos), roles))| {
                let mut survey = Survey::default();
                let first = chunk * CHUNK;
                for (o, (((x, v), rho), role)) in
                    xs.iter_mut().zip(vs).zip(rhos).zip(roles).enumerate()
                {
                    if let Role::Nozzle(k) = *role {
                        if nozzles[k.get()].axial(*x) >= 0.0 {
                            *role = Role::Fluid;
                        }
                    }
                    if *role == Role::Fluid {
                        for k in 0..D {
                            if periodic[k] && (x[k] < min[k] || x[k] >= max[k]) {
                                x[k] = min[k] + (x[k] - min[k]).rem_euclid(max[k] - min[k]);
                            }
                        }
                        // Every axis tested, with no branch per test: fluid inside the
                        // domain is the rule.
                        let mut inside = true;
                        for k in 0..D {
                            inside &= (x[k] >= low[k]) & (x[k] <= high[k]);
                        }
                        survey.leaving |= !inside;
                    }
                    if survey.unsound.is_none() && !is_sound(*x, *v, *rho, rest_density) {
                        survey.unsound = Some(first + o);
                    }
                    survey.drifted |= drift.drifted(first + o, *x);
                }
                survey
            })
            .reduce(Survey::default, Survey::merge)
    }

    /// Removes the fluid that left the domain; returns how many went.
    fn remove_leaving(&mut self) -> usize {
        let (min, max, periodic) = (self.domain_min, self.domain_max, self.periodic);
        let particles = &self.particles;
        self.keep.clear();
        self.keep.extend((0..particles.len()).map(|i| {
            particles.role[i] != Role::Fluid
                || (0..D).all(|k| {
                    periodic[k]
                        || (particles.position[i][k] >= min[k]
                            && particles.position[i][k] <= max[k])
                })
        }));
        let keep = &self.keep;
        let removed = self.particles.retain(|i| keep[i]);
        self.counters.removed += removed as u64;
        removed
    }

    /// Adds a layer to each nozzle whose newest has moved one spacing; returns how many came.
    fn feed_nozzles(&mut self) -> Result<u64, IdsExhausted> {
        let rho0 = self.evaluator.model.eos.rest_density;
        let mut fed = 0;
        for nozzle in &mut self.nozzles {
            fed += nozzle.feed(&mut self.particles, self.time, rho0, &mut self.next_id)?;
        }
        self.counters.injected += fed;
        Ok(fed)
    }
}

/// What `Simulation::survey` found.
#[derive(Clone, Copy, Debug, Default)]
struct Survey {
    leaving: bool,
    /// The first particle whose state is not sound.
    unsound: Option<usize>,
    drifted: bool,
}

impl Survey {
    fn merge(self, other: Self) -> Self {
        Self {
            leaving: self.leaving || other.leaving,
            unsound: match (self.unsound, other.unsound) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
            drifted: self.drifted || other.drifted,
        }
    }
}

/// Calls `f` for every index in the box [0, counts) (axis 0 fastest).
fn for_each_index<const D: usize>(counts: [usize; D], mut f: impl FnMut([usize; D])) {
    if counts.contains(&0) {
        return;
    }
    let mut index = [0usize; D];
    loop {
        f(index);
        let mut axis = 0;
        loop {
            if axis == D {
                return;
            }
            index[axis] += 1;
            if index[axis] < counts[axis] {
                break;
            }
            index[axis] = 0;
            axis += 1;
        }
    }
}
