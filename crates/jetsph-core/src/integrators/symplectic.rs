//! The symplectic position-Verlet scheme of Leimkuhler, Reich & Skeel (1996) as Monaghan (2005,
//! section 10) writes it for SPH: second order, time reversible for the conservative forces,
//! and stable for the acoustic coupling of continuity density and velocity.
//!
//!   rates at (x_n, v_n, rho_n)                    -> a_n, D_n
//!   x' = x_n + dt/2 v_n,  v' = v_n + dt/2 a_n,  rho' = rho_n + dt/2 D_n
//!   rates at (x', v', rho')                       -> a', D'
//!   v_(n+1) = v_n + dt a',  x_(n+1) = x_n + dt (v_n + v_(n+1)) / 2,
//!   rho_(n+1) = rho_n (2 - e) / (2 + e),  e = -D' dt / rho'.
//!
//! A kick-drift-kick pair that kicks density together with velocity (both with the rates of one
//! state) is forward Euler for sound waves and grows without bound; this scheme is the one-step
//! symplectic form that keeps density with the positions. It evaluates the rates twice a step.

use rayon::prelude::*;

use super::{shortest_step, stable_time_step, state_of, Divergence, StepOutcome};
use crate::fluid_rates::RateEvaluator;
use crate::particles::{Particles, Role};

/// Rate evaluations of a step.
pub const EVALUATIONS_PER_STEP: u64 = 2;

/// The scheme keeps nothing of its own: the midpoint state is made where the evaluation reads
/// it, and its rates stay in the evaluator (`RateEvaluator::evaluate_kicked`).
#[derive(Default)]
pub struct Symplectic<const D: usize>;

impl<const D: usize> Symplectic<D> {
    pub fn new() -> Self {
        Self
    }

    pub fn step(
        &mut self,
        particles: &mut Particles<D>,
        evaluator: &mut RateEvaluator<D>,
        cfl: f64,
        max_dt: f64,
    ) -> Result<StepOutcome, Divergence> {
        let bounds = evaluator.evaluate(&state_of(particles));
        let stable = stable_time_step(&bounds, &evaluator.model, cfl);
        let model = &evaluator.model;
        if stable < shortest_step(model) {
            return Err(Divergence(format!(
                "diverged: the stable time step collapsed to {stable:.3e} s (accelerations of \
                 {:.3e} m/s^2)",
                model.smoothing_length / (stable / cfl).powi(2)
            )));
        }
        let dt = stable.min(max_dt);
        evaluator.evaluate_kicked(&state_of(particles), 0.5 * dt);
        let confinement = evaluator.confinement();
        let midpoint = evaluator.last_rates();
        let Particles {
            position,
            velocity,
            density,
            role,
            ..
        } = particles;
        // In tasks of 512 particles, each a plain loop (four arrays zipped item by item in
        // parallel cost more per particle than the update's arithmetic).
        const CHUNK: usize = 512;
        position
            .par_chunks_mut(CHUNK)
            .zip(velocity.par_chunks_mut(CHUNK))
            .zip(density.par_chunks_mut(CHUNK))
            .zip(role.par_chunks(CHUNK))
            .enumerate()
            .for_each(|(chunk, (((xs, vs), rhos), roles))| {
                let first = chunk * CHUNK;
                for (o, (((x, v), rho), role)) in
                    xs.iter_mut().zip(vs).zip(rhos).zip(roles).enumerate()
                {
                    let i = first + o;
                    let (half_acceleration, half_density_rate) = midpoint.of(i);
                    let v_start = *v;
                    *v = v_start + half_acceleration * dt;
                    *x += (v_start + *v) * (0.5 * dt);
                    let e = -half_density_rate / midpoint.density(i) * dt;
                    *rho *= (2.0 - e) / (2.0 + e);
                    if *role == Role::Fluid {
                        confinement.apply(x, v);
                    }
                }
            });
        Ok(StepOutcome {
            dt,
            evaluations: 2,
            rejected: 0,
        })
    }
}
