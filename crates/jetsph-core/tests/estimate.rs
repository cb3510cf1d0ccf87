//! The estimate against the solver: particle counts exactly (the fill and the feed are counted
//! by the functions that make them), steps to a few per cent (the solver's own step rule), and
//! the wall time within a factor (tests/estimate_time.rs, alone in its binary).

use std::fs;
use std::path::Path;

use jetsph_core::estimate::{estimate_with, particles, steps, Rate};
use jetsph_core::run::NoObserver;
use jetsph_core::simulation::Simulation;
use jetsph_core::{run_case, Case, CaseLimits, RunOptions};
use serde_json::{json, Value};

fn example(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/cases")
        .join(name);
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

fn case(value: &Value) -> Case {
    Case::from_value(value, &CaseLimits::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn filled(case: &Case) -> usize {
    match case.dimensions {
        2 => Simulation::<2>::from_case(case).unwrap().fluid_count(),
        _ => Simulation::<3>::from_case(case).unwrap().fluid_count(),
    }
}

/// A tank case with the given fluid blocks (2D or 3D, no inlets).
fn tank(dimensions: usize, blocks: Value, dx: f64) -> Case {
    let mut gravity = vec![0.0; dimensions];
    gravity[dimensions - 1] = -9.81;
    case(&json!({
        "name": "blocks",
        "dimensions": dimensions,
        "fluid": { "density": 1000.0, "sound_speed": 30.0 },
        "gravity": gravity,
        "particle_spacing": dx,
        "fluid_blocks": blocks,
        "domain": { "min": vec![-0.1; dimensions], "max": vec![1.1; dimensions] },
        "time": { "end": 0.1 },
    }))
}

#[test]
fn the_estimate_counts_what_the_fill_places() {
    let cases = [
        case(&example("still-tank.json")),
        case(&example("dam-break-ko.json")),
        case(&example("bench-dambreak-2d.json")),
        // A block 0.4 spacings thick: estimated 0 before, filled with one row (issue 10).
        tank(
            2,
            json!([{ "type": "box", "min": [0.0, 0.0], "max": [0.5, 0.0004] }]),
            0.001,
        ),
        tank(
            3,
            json!([{ "type": "box", "min": [0.0, 0.0, 0.0], "max": [0.1, 0.1, 0.004] }]),
            0.01,
        ),
        // Balls whose radius is not a whole number of spacings, and one that is.
        tank(
            2,
            json!([{ "type": "ball", "center": [0.5, 0.5], "radius": 0.123 }]),
            0.01,
        ),
        tank(
            2,
            json!([{ "type": "ball", "center": [0.5, 0.5], "radius": 0.05 }]),
            0.01,
        ),
        tank(
            3,
            json!([{ "type": "ball", "center": [0.5, 0.5, 0.5], "radius": 0.0733 }]),
            0.01,
        ),
        tank(
            3,
            json!([
                { "type": "ball", "center": [0.3, 0.3, 0.3], "radius": 0.05 },
                { "type": "box", "min": [0.5, 0.5, 0.0], "max": [0.8, 0.61, 0.35] }
            ]),
            0.01,
        ),
    ];
    for case in &cases {
        let estimate = particles(case);
        assert_eq!(estimate.initial, filled(case) as u64, "{}", case.name);
        assert_eq!(estimate.peak, estimate.initial, "{}: no inlets", case.name);
    }
    assert_eq!(particles(&cases[3]).initial, 500);
}

/// The smoke jet cut to `end` seconds.
fn short_smoke(end: f64) -> Case {
    let mut value = example("smoke-jet-2d.json");
    value["time"]["end"] = json!(end);
    value["time"]["output_interval"] = json!(end / 2.0);
    case(&value)
}

fn run(case: &Case) -> jetsph_core::Summary {
    let options = RunOptions {
        threads: Some(2),
        out_dir: None,
        ..Default::default()
    };
    run_case(case, &options, &mut NoObserver).unwrap()
}

#[test]
fn the_estimate_counts_what_the_nozzles_feed_and_the_steps_they_take() {
    // 0.031 s at 2 m/s is 24.8 spacings of 2.5 mm: 24 layers after the 3 of the buffer.
    let case = short_smoke(0.031);
    let summary = run(&case);
    let estimate = particles(&case);
    assert_eq!(estimate.fed, summary.particles_injected);
    assert_eq!(estimate.fed, 4 * (3 + 24));
    // No fluid leaves this early: what was fed (less the buffer still in the nozzle) is held.
    assert_eq!(summary.particles_removed, 0);
    assert!(estimate.peak as f64 >= summary.particles_final as f64 - 12.0);
    // The step rule at the fastest expected speed.
    let predicted = steps(&case);
    let ratio = summary.steps as f64 / predicted.steps as f64;
    assert!(
        (0.95..1.05).contains(&ratio),
        "{} steps, {} predicted",
        summary.steps,
        predicted.steps
    );
    assert_eq!(
        summary.force_evaluations,
        summary.steps * predicted.evaluations_per_step,
        "RKF45: 6 evaluations a step, none rejected here"
    );
}

#[test]
fn the_symplectic_scheme_takes_two_evaluations_a_step() {
    let mut value = example("still-tank.json");
    value["particle_spacing"] = json!(0.05);
    value["time"] = json!({ "end": 0.02, "integrator": "symplectic" });
    let case = case(&value);
    let summary = run(&case);
    let predicted = steps(&case);
    assert_eq!(summary.force_evaluations, 2 * summary.steps);
    assert_eq!(predicted.evaluations_per_step, 2);
    let ratio = summary.steps as f64 / predicted.steps as f64;
    assert!(
        (0.9..1.1).contains(&ratio),
        "{} steps, {} predicted",
        summary.steps,
        predicted.steps
    );
}

#[test]
fn fluid_stays_as_long_as_its_ballistic_flight() {
    // The round jet leaves horizontally and falls 8 cm out of the domain: sqrt(2 H / g).
    let mut value = example("round-jet-fr2.json");
    value["particle_spacing"] = json!(0.0025);
    let round = case(&value);
    let estimate = particles(&round);
    let flux = 13.0 * 0.6264 / 0.0025;
    let stay = (2.0f64 * 0.08 / 9.81).sqrt();
    assert!(
        (estimate.peak as f64 - flux * stay).abs() < 1.0,
        "{estimate:?}"
    );
    // Measured (jetsph run, 4 across): the count levels off at 435-452 from 0.15 s, and the
    // mean over the run is 363.
    assert!((400..=470).contains(&estimate.peak), "{estimate:?}");
    assert!((estimate.mean - 363.0).abs() < 0.1 * 363.0, "{estimate:?}");
    // Inside a box wall nothing leaves: the count grows for the whole run.
    let mut value = example("smoke-jet-2d.json");
    value["time"]["end"] = json!(100.0);
    value["time"]["output_interval"] = json!(1.0);
    value["walls"] = json!([{ "type": "box", "min": [-0.12, -0.08], "max": [0.04, 0.30] }]);
    value["gauges"] = json!([]);
    let boxed = particles(&case(&value));
    assert_eq!(boxed.peak, 4 * 800 * 100);
}

#[test]
fn an_estimate_over_the_wall_limit_is_refused_at_the_given_path() {
    use jetsph_core::estimate::{estimate_with, Rate};
    let case = case(&example("plane-jet-30.json"));
    let rate = Rate {
        seconds_per_evaluation: 0.0,
        seconds_per_update: 1e-6,
        smoothing_ratio: 1.3,
        measured_in_seconds: 0.0,
    };
    let estimate = estimate_with(&case, rate, 2);
    let refusal = estimate
        .over_limit(600.0, "max_wall_seconds")
        .expect("over");
    assert_eq!(refusal.path, "max_wall_seconds");
    assert!(
        refusal.reason.contains("above the limit of 600 s"),
        "{refusal}"
    );
    assert!(refusal.reason.contains("dx^-3"), "{refusal}");
    assert!(estimate.over_limit(1e9, "max_wall_seconds").is_none());
}

/// Schemathesis found it: a case with no fluid and a neighbour factor (h/dx of the case over
/// that of the measurement, to the dimension) that overflows gave 0 x inf = NaN seconds,
/// written as `null` where the API promises a number.
#[test]
fn the_wall_time_is_a_number_for_cases_without_fluid_or_past_f64() {
    let rate = Rate {
        seconds_per_evaluation: 0.0,
        seconds_per_update: 4.4e-7,
        smoothing_ratio: 1e-200,
        measured_in_seconds: 0.27,
    };
    let dry = estimate_with(&tank(2, json!([]), 0.01), rate, 1);
    assert!(dry.steps.steps > 0);
    assert_eq!(dry.fluid_particle_updates, 0.0);
    assert_eq!(dry.wall_seconds, 0.0);
    let block = json!([{ "type": "box", "min": [0.0, 0.0], "max": [0.1, 0.1] }]);
    let wet = estimate_with(&tank(2, block, 0.01), rate, 1);
    assert!(wet.fluid_particle_updates > 0.0);
    assert_eq!(wet.wall_seconds, f64::MAX);
    for estimate in [dry, wet] {
        let json = serde_json::to_value(&estimate).unwrap();
        assert!(json["wall_seconds"].is_number(), "{json}");
    }
}
