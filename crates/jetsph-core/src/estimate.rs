//! What a run will cost before it runs: its particles, its steps and its wall time.
//!
//! - **Particles** come from the functions the solver fills and feeds with: `case::lattice` for
//!   the fluid blocks (so a block thinner than a spacing counts its one row, as the fill makes
//!   it), `nozzle::particles_per_layer` and `nozzle::buffer_layers` for the inlets, one layer
//!   per spacing the jet travels. Fluid leaves through the domain's open sides after a residence
//!   time (below), which caps what the nozzles hold at once.
//! - **Steps** come from the solver's step rule (`integrators::step_rule`) at the fastest speed
//!   the case is expected to reach (`case::expected_max_speed`, by energy conservation) and the
//!   sound speed at the density that speed compresses the fluid to; the steps land on every
//!   sample and frame time, so each interval between them is stepped on its own. Each step costs the integrator's rate evaluations
//!   (`integrators::evaluations_per_step`: 6 for RKF45, 2 for the symplectic scheme).
//! - **Wall time** is evaluations times (a fixed cost per evaluation plus a cost per fluid
//!   particle), both measured on this machine by [`measure`]: a free block of fluid moving at
//!   Mach 0.1, so that its neighbour lists are rebuilt as often as a jet's, run for a few
//!   steps at two sizes, with the case's surface tension switched on or off (the surface force
//!   adds its colour and curvature passes to every evaluation). [`calibrated`] measures once per
//!   process for each [`Solver`] and thread count and keeps the result, so the estimate follows
//!   the solver as it gets faster, and the machine it runs on.
//!
//! The residence time of jet fluid is its ballistic stay in the domain: leaving the nozzle with
//! the upward speed V = U max(0, -direction . g / |g|), it falls back to the domain's floor, H
//! below the nozzle, after (V + sqrt(V^2 + 2 g H)) / g. Inside a box wall fluid never leaves;
//! without gravity it crosses the domain's diagonal twice.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::Instant;

use serde::Serialize;
use serde_json::json;

use crate::case::{expected_max_speed, lattice, Case, CaseLimits, IntegratorKind, Wall};
use crate::continuum_surface_force::capillary_time_step;
use crate::integrators::{evaluations_per_step, step_rule};
use crate::nozzle;
use crate::simulation::Simulation;

/// Fluid particles over a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParticleEstimate {
    /// Particles the fluid blocks are filled with at t = 0: exactly the fill's count.
    pub initial: u64,
    /// Particles the nozzles create over the whole run, their buffers included: the feed's
    /// count, one layer per spacing travelled.
    pub fed: u64,
    /// The most fluid particles held at once.
    pub peak: u64,
    /// The fluid count averaged over the simulated time: what each evaluation's work scales with.
    pub mean: f64,
}

/// The particles a case holds over its run; see [`ParticleEstimate`].
pub fn particles(case: &Case) -> ParticleEstimate {
    let initial = lattice::fluid_block_particles(case);
    let dx = case.particle_spacing;
    let end = case.time.end;
    let support = 2.0 * case.smoothing_length();
    let mut fed = 0u64;
    let mut peak = initial as f64;
    let mut mean = initial as f64;
    for inlet in &case.inlets {
        let per_layer = nozzle::particles_per_layer(case.dimensions, inlet.size, dx) as f64;
        let running = (end - inlet.start_time).max(0.0);
        let layers =
            nozzle::buffer_layers(support, dx) as f64 + (running * inlet.speed / dx).floor();
        fed = fed.saturating_add(saturate(per_layer * layers));
        // Held at time t after the start: flux * min(t, residence).
        let flux = per_layer * inlet.speed / dx;
        let stay = residence(case, inlet).min(running);
        peak += flux * stay;
        let integral = flux * stay * (running - 0.5 * stay);
        mean += integral / end;
    }
    ParticleEstimate {
        initial,
        fed,
        peak: saturate(peak),
        mean,
    }
}

/// How long jet fluid stays in the domain, s (see the module's text).
fn residence(case: &Case, inlet: &crate::case::Inlet) -> f64 {
    let (speed, from) = (inlet.speed, &inlet.center);
    if case.walls.iter().any(|w| matches!(w, Wall::Box { .. })) {
        return f64::INFINITY;
    }
    let g = norm(&case.gravity);
    if g > 0.0 {
        let down: Vec<f64> = case.gravity.iter().map(|x| x / g).collect();
        let deepest = case
            .domain
            .min
            .iter()
            .zip(&case.domain.max)
            .zip(&down)
            .map(|((lo, hi), d)| (lo * d).max(hi * d))
            .sum::<f64>();
        let drop = (deepest - dot(from, &down)).max(0.0);
        let rising = (-speed * dot(&inlet.direction, &down)).max(0.0);
        (rising + (rising * rising + 2.0 * g * drop).sqrt()) / g
    } else {
        let diagonal = norm(
            &case
                .domain
                .min
                .iter()
                .zip(&case.domain.max)
                .map(|(a, b)| b - a)
                .collect::<Vec<_>>(),
        );
        2.0 * diagonal / speed
    }
}

/// Steps to the end of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepEstimate {
    /// The fastest speed the case is expected to reach, m/s.
    pub max_speed: f64,
    /// The step the solver's rule gives at that speed, s.
    pub dt: f64,
    /// Accepted steps to `time.end`, those landing on sample and frame times included.
    pub steps: u64,
    pub evaluations_per_step: u64,
}

/// The steps a case takes; see [`StepEstimate`].
pub fn steps(case: &Case) -> StepEstimate {
    let c0 = case.fluid.sound_speed;
    let max_speed = expected_max_speed(case);
    // Flow at Mach M compresses the fluid by about M^2 (Monaghan 1994), and the Tait sound
    // speed grows with density as c0 (rho / rho0)^((gamma - 1) / 2).
    let mach = max_speed / c0;
    let sound = c0 * (1.0 + mach * mach).powf(0.5 * (case.fluid.eos_exponent - 1.0));
    let dt = step_rule(
        case.smoothing_length(),
        sound,
        max_speed,
        0.0,
        case.time.cfl,
        case.fluid.kinematic_viscosity,
        capillary_time_step(
            case.smoothing_length(),
            case.fluid.density,
            case.fluid.surface_tension,
        ),
    );
    let steps = saturate(steps_to_land(case, dt));
    StepEstimate {
        max_speed,
        dt,
        steps,
        evaluations_per_step: evaluations_per_step(case.time.integrator),
    }
}

/// Steps of at most `dt` that land on every sample and frame time: each interval between two
/// such times is stepped on its own. Frames at a whole number of sample intervals (the default,
/// 5) fall on sample times; otherwise each event adds about one step.
fn steps_to_land(case: &Case, dt: f64) -> f64 {
    let (end, sample, output) = (
        case.time.end,
        case.time.sample_interval,
        case.time.output_interval,
    );
    let ratio = output / sample;
    if (ratio - ratio.round()).abs() <= 1e-9 * ratio {
        (end / sample).ceil() * (sample / dt).ceil()
    } else {
        (end / dt).ceil() + (end / sample).floor() + (end / output).floor()
    }
}

/// The solver's speed on this machine for one dimension, integrator and thread count.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rate {
    /// What one rate evaluation costs whatever its particle count (waking threads,
    /// reductions, the step's own bookkeeping shared out), s.
    pub seconds_per_evaluation: f64,
    /// What each fluid particle adds to an evaluation, s, at `smoothing_ratio`.
    pub seconds_per_update: f64,
    /// h / dx of the measurement: a case's cost per particle scales with its neighbours,
    /// (h / dx)^dimensions.
    pub smoothing_ratio: f64,
    /// Wall time the measurement took, s.
    pub measured_in_seconds: f64,
}

/// What a run is expected to cost.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub dimensions: usize,
    pub particles: ParticleEstimate,
    pub steps: StepEstimate,
    /// Fluid particles times rate evaluations over the run (`Summary::fluid_particle_updates`).
    pub fluid_particle_updates: f64,
    pub threads: usize,
    pub rate: Rate,
    /// Expected wall time of the stepping, s.
    pub wall_seconds: f64,
}

impl Estimate {
    /// The refusal for a job whose estimate exceeds its wall-time limit, at `path` (the
    /// request's `max_wall_seconds`, or the server's own limit), saying what to change; `None`
    /// within the limit.
    pub fn over_limit(&self, limit_seconds: f64, path: &str) -> Option<crate::case::FieldError> {
        (self.wall_seconds > limit_seconds).then(|| crate::case::FieldError {
            path: path.to_string(),
            reason: format!(
                "the run is estimated at {:.0} s of stepping ({} particles at most, {} steps), \
                 above the limit of {limit_seconds:.0} s: use a coarser particle_spacing (cost \
                 grows as dx^-{}) or a shorter time.end",
                self.wall_seconds,
                self.particles.peak,
                self.steps.steps,
                self.dimensions + 1,
            ),
        })
    }
}

/// The estimate of `case` at `rate` (measured for its dimension and integrator).
pub fn estimate_with(case: &Case, rate: Rate, threads: usize) -> Estimate {
    let particles = particles(case);
    let steps = steps(case);
    let evaluations = steps.steps as f64 * steps.evaluations_per_step as f64;
    let updates = evaluations * particles.mean;
    let neighbours = (case.smoothing_ratio / rate.smoothing_ratio).powi(case.dimensions as i32);
    // No fluid is no per-particle cost, whatever the neighbour ratio (0 x inf would be NaN).
    let per_particle = if updates > 0.0 {
        updates * rate.seconds_per_update * neighbours
    } else {
        0.0
    };
    // A cost past f64 (a smoothing ratio of 1e200, say) is past every limit; JSON has no
    // infinity, and the API's schema asks for a number.
    let wall_seconds = (evaluations * rate.seconds_per_evaluation + per_particle).min(f64::MAX);
    Estimate {
        dimensions: case.dimensions,
        particles,
        steps,
        fluid_particle_updates: updates,
        threads,
        rate,
        wall_seconds,
    }
}

/// The estimate of `case` run on `threads` solver threads, at the rate [`calibrated`] for it.
pub fn estimate(case: &Case, threads: usize) -> Estimate {
    let rate = calibrated(Solver::of(case), threads);
    estimate_with(case, rate, threads)
}

/// What the cost of an evaluation depends on besides the particles and the machine: the
/// passes an evaluation runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Solver {
    pub dimensions: usize,
    pub integrator: IntegratorKind,
    /// Whether the continuum surface force runs (`fluid.surface_tension` above 0).
    pub surface_tension: bool,
}

impl Solver {
    pub fn of(case: &Case) -> Self {
        Solver {
            dimensions: case.dimensions,
            integrator: case.time.integrator,
            surface_tension: case.fluid.surface_tension > 0.0,
        }
    }
}

type Key = (Solver, usize);

static CALIBRATED: Mutex<Option<HashMap<Key, Rate>>> = Mutex::new(None);

/// [`measure`], once per process for each solver and thread count.
pub fn calibrated(solver: Solver, threads: usize) -> Rate {
    let key = (solver, threads.max(1));
    if let Some(rate) = CALIBRATED
        .lock()
        .ok()
        .and_then(|cache| cache.as_ref().and_then(|c| c.get(&key).copied()))
    {
        return rate;
    }
    let rate = measure(solver, threads);
    if let Ok(mut cache) = CALIBRATED.lock() {
        cache.get_or_insert_with(HashMap::new).insert(key, rate);
    }
    rate
}

/// Side of the calibration blocks, in particles: a small one (the fixed cost) and a large one
/// (the cost per particle). A few tenths of a second for both on a 2-core machine.
fn block_sides(dimensions: usize) -> (usize, usize) {
    if dimensions == 2 {
        (16, 80)
    } else {
        (6, 15)
    }
}

/// Measures the solver's rate on this machine: a free block of water moving at Mach 0.1 (so
/// that its neighbour lists are rebuilt as often as a jet's), stepped for at least 0.1 s at two
/// sizes; the fixed and per-particle costs of an evaluation are the line through the two.
pub fn measure(solver: Solver, threads: usize) -> Rate {
    let started = Instant::now();
    let (small, large) = block_sides(solver.dimensions);
    let (n_small, t_small) = seconds_per_evaluation(solver, threads, small);
    let (n_large, t_large) = seconds_per_evaluation(solver, threads, large);
    let per_update = ((t_large - t_small) / (n_large - n_small)).max(t_large / n_large * 0.5);
    let fixed = (t_small - per_update * n_small).max(0.0);
    Rate {
        seconds_per_evaluation: fixed,
        seconds_per_update: per_update,
        smoothing_ratio: CALIBRATION_SMOOTHING_RATIO,
        measured_in_seconds: started.elapsed().as_secs_f64(),
    }
}

const CALIBRATION_SMOOTHING_RATIO: f64 = 1.3;

/// Water's surface tension at 20 C, N/m, for the calibration with the surface force on: the
/// passes' cost does not depend on sigma, and at 1 cm spacing the capillary step (17 ms) is far
/// above the Courant step (0.16 ms), so the calibration steps as it does without it.
const CALIBRATION_SURFACE_TENSION: f64 = 0.0728;

/// The calibration case: a `side`^dimensions block of water at spacing 1 cm, moving at 2 m/s
/// with c0 = 20 m/s, no gravity and no walls.
fn calibration_case(solver: Solver, side: usize) -> Case {
    let Solver {
        dimensions,
        integrator,
        surface_tension,
    } = solver;
    let dx = 0.01;
    let extent = side as f64 * dx;
    let mut velocity = vec![0.0; dimensions];
    velocity[0] = 2.0;
    let mut domain_max = vec![extent + 0.1; dimensions];
    domain_max[0] += 0.3;
    let value = json!({
        "name": "calibration",
        "dimensions": dimensions,
        "fluid": {
            "density": 1000.0,
            "sound_speed": 20.0,
            "surface_tension": if surface_tension { CALIBRATION_SURFACE_TENSION } else { 0.0 },
        },
        "particle_spacing": dx,
        "smoothing_ratio": CALIBRATION_SMOOTHING_RATIO,
        "fluid_blocks": [{
            "type": "box", "min": vec![0.0; dimensions], "max": vec![extent; dimensions],
            "velocity": velocity,
        }],
        // Tight around the block and its travel (at most 400 steps of ~0.3 mm): the neighbour
        // grid's passes over its cells would otherwise be what is measured.
        "domain": { "min": vec![-0.1; dimensions], "max": domain_max },
        "time": {
            "end": 1.0,
            "integrator": match integrator {
                IntegratorKind::Rkf45 => "rkf45",
                IntegratorKind::Symplectic => "symplectic",
            },
        },
    });
    Case::from_value(&value, &CaseLimits::default()).expect("the calibration case is valid")
}

/// (fluid particles, wall seconds per rate evaluation) for one calibration block.
fn seconds_per_evaluation(solver: Solver, threads: usize, side: usize) -> (f64, f64) {
    let case = calibration_case(solver, side);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build();
    let run = || match solver.dimensions {
        2 => time_steps::<2>(&case),
        _ => time_steps::<3>(&case),
    };
    match pool {
        Ok(pool) => pool.install(run),
        Err(_) => run(),
    }
}

fn time_steps<const D: usize>(case: &Case) -> (f64, f64) {
    let Ok(mut sim) = Simulation::<D>::from_case(case) else {
        return (1.0, 0.0);
    };
    // The first steps build the lists and size the scratch memory: not what a run costs.
    for _ in 0..2 {
        if sim.step(f64::INFINITY).is_err() {
            return (1.0, 0.0);
        }
    }
    // The median step, not the mean: on a shared machine a few steps wait for a core, and a
    // short measurement's mean is decided by how many of those it happened to catch.
    let started = Instant::now();
    let mut per_evaluation: Vec<f64> = Vec::new();
    while per_evaluation.len() < 8
        || (started.elapsed().as_secs_f64() < 0.1 && per_evaluation.len() < 400)
    {
        let before = sim.counters.force_evaluations;
        let step_started = Instant::now();
        if sim.step(f64::INFINITY).is_err() {
            break;
        }
        let evaluations = (sim.counters.force_evaluations - before).max(1) as f64;
        per_evaluation.push(step_started.elapsed().as_secs_f64() / evaluations);
    }
    per_evaluation.sort_by(f64::total_cmp);
    let median = per_evaluation
        .get(per_evaluation.len() / 2)
        .copied()
        .unwrap_or(0.0);
    (sim.fluid_count() as f64, median)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn saturate(x: f64) -> u64 {
    if x.is_nan() || x >= u64::MAX as f64 {
        u64::MAX
    } else {
        x.round().max(0.0) as u64
    }
}
