//! The estimated wall time against a measured run, on this machine: alone in its test binary
//! so that no other test shares the cores while it measures. CI machines are small and shared,
//! so the bound is a factor of 3 either way; the figures in the report (`jetsph run`) are
//! within 1.5 on the shared examples.

use std::fs;
use std::path::Path;

use jetsph_core::estimate::{estimate_with, measure, Solver};
use jetsph_core::run::NoObserver;
use jetsph_core::{run_case, Case, CaseLimits, RunOptions};
use serde_json::{json, Value};

fn example(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/cases")
        .join(name);
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

fn check(value: &Value) {
    let case = Case::from_value(value, &CaseLimits::default()).unwrap();
    let threads = 2;
    let rate = measure(Solver::of(&case), threads);
    let estimate = estimate_with(&case, rate, threads);
    let options = RunOptions {
        threads: Some(threads),
        out_dir: None,
        ..Default::default()
    };
    let summary = run_case(&case, &options, &mut NoObserver).unwrap();
    let ratio = estimate.wall_seconds / summary.wall_seconds;
    eprintln!(
        "{}: estimated {:.2} s, measured {:.2} s (ratio {ratio:.2}); calibrated at {:.3e} s per \
         particle update, {:.3e} s per evaluation",
        case.name,
        estimate.wall_seconds,
        summary.wall_seconds,
        estimate.rate.seconds_per_update,
        estimate.rate.seconds_per_evaluation,
    );
    assert!(
        (1.0 / 3.0..3.0).contains(&ratio),
        "{}: estimated {:.2} s against {:.2} s measured; {estimate:#?}",
        case.name,
        estimate.wall_seconds,
        summary.wall_seconds
    );
}

#[test]
fn the_estimated_wall_time_is_within_a_factor_of_the_measured() {
    // A 2D jet (RKF45, growing particle count) and a 3D round jet, a few seconds each.
    let mut smoke = example("smoke-jet-2d.json");
    smoke["time"]["end"] = json!(0.08);
    smoke["time"]["output_interval"] = json!(0.04);
    check(&smoke);
    let mut round = example("round-jet-fr2.json");
    round["particle_spacing"] = json!(0.0025);
    round["time"]["end"] = json!(0.06);
    round["time"]["output_interval"] = json!(0.03);
    check(&round);
    // The smoke jet with water's surface tension: the surface force's colour and curvature
    // passes run in every evaluation (and a second curvature pass where the wall wets), which
    // the calibration must count. In this test, not a test of its own: tests of one binary run
    // side by side, and each must have the cores to itself while it measures.
    let mut wet = example("smoke-jet-2d.json");
    wet["fluid"]["surface_tension"] = json!(0.0728);
    wet["time"]["end"] = json!(0.08);
    wet["time"]["output_interval"] = json!(0.04);
    check(&wet);
}
