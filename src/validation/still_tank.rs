//! The still tank: water 0.5 m deep at rest in a 1 m wide box; the pressure near the bed must
//! settle to rho g depth. The case is the shipped `examples/cases/still-tank.json` at the
//! suite's resolution.

use serde_json::{json, Value};

use super::{failed, run_outcome, Check, Outcome, Resolution};

const EXAMPLE: &str = include_str!("../../examples/cases/still-tank.json");

pub const DEPTH: f64 = 0.5;
/// The pressure gauge's height above the bed, m.
pub const GAUGE_HEIGHT: f64 = 0.05;
pub const END: f64 = 3.0;
/// The settled pressure is the mean from this time to the end, s. The start is not quite at
/// rest: the Lennard-Jones walls push only once a particle is closer than r0 = dx, so the
/// column first drops onto the bed and spreads into the side walls, which rings the tank's
/// symmetric sloshing mode (period 0.8 s at the centre, where the gauge is) at a few hundred
/// Pa, lightly damped by alpha = 0.1. Two and a half periods average it out to about 1%.
pub const SETTLED_FROM: f64 = 1.0;
pub const TOLERANCE: f64 = 0.03;

pub fn spacing(resolution: Resolution) -> f64 {
    resolution.pick(0.025, 0.02, 0.01)
}

pub fn reference() -> f64 {
    1000.0 * 9.81 * (DEPTH - GAUGE_HEIGHT)
}

pub fn case(resolution: Resolution) -> Value {
    let mut value: Value = serde_json::from_str(EXAMPLE).expect("the shipped example is JSON");
    value["particle_spacing"] = json!(spacing(resolution));
    value["time"]["end"] = json!(END);
    value["time"]["integrator"] = json!("symplectic");
    value
}

pub fn run(resolution: Resolution, threads: Option<usize>) -> Outcome {
    let value = case(resolution);
    let dx = spacing(resolution);
    let mut outcome = Outcome::new(
        "still-tank",
        "Still tank (hydrostatics)",
        format!(
            "examples/cases/still-tank.json: water {DEPTH} m deep in a box 1 m wide, dx = {dx} m \
             ({} x {} particles), c0 = 25 m/s, alpha = 0.1, Lennard-Jones walls, started with \
             the hydrostatic density, symplectic stepping to t = {END} s. A `pressure` gauge \
             {GAUGE_HEIGHT} m above the bed; its mean over t = {SETTLED_FROM} ... {END} s, 2.5 \
             periods of the sloshing that the start rings (the Lennard-Jones walls support the \
             fluid only once it has sunk into them).",
            (1.0 / dx).round(),
            (DEPTH / dx).round()
        ),
        format!(
            "Hydrostatics: p = rho g depth = {:.1} Pa at {} m below the surface. Tolerance {:.0}%: \
             what remains of the sloshing in the mean (about 1%), and the SPH pressure's offset \
             near the free surface and the Lennard-Jones bed, of order dx / depth.",
            reference(),
            DEPTH - GAUGE_HEIGHT,
            100.0 * TOLERANCE
        ),
        value.clone(),
        &["time_s", "p_bed_measured_pa", "p_bed_reference_pa"],
    );
    let samples = match run_outcome(&mut outcome, threads) {
        Ok(samples) => samples,
        Err(e) => return failed(outcome, e),
    };
    let reference = reference();
    let mut settled = Vec::new();
    for (time, values) in &samples {
        let p = values[0].unwrap_or(f64::NAN);
        outcome.series.push(vec![*time, p, reference]);
        if *time >= SETTLED_FROM - 1e-9 {
            settled.push(p);
        }
    }
    let mean = if settled.is_empty() {
        f64::NAN
    } else {
        settled.iter().sum::<f64>() / settled.len() as f64
    };
    outcome.checks.push(Check::relative(
        "still-tank",
        format!("bed pressure, mean over t = {SETTLED_FROM}..{END} s"),
        "Pa",
        reference,
        mean,
        TOLERANCE,
    ));
    outcome
}
