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

use super::{evaluate_in_place, shortest_step, stable_time_step, Divergence, StepOutcome};
use crate::fluid_rates::{RateEvaluator, StateView};
use crate::lennard_jones::confine;
use crate::particles::{Particles, Role};
use crate::vector::Vector;

/// Rate evaluations of a step.
pub const EVALUATIONS_PER_STEP: u64 = 2;

#[derive(Default)]
pub struct Symplectic<const D: usize> {
    half_position: Vec<Vector<D>>,
    half_velocity: Vec<Vector<D>>,
    half_density: Vec<f64>,
    half_acceleration: Vec<Vector<D>>,
    half_density_rate: Vec<f64>,
}

impl<const D: usize> Symplectic<D> {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn step(
        &mut self,
        particles: &mut Particles<D>,
        evaluator: &mut RateEvaluator<D>,
        cfl: f64,
        max_dt: f64,
    ) -> Result<StepOutcome, Divergence> {
        evaluate_in_place(particles, evaluator);
        let stable = stable_time_step(particles, &evaluator.model, cfl);
        let model = &evaluator.model;
        if stable < shortest_step(model) {
            return Err(Divergence(format!(
                "diverged: the stable time step collapsed to {stable:.3e} s (accelerations of \
                 {:.3e} m/s^2)",
                model.smoothing_length / (stable / cfl).powi(2)
            )));
        }
        let dt = stable.min(max_dt);
        let n = particles.len();
        self.half_position.resize(n, Vector::zero());
        self.half_velocity.resize(n, Vector::zero());
        self.half_density.resize(n, 0.0);
        let p = &*particles;
        self.half_position
            .par_iter_mut()
            .zip(self.half_velocity.par_iter_mut())
            .zip(self.half_density.par_iter_mut())
            .enumerate()
            .with_min_len(2048)
            .for_each(|(i, ((x, v), rho))| {
                *x = p.position[i] + p.velocity[i] * (0.5 * dt);
                *v = p.velocity[i] + p.acceleration[i] * (0.5 * dt);
                *rho = p.density[i] + p.density_rate[i] * (0.5 * dt);
            });
        evaluator.evaluate(
            StateView {
                position: &self.half_position,
                velocity: &self.half_velocity,
                density: &self.half_density,
                role: &particles.role,
            },
            &mut self.half_acceleration,
            &mut self.half_density_rate,
        );
        let faces = &evaluator.model.faces;
        let (half_acceleration, half_density_rate, half_density) = (
            &self.half_acceleration,
            &self.half_density_rate,
            &self.half_density,
        );
        let Particles {
            position,
            velocity,
            density,
            role,
            ..
        } = particles;
        position
            .par_iter_mut()
            .zip(velocity.par_iter_mut())
            .zip(density.par_iter_mut())
            .zip(role.par_iter())
            .enumerate()
            .with_min_len(2048)
            .for_each(|(i, (((x, v), rho), role))| {
                let v_start = *v;
                *v = v_start + half_acceleration[i] * dt;
                *x += (v_start + *v) * (0.5 * dt);
                let e = -half_density_rate[i] / half_density[i] * dt;
                *rho *= (2.0 - e) / (2.0 + e);
                if *role == Role::Fluid {
                    confine(faces, x, v);
                }
            });
        Ok(StepOutcome {
            dt,
            evaluations: 2,
            rejected: 0,
        })
    }
}
