//! Adaptive Runge-Kutta-Fehlberg 4(5) (Fehlberg 1969), the seed paper's integrator.
//!
//! Six rate evaluations give a fourth-order step and an embedded fifth-order one; their
//! difference estimates the local error. The error of a step is the largest over particles of
//! max(|dx| / h, |dv| / c0, |drho| / rho0), each the difference of the two solutions, so that
//! `tolerance` is one number without units for positions, velocities and densities. A step
//! whose error exceeds the tolerance is retried shorter (its first stage is reused); an accepted
//! one keeps the fourth-order solution, as Fehlberg's scheme does, and proposes the next step
//! from the error, never longer than the Courant condition allows.
//!
//! Only the stages' rates are stored: a stage's state is made where its evaluation reads it,
//! and a stage's velocity (the derivative of its position) is itself a sum of the earlier
//! stages' accelerations, so the tableau's weights on velocities become weights on those.

use rayon::prelude::*;
use wide::f64x4;

use super::{shortest_step, stable_time_step, state_of, Divergence, StepOutcome};
use crate::fluid_rates::{RateEvaluator, RatesSeen, StateSource};
use crate::lanes;
use crate::particles::{Particles, Role};
use crate::vector::Vector;

/// Rate evaluations of an accepted step (a rejected try adds five: its first stage is reused).
pub const EVALUATIONS_PER_STEP: u64 = 6;

/// Fehlberg's tableau: stage s = 1..5 is built from stages 0..s with these weights.
const A: [[f64; 5]; 6] = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 4.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 32.0, 9.0 / 32.0, 0.0, 0.0, 0.0],
    [1932.0 / 2197.0, -7200.0 / 2197.0, 7296.0 / 2197.0, 0.0, 0.0],
    [439.0 / 216.0, -8.0, 3680.0 / 513.0, -845.0 / 4104.0, 0.0],
    [
        -8.0 / 27.0,
        2.0,
        -3544.0 / 2565.0,
        1859.0 / 4104.0,
        -11.0 / 40.0,
    ],
];
/// The fourth-order solution's weights.
const B4: [f64; 6] = [
    25.0 / 216.0,
    0.0,
    1408.0 / 2565.0,
    2197.0 / 4104.0,
    -1.0 / 5.0,
    0.0,
];
/// Fifth order minus fourth order: the error estimate's weights.
const E: [f64; 6] = [
    16.0 / 135.0 - 25.0 / 216.0,
    0.0,
    6656.0 / 12825.0 - 1408.0 / 2565.0,
    28561.0 / 56430.0 - 2197.0 / 4104.0,
    -9.0 / 50.0 + 1.0 / 5.0,
    2.0 / 55.0,
];

/// What a weighted sum of the stages' velocities comes to: stage k's velocity is
/// v_n + dt sum_l A[k][l] a_l, so sum_k w_k v_k = (sum_k w_k) v_n + dt sum_l (w A)_l a_l, and the
/// velocities need not be stored. Returns (sum_k w_k, w A).
const fn through_velocities(weights: &[f64; 6]) -> (f64, [f64; 6]) {
    let mut total = 0.0;
    let mut product = [0.0; 6];
    let mut k = 0;
    while k < 6 {
        total += weights[k];
        let mut l = 0;
        while l < 5 {
            product[l] += weights[k] * A[k][l];
            l += 1;
        }
        k += 1;
    }
    (total, product)
}

/// Stage s's row of A, as six weights.
const fn row(s: usize) -> [f64; 6] {
    let mut weights = [0.0; 6];
    let mut l = 0;
    while l < 5 {
        weights[l] = A[s][l];
        l += 1;
    }
    weights
}

/// The rows of A, as six weights each.
const A_ROWS: [[f64; 6]; 6] = [row(0), row(1), row(2), row(3), row(4), row(5)];

/// `through_velocities` for every row of A.
const ROWS: [(f64, [f64; 6]); 6] = [
    through_velocities(&row(0)),
    through_velocities(&row(1)),
    through_velocities(&row(2)),
    through_velocities(&row(3)),
    through_velocities(&row(4)),
    through_velocities(&row(5)),
];
const B4_THROUGH: (f64, [f64; 6]) = through_velocities(&B4);
const E_THROUGH: (f64, [f64; 6]) = through_velocities(&E);

/// A stage's rates (the derivative of its velocity is its acceleration, that of its density
/// its density rate; its velocity follows from the earlier stages' rates): by particle, one
/// block each, dv/dt then drho/dt (`lanes::sum_block`), so that `combine` weighs both in one
/// four-lane product and reads one array per stage.
#[derive(Default)]
struct Stage {
    rates: Vec<f64x4>,
}

pub struct Rkf45<const D: usize> {
    pub tolerance: f64,
    /// The step the error controller proposes next, s.
    proposal: Option<f64>,
    /// Stage 0's rates (at the step's start) and stages 1..5's.
    stages: [Stage; 6],
}

/// Checks that every stage's rates hold `n` particles, so that `combine` may read any particle
/// below `n` without a check per read: a stage's state reads up to five stages' rates per
/// particle in every evaluation's record fill, and a bounds check on each read showed in its
/// profile.
fn check_lengths(stages: &[Stage], n: usize) {
    assert!(
        stages.iter().all(|s| s.rates.len() == n),
        "a stage's rates are not of the {n} particles"
    );
}

/// The changes over dt of position, velocity and density that `weights` make of the first
/// `count` stages' rates (`through` is `through_velocities(weights)`), for particle i with
/// velocity `v` at the step's start.
///
/// # Safety
/// There are `count` stages or more, and the first `count` hold particle i (`check_lengths`
/// for more than i particles).
#[inline(always)]
unsafe fn combine<const D: usize>(
    v: Vector<D>,
    stages: &[Stage],
    i: usize,
    weights: &[f64; 6],
    through: &(f64, [f64; 6]),
    count: usize,
    dt: f64,
) -> (Vector<D>, Vector<D>, f64) {
    debug_assert!(stages.len() >= count);
    // SAFETY: the caller's promise (no bounds check on the stages either: one a stage and a
    // particle showed in the record fill's profile).
    let rates = |k: usize| unsafe { *stages.get_unchecked(k).rates.get_unchecked(i) };
    let factors = |k: usize| (f64x4::splat(weights[k]), f64x4::splat(through.1[k]));
    weigh(v, rates, weights, through, factors, count, dt)
}

/// `combine`, with stage k's rates of the particle `rates(k)` (k below `count`), and
/// `factors(k)` the splats of `weights[k]` and `through.1[k]`.
#[inline(always)]
fn weigh<const D: usize>(
    v: Vector<D>,
    rates: impl Fn(usize) -> f64x4,
    weights: &[f64; 6],
    through: &(f64, [f64; 6]),
    factors: impl Fn(usize) -> (f64x4, f64x4),
    count: usize,
    dt: f64,
) -> (Vector<D>, Vector<D>, f64) {
    // Lane by lane the products and sums of a vector and a scalar, in the same order (a
    // four-lane multiply and add round each lane as the scalar ones do; nothing is fused):
    // `weighted` holds sum_k w_k [a_k, drho_k], `through_sum` sum_k u_k a_k in its first D
    // lanes (its density lane is not read).
    let mut weighted = f64x4::ZERO;
    let mut through_sum = f64x4::ZERO;
    for (k, (&w, &u)) in weights.iter().zip(&through.1).enumerate().take(count) {
        if w != 0.0 || u != 0.0 {
            let (rates, (w, u)) = (rates(k), factors(k));
            weighted += rates * w;
            through_sum += rates * u;
        }
    }
    let (dv, drho) = lanes::split_sums::<D>(weighted);
    let (dv_through, _) = lanes::split_sums::<D>(through_sum);
    (v * through.0 + dv_through * dt, dv, drho)
}

/// The largest differences of the two solutions over the fluid: |dx|^2, |dv|^2 and |drho|
/// (each over dt), the error estimate's parts.
#[derive(Clone, Copy, Default)]
struct Differences {
    position: f64,
    velocity: f64,
    density: f64,
}

impl Differences {
    /// Each the larger of the two; `f64::max` passes a NaN over, as the estimate did particle
    /// by particle.
    fn max(self, other: Self) -> Self {
        Self {
            position: self.position.max(other.position),
            velocity: self.velocity.max(other.velocity),
            density: self.density.max(other.density),
        }
    }
}

/// The error estimate, taken in the last stage's finish: once a particle's sixth rates are
/// made, all six are known, and its differences are taken there (the same products and sums,
/// in the same order, as `combine` over the stored stages), with that stage's rates still in
/// registers. No pass of its own over the particles and the six stages' arrays, nor its join.
/// `f64::max` is exact and passes a NaN over wherever it falls, so the tasks' split changes
/// nothing.
struct ErrorEstimate<'a, const D: usize> {
    /// The velocities at the step's start.
    velocity: &'a [Vector<D>],
    /// Stages 0..5's rates.
    stages: &'a [Stage],
    dt: f64,
    /// The splats of `E` and `E_THROUGH`'s weights, read from here: the finish's loop has no
    /// registers to spare for them, and a product with a value in memory is one instruction
    /// where a constant splat is a broadcast and a product.
    factors: [(f64x4, f64x4); 6],
}

impl<'a, const D: usize> ErrorEstimate<'a, D> {
    /// Checks once that the velocities and stages 0..5's rates are of one length, so that a
    /// particle's differences cost one bounds check.
    fn new(velocity: &'a [Vector<D>], stages: &'a [Stage], dt: f64) -> Self {
        assert_eq!(
            stages.len(),
            5,
            "the estimate takes the sixth stage as it is made"
        );
        check_lengths(stages, velocity.len());
        Self {
            velocity,
            stages,
            dt,
            factors: std::array::from_fn(|k| (f64x4::splat(E[k]), f64x4::splat(E_THROUGH.1[k]))),
        }
    }
}

impl<const D: usize> RatesSeen for ErrorEstimate<'_, D> {
    type Found = Differences;

    fn none(&self) -> Differences {
        Differences::default()
    }

    #[inline(always)]
    fn see(&self, i: usize, last: f64x4, found: Differences) -> Differences {
        assert!(
            i < self.velocity.len(),
            "particle {i} of {}",
            self.velocity.len()
        );
        // SAFETY: i is below the length of the velocities and of every stage read (`new`).
        let (v, stages) = (unsafe { *self.velocity.get_unchecked(i) }, self.stages);
        let rates = |k: usize| {
            if k == 5 {
                last
            } else {
                // SAFETY: as above (k < 5).
                unsafe { *stages.get_unchecked(k).rates.get_unchecked(i) }
            }
        };
        let factors = |k: usize| self.factors[k];
        let (dx, dv, drho) = weigh(v, rates, &E, &E_THROUGH, factors, 6, self.dt);
        found.max(Differences {
            position: dx.norm_squared(),
            velocity: dv.norm_squared(),
            density: drho.abs(),
        })
    }

    fn merge(a: Differences, b: Differences) -> Differences {
        a.max(b)
    }
}

/// The state of stage `S`, made where the evaluation reads it. The stage is a constant, so that
/// each stage's instance has its row of the tableau folded in: no loop over the earlier stages,
/// no test of a zero weight per particle (the same products and sums, in the same order).
struct StageState<'a, const D: usize, const S: usize> {
    particles: &'a Particles<D>,
    stages: &'a [Stage],
    dt: f64,
}

impl<'a, const D: usize, const S: usize> StageState<'a, D, S> {
    /// Checks once that the particles' arrays and the stages' rates are all of one length, so
    /// that a particle's state costs one bounds check, not one per array.
    fn new(particles: &'a Particles<D>, stages: &'a [Stage], dt: f64) -> Self {
        let n = particles.len();
        assert!(
            particles.velocity.len() == n
                && particles.density.len() == n
                && particles.role.len() == n,
            "the particles' arrays differ in length"
        );
        assert!(stages.len() >= S, "stage {S} needs the {S} before it");
        check_lengths(&stages[..S], n);
        Self {
            particles,
            stages,
            dt,
        }
    }
}

impl<const D: usize, const S: usize> StateSource<D> for StageState<'_, D, S> {
    fn len(&self) -> usize {
        self.particles.len()
    }

    fn roles(&self) -> &[Role] {
        &self.particles.role
    }

    #[inline(always)]
    fn state(&self, i: usize) -> (Vector<D>, Vector<D>, f64) {
        let p = self.particles;
        assert!(i < p.len(), "particle {i} of {}", p.len());
        // SAFETY: i is below the particle count, the length of every array read here (`new`).
        unsafe {
            let (x, v, rho) = (
                *p.position.get_unchecked(i),
                *p.velocity.get_unchecked(i),
                *p.density.get_unchecked(i),
            );
            let (dx, dv, drho) = combine(v, self.stages, i, &A_ROWS[S], &ROWS[S], S, self.dt);
            (x + dx * self.dt, v + dv * self.dt, rho + drho * self.dt)
        }
    }
}

/// Stage `S`'s rates at its state, into `stage`.
fn evaluate_stage<const D: usize, const S: usize>(
    evaluator: &mut RateEvaluator<D>,
    particles: &Particles<D>,
    stages: &[Stage],
    dt: f64,
    stage: &mut Stage,
) {
    evaluator.evaluate_into_blocks(
        &StageState::<D, S>::new(particles, stages, dt),
        &mut stage.rates,
    );
}

impl<const D: usize> Rkf45<D> {
    pub fn new(tolerance: f64) -> Self {
        Self {
            tolerance,
            proposal: None,
            stages: Default::default(),
        }
    }

    pub fn step(
        &mut self,
        particles: &mut Particles<D>,
        evaluator: &mut RateEvaluator<D>,
        cfl: f64,
        max_dt: f64,
    ) -> Result<StepOutcome, Divergence> {
        let n = particles.len();
        let (first, _) = self.stages.split_at_mut(1);
        let bounds = evaluator.evaluate_into_blocks(&state_of(particles), &mut first[0].rates);
        let mut evaluations = 1;
        let stable = stable_time_step(&bounds, &evaluator.model, cfl);
        let mut dt = self.proposal.unwrap_or(stable).min(stable).min(max_dt);
        let h = evaluator.model.smoothing_length;
        let c0 = evaluator.model.eos.sound_speed;
        let rho0 = evaluator.model.eos.rest_density;
        let collapse = shortest_step(&evaluator.model);
        let mut rejected = 0;
        loop {
            for s in 1..5 {
                let (done, rest) = self.stages.split_at_mut(s);
                let stage = &mut rest[0];
                let evaluate = [
                    evaluate_stage::<D, 1>,
                    evaluate_stage::<D, 2>,
                    evaluate_stage::<D, 3>,
                    evaluate_stage::<D, 4>,
                ][s - 1];
                evaluate(evaluator, particles, done, dt, stage);
                evaluations += 1;
            }
            let (done, last) = self.stages.split_at_mut(5);
            let (_, largest) = evaluator.evaluate_into_blocks_seen(
                &StageState::<D, 5>::new(particles, done, dt),
                &mut last[0].rates,
                &ErrorEstimate::new(&particles.velocity, done, dt),
            );
            evaluations += 1;
            // The largest of |dx| dt / h over the particles is the root of the largest |dx|^2,
            // times dt, over h, to the bit: a root, a product and a quotient by positive
            // numbers are each correctly rounded, so monotonic, and a monotonic function of
            // the largest is the largest of the function (so for |dv| and |drho|). Two roots
            // and three divisions a step, not a particle.
            let error = (largest.position.sqrt() * dt / h)
                .max(largest.velocity.sqrt() * dt / c0)
                .max(largest.density * dt / rho0);
            if error.is_finite() && error <= self.tolerance {
                let stages = &self.stages;
                check_lengths(stages, n);
                // In tasks of 512 particles, each a plain loop (a parallel iterator item by
                // item costs more per particle than the update's arithmetic).
                const CHUNK: usize = 512;
                let confinement = evaluator.confinement();
                let Particles {
                    position,
                    velocity,
                    density,
                    role,
                    ..
                } = particles;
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
                            // SAFETY: as above (first + o < n: one entry of each particle
                            // array).
                            let (dx, dv, drho) =
                                unsafe { combine(*v, stages, first + o, &B4, &B4_THROUGH, 6, dt) };
                            *x += dx * dt;
                            *v += dv * dt;
                            *rho += drho * dt;
                            if *role == Role::Fluid {
                                confinement.apply(x, v);
                            }
                        }
                    });
                let growth = if error > 0.0 {
                    (0.9 * (self.tolerance / error).powf(0.2)).clamp(0.2, 5.0)
                } else {
                    5.0
                };
                self.proposal = Some(dt * growth);
                return Ok(StepOutcome {
                    dt,
                    evaluations,
                    rejected,
                });
            }
            rejected += 1;
            let shrink = if error.is_finite() {
                (0.9 * (self.tolerance / error).powf(0.25)).clamp(0.1, 0.9)
            } else {
                0.1
            };
            dt *= shrink;
            if dt < collapse {
                return Err(Divergence(format!(
                    "diverged: the time step collapsed to {dt:.3e} s (error estimate {error:.3e} \
                     against the tolerance {:.1e})",
                    self.tolerance
                )));
            }
        }
    }
}
