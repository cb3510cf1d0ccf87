//! `jetsph validate [--full | --coarse] [--report DIR] [--threads N] [--only NAME]`: runs the
//! validation suite (see `jetsph::validation`), prints the table of checks, writes the report
//! folder if asked, and exits 0 only if every check passes (1 if any fails, 2 on bad usage).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;

use crate::validation::{self, report, Resolution, SuiteOptions, BENCHMARKS};

#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// Finer resolutions (tens of minutes): Couette 80 particles across, drop dx 1/50.5 m, dam
    /// L/40, jet 20 across, tank dx 0.01 m; capillary drops 20 spacings in radius (the sphere
    /// 10), wall drops 40 across (in 3D 24 by 24).
    #[arg(long, conflicts_with = "coarse")]
    pub full: bool,
    /// The coarse resolutions CI runs (under a minute).
    #[arg(long)]
    pub coarse: bool,
    /// Write report.md and one CSV per benchmark into this folder.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Worker threads per run (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only this benchmark (repeatable, or comma-separated): couette, elliptical-drop,
    /// dam-break, free-jet, still-tank, laplace-disc, laplace-sphere, oscillating-drop,
    /// square-drop, contact-angle-60, contact-angle-90, contact-angle-120, contact-angle-3d-60,
    /// contact-angle-3d-90, contact-angle-3d-120.
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
}

pub fn main(args: ValidateArgs) -> ExitCode {
    let resolution = if args.full {
        Resolution::Full
    } else if args.coarse {
        Resolution::Coarse
    } else {
        Resolution::Default
    };
    let options = SuiteOptions {
        resolution,
        threads: args.threads,
        only: args.only.clone(),
    };
    let names: Vec<&str> = if options.only.is_empty() {
        BENCHMARKS.to_vec()
    } else {
        options.only.iter().map(String::as_str).collect()
    };
    eprintln!(
        "jetsph validate: {} at the {} resolution",
        names.join(", "),
        resolution.label()
    );
    let start = Instant::now();
    let result = validation::run_suite(&options, |outcome| {
        let (passed, total) = report::tally(std::slice::from_ref(outcome));
        eprintln!(
            "  {:<16} {passed}/{total} checks pass ({} particles, {:.1} s){}",
            outcome.name,
            outcome.particles,
            outcome.wall_seconds,
            outcome
                .failure
                .as_deref()
                .map(|f| format!(": {f}"))
                .unwrap_or_default()
        );
    });
    let outcomes = match result {
        Ok(outcomes) => outcomes,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    print!("{}", report::text_table(&outcomes));
    let (passed, total) = report::tally(&outcomes);
    println!(
        "{passed} of {total} checks pass ({:.1} s)",
        start.elapsed().as_secs_f64()
    );
    if let Some(dir) = &args.report {
        let plots = match write_pictures(dir, &outcomes) {
            Ok(plots) => plots,
            Err(e) => {
                eprintln!(
                    "error: cannot write the report's pictures in {}: {e}",
                    dir.display()
                );
                return ExitCode::FAILURE;
            }
        };
        if let Err(e) = report::write(dir, &outcomes, resolution, &plots) {
            eprintln!("error: cannot write the report in {}: {e}", dir.display());
            return ExitCode::FAILURE;
        }
        eprintln!("report: {}", dir.join("report.md").display());
    }
    if passed == total && outcomes.iter().all(|o| o.passed()) {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

/// One PNG per benchmark, `<case>.png`, measured against reference; returns (case, file) pairs.
fn write_pictures(
    dir: &std::path::Path,
    outcomes: &[validation::Outcome],
) -> std::io::Result<Vec<(String, String)>> {
    std::fs::create_dir_all(dir)?;
    let mut plots = Vec::new();
    for outcome in outcomes {
        match validation::pictures::render(outcome) {
            Some(Ok(png)) => {
                let file = format!("{}.png", outcome.name);
                std::fs::write(dir.join(&file), png)?;
                plots.push((outcome.name.clone(), file));
            }
            Some(Err(e)) => eprintln!("warning: no picture of {}: {e}", outcome.name),
            None => {}
        }
    }
    Ok(plots)
}
