//! The validation suite in CI: every benchmark at the coarse resolution must pass its checks,
//! and `jetsph validate` must write its report and exit as documented.

use std::process::Command;

use jetsph::validation::{report, run_suite, Resolution, SuiteOptions, BENCHMARKS};

#[test]
fn every_check_of_the_coarse_suite_passes() {
    let outcomes = run_suite(&SuiteOptions::new(Resolution::Coarse), |_| {}).unwrap();
    println!("{}", report::text_table(&outcomes));
    let names: Vec<&str> = outcomes.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, BENCHMARKS);
    for outcome in &outcomes {
        assert!(
            outcome.failure.is_none(),
            "{}: {:?}",
            outcome.name,
            outcome.failure
        );
        assert!(
            !outcome.checks.is_empty(),
            "{} checks nothing",
            outcome.name
        );
        assert!(
            !outcome.series.rows.is_empty(),
            "{} has no series",
            outcome.name
        );
        // Every suite case is a valid case a user could run as it stands.
        jetsph_core::Case::from_value(&outcome.case, &Default::default())
            .unwrap_or_else(|e| panic!("{}: {e}", outcome.name));
    }
    let failing: Vec<String> = outcomes
        .iter()
        .flat_map(|o| &o.checks)
        .filter(|c| !c.passed())
        .map(|c| format!("{}: {}", c.case, c.quantity))
        .collect();
    assert!(failing.is_empty(), "failing checks: {failing:?}");
}

fn jetsph() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jetsph"))
}

#[test]
fn validate_only_couette_writes_the_report_and_exits_zero() {
    let dir = tempfile::tempdir().unwrap();
    let out = jetsph()
        .args([
            "validate",
            "--only",
            "couette",
            "--threads",
            "2",
            "--report",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.starts_with("case "), "{stdout}");
    assert!(stdout.contains("6 of 6 checks pass"), "{stdout}");
    let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    assert!(report.starts_with("# jetsph validation report"), "{report}");
    assert!(report.contains("Couette flow"));
    assert!(report.contains("| couette | u at t = 0.0225 s"), "{report}");
    let csv = std::fs::read_to_string(dir.path().join("couette.csv")).unwrap();
    assert!(csv.starts_with("time_s,y_m,u_measured_m_per_s,u_reference_m_per_s\n"));
    // Six times, nine heights.
    assert_eq!(csv.lines().count(), 1 + 6 * 9);
    // The profiles as a picture, linked from the report.
    let png = std::fs::read(dir.path().join("couette.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    assert!(report.contains("![couette](couette.png)"), "{report}");
}

#[test]
fn validate_refuses_an_unknown_benchmark() {
    let out = jetsph()
        .args(["validate", "--only", "poiseuille"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no benchmark \"poiseuille\""), "{stderr}");
}

#[test]
fn couette_flow_seen_from_a_moving_frame_wraps_across_the_periodic_side() {
    // The suite's Couette case moves too slowly for any particle to cross the periodic side
    // (U0 for 0.9 s is half a spacing). Seen from a frame moving at W = 1 mm/s along +x, the
    // same flow has both walls and the fluid moving at -W as well: the lattice crosses the
    // side at x = 0 almost twice, yet every particle must stay, and u + W must still follow the
    // series solution, since the equations are Galilean invariant.
    use jetsph::validation::couette::{self, HEIGHTS, L, NU, TIMES, TOLERANCE, U0};
    let w = 1e-3;
    let mut value = couette::case(Resolution::Coarse);
    value["walls"][0]["velocity"] = serde_json::json!([-w, 0.0]);
    value["walls"][1]["velocity"] = serde_json::json!([U0 - w, 0.0]);
    value["fluid_blocks"][0]["velocity"] = serde_json::json!([-w, 0.0]);
    let case = jetsph_core::Case::from_value(&value, &Default::default()).unwrap();
    let period = case.domain.max[0] - case.domain.min[0];
    assert!(w * TIMES[5] > 1.5 * period);
    struct Recorder(Vec<(f64, Vec<Option<f64>>)>);
    impl jetsph_core::Observer for Recorder {
        fn sample(&mut self, time: f64, values: &[Option<f64>]) {
            self.0.push((time, values.to_vec()));
        }
    }
    let mut recorder = Recorder(Vec::new());
    let summary = jetsph_core::run_case(&case, &Default::default(), &mut recorder).unwrap();
    assert_eq!(summary.status, jetsph_core::RunStatus::Completed);
    assert_eq!(
        summary.particles_removed, 0,
        "particles left the periodic domain"
    );
    assert_eq!(summary.particles_final as u64, summary.particles_injected);
    for t in TIMES {
        let (time, values) = recorder
            .0
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .unwrap();
        for (k, eta) in HEIGHTS.iter().enumerate() {
            let u = values[2 * k].unwrap() + w;
            let reference = couette::series(eta * L, *time, L, U0, NU);
            assert!(
                (u - reference).abs() < TOLERANCE * U0,
                "t = {time}, y/L = {eta}: u + W = {u:e} against {reference:e}"
            );
        }
    }
}
