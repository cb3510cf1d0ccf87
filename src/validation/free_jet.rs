//! A plane jet falling under gravity, against mass conservation (Reichl et al. 1998): a jet of
//! width w0 leaving a nozzle at U0 straight down is, a height y below it, moving at the
//! free-fall speed sqrt(U0^2 + 2 g y), so it is w0 U0 / sqrt(U0^2 + 2 g y) wide, and the volume
//! flux through any level is Q = w0 U0.
//!
//! Q is read by `flow` gauges. The width is not a quantity the case format defines, so it is
//! measured here from the particles: the fluid's area in a band 10 dx tall around the level,
//! sum V_i / (band height) with V_i = m / rho_i, which unlike the span of particle centres
//! does not depend on how many particles the stretching jet has across. Both are averaged over
//! the steady part of the run, weighted by the time step: a lattice layer crosses a level every
//! dx / U0, so single samples flicker by a layer.

use jetsph_core::gauges::GaugeSet;
use jetsph_core::particles::Role;
use jetsph_core::simulation::Simulation;
use serde_json::{json, Value};

use super::{failed, parse, Check, Outcome, Resolution};

/// Nozzle width, m.
pub const W0: f64 = 0.01;
/// Nozzle speed, m/s.
pub const U0: f64 = 1.0;
pub const G: f64 = 9.81;
/// The outflow, m below the nozzle.
pub const BOTTOM: f64 = 0.12;
pub const END: f64 = 0.16;
/// The averages start here, s: the jet's head passed the outflow at 0.06 s.
pub const STEADY_FROM: f64 = 0.13;
/// The levels measured for the report, m below the nozzle.
pub const LEVELS: [f64; 10] = [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10];
/// The levels that are checked.
pub const CHECKED: [f64; 3] = [0.02, 0.05, 0.08];
pub const WIDTH_TOLERANCE: f64 = 0.03;
pub const FLOW_TOLERANCE: f64 = 0.03;

/// The width by mass conservation at `depth` below the nozzle.
pub fn width(depth: f64) -> f64 {
    W0 * U0 / (U0 * U0 + 2.0 * G * depth).sqrt()
}

/// Particles across the nozzle.
pub fn particles_across(resolution: Resolution) -> usize {
    resolution.pick(8, 10, 20)
}

pub fn case(resolution: Resolution) -> Value {
    let dx = W0 / particles_across(resolution) as f64;
    let gauges: Vec<Value> = LEVELS
        .iter()
        .map(|depth| {
            json!({ "name": format!("q_{depth:.2}"), "type": "flow", "center": [0.0, -depth],
                    "normal": [0.0, -1.0], "size": 0.05 })
        })
        .collect();
    json!({
        "name": "free-falling-jet",
        "description": "A plane jet 1 cm wide leaving a nozzle straight down at 1 m/s, falling \
            12 cm under gravity to an outflow.",
        "dimensions": 2,
        "fluid": { "density": 1000.0, "sound_speed": 20.0 },
        "gravity": [0.0, -G],
        "particle_spacing": dx,
        "inlets": [{ "center": [0.0, 0.0], "direction": [0.0, -1.0], "width": W0, "speed": U0 }],
        "domain": { "min": [-0.03, -BOTTOM], "max": [0.03, 0.01] },
        "time": { "end": END, "output_interval": END, "sample_interval": 0.001,
                  "integrator": "symplectic" },
        "gauges": gauges
    })
}

/// Time-weighted means over the steady part: (width, Q) at each level; and the most fluid
/// particles at once.
fn measure(
    case: &jetsph_core::Case,
    threads: Option<usize>,
) -> Result<(Vec<(f64, f64)>, usize), String> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(threads) = threads {
        builder = builder.num_threads(threads.max(1));
    }
    let pool = builder
        .build()
        .map_err(|e| format!("cannot start worker threads: {e}"))?;
    pool.install(|| {
        let mut sim = Simulation::<2>::from_case(case)?;
        let gauges = GaugeSet::new(case, &sim.model().faces, &sim.nozzles, sim.model().gravity)?;
        let dx = case.particle_spacing;
        let half_band = 5.0 * dx;
        let mut sums = vec![(0.0, 0.0); LEVELS.len()];
        let (mut weight, mut most) = (0.0, 0);
        while sim.time < END - 1e-12 {
            let before = sim.time;
            sim.step(END - sim.time)
                .map_err(|d| format!("at t = {before:.4} s: {}", d.0))?;
            most = most.max(sim.fluid_count());
            if sim.time <= STEADY_FROM {
                continue;
            }
            let dt = sim.time - before;
            let flows = gauges.sample(&sim.particles, sim.model());
            let mass = sim.model().mass;
            let p = &sim.particles;
            for (k, depth) in LEVELS.iter().enumerate() {
                let area: f64 = (0..p.len())
                    .filter(|&i| p.role[i] == Role::Fluid)
                    .filter(|&i| (p.position[i][1] + depth).abs() < half_band)
                    .map(|i| mass / p.density[i])
                    .sum();
                sums[k].0 += dt * area / (2.0 * half_band);
                sums[k].1 += dt * flows[k].unwrap_or(f64::NAN);
            }
            weight += dt;
        }
        if weight == 0.0 {
            return Err("the run never reached its steady part".into());
        }
        Ok((
            sums.iter().map(|(w, q)| (w / weight, q / weight)).collect(),
            most,
        ))
    })
}

pub fn run(resolution: Resolution, threads: Option<usize>) -> Outcome {
    let value = case(resolution);
    let across = particles_across(resolution);
    let mut outcome = Outcome::new(
        "free-jet",
        "Free jet falling under gravity (mass conservation)",
        format!(
            "A plane jet w0 = {W0} m wide leaves a nozzle at U0 = {U0} m/s straight down \
             ({across} particles across, dx = {} m, c0 = 20 m/s, alpha = 0.1, symplectic \
             stepping) and falls {BOTTOM} m to an outflow. Width and flux are averaged over \
             t = {STEADY_FROM} ... {END} s, after the head has left; the width from the fluid's \
             area m/rho in a band 10 dx tall, the flux from `flow` gauges.",
            W0 / across as f64
        ),
        format!(
            "Mass conservation at the free-fall speed (Reichl et al. 1998, Appl. Math. Modelling \
             22, 1006): width w0 U0 / sqrt(U0^2 + 2 g y), flux Q = w0 U0 = {:.3e} m^2/s at every \
             level. Tolerances {:.0}% (width) and {:.0}% (flux): the jet's edges are single \
             particles whose m/rho only approximates the area they cover, and a nozzle layer \
             crosses a level every dx/U0, which a finite average leaves as a flicker of under \
             a per cent.",
            W0 * U0,
            100.0 * WIDTH_TOLERANCE,
            100.0 * FLOW_TOLERANCE
        ),
        value.clone(),
        &[
            "depth_m",
            "width_measured_m",
            "width_reference_m",
            "flux_measured_m2_per_s",
            "flux_reference_m2_per_s",
        ],
    );
    let case = match parse(&value) {
        Ok(case) => case,
        Err(e) => return failed(outcome, e),
    };
    outcome.case = case.to_value();
    let (means, most) = match measure(&case, threads) {
        Ok(m) => m,
        Err(e) => return failed(outcome, e),
    };
    outcome.particles = most;
    for (depth, (w, q)) in LEVELS.iter().zip(&means) {
        outcome
            .series
            .push(vec![*depth, *w, width(*depth), *q, W0 * U0]);
    }
    for depth in CHECKED {
        let k = LEVELS.iter().position(|l| *l == depth).expect("a level");
        outcome.checks.push(Check::relative(
            "free-jet",
            format!("width {depth} m below the nozzle"),
            "m",
            width(depth),
            means[k].0,
            WIDTH_TOLERANCE,
        ));
    }
    for depth in CHECKED {
        let k = LEVELS.iter().position(|l| *l == depth).expect("a level");
        outcome.checks.push(Check::relative(
            "free-jet",
            format!("flux Q {depth} m below the nozzle"),
            "m^2/s",
            W0 * U0,
            means[k].1,
            FLOW_TOLERANCE,
        ));
    }
    outcome
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_width_follows_from_the_free_fall_speed() {
        assert_eq!(width(0.0), W0);
        // At 0.08 m the jet moves at sqrt(1 + 1.5696) m/s: 1.603 m/s, so it is 6.24 mm wide.
        assert!((width(0.08) - 0.006238).abs() < 1e-6);
        // The flux w v is the same at every depth.
        for depth in LEVELS {
            let v = (U0 * U0 + 2.0 * G * depth).sqrt();
            assert!((width(depth) * v - W0 * U0).abs() < 1e-15);
        }
    }
}
