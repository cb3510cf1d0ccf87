//! The validation suite behind `jetsph validate`: the benchmarks the seed paper cites as the
//! method's proof, each run as an ordinary case and compared with its published reference.
//!
//! | benchmark | reference | measured with |
//! |---|---|---|
//! | `couette` | the series solution of start-up Couette flow (Morris, Fox & Zhu 1997) | `velocity` gauges |
//! | `elliptical-drop` | Monaghan (1994)'s ODEs for a stretching drop | an `extent` gauge |
//! | `dam-break` | Koshizuka & Oka (1996)'s surge front | an `extent` gauge |
//! | `free-jet` | mass conservation in a jet falling under gravity (Reichl et al. 1998) | `flow` gauges, the fluid's area in a band |
//! | `still-tank` | hydrostatics, rho g depth | a `pressure` gauge |
//! | `laplace-disc`, `laplace-sphere` | Laplace's sigma / R and 2 sigma / R | a `pressure` gauge, `max_speed` |
//! | `oscillating-drop` | Lamb (1932)'s mode-2 period of a liquid cylinder | two `extent` gauges |
//! | `square-drop` | a disc of the square's area | `extent` gauges, a `pressure` gauge |
//! | `contact-angle-60`, `-90`, `-120` | Young's law: the asked static contact angle; the drop stays in place | `extent` gauges |
//! | `contact-angle-3d-60`, `-90`, `-120` | the same, for a 3D drop (a spherical cap) | `extent` gauges |
//!
//! Every benchmark is a JSON case built through [`jetsph_core::Case::from_value`], so each is
//! also a case a user could run; [`Outcome::case`] keeps the one that ran. The resolutions are
//! set by [`Resolution`]: `Coarse` for CI, `Default` for `jetsph validate`, `Full` for
//! `jetsph validate --full`.

pub mod capillary;
pub mod couette;
pub mod dam_break;
pub mod drop;
pub mod free_jet;
pub mod pictures;
pub mod report;
pub mod still_tank;
pub mod wetting;

use std::time::Instant;

use jetsph_core::{run_case, Case, CaseLimits, Observer, RunOptions, RunStatus, Summary};
use serde_json::Value;

/// How finely the suite resolves its cases. Each benchmark states what it means for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Resolution {
    /// For CI: every check still meaningful, the whole suite within a minute and a half on two
    /// cores (the 3D drops on a wall take two thirds of it).
    Coarse,
    /// `jetsph validate`: a few minutes on two cores.
    Default,
    /// `jetsph validate --full`: finer, for a convergence check (tens of minutes).
    Full,
}

impl Resolution {
    pub fn label(self) -> &'static str {
        match self {
            Resolution::Coarse => "coarse",
            Resolution::Default => "default",
            Resolution::Full => "full",
        }
    }

    /// Picks the value for this resolution.
    pub fn pick<T>(self, coarse: T, default: T, full: T) -> T {
        match self {
            Resolution::Coarse => coarse,
            Resolution::Default => default,
            Resolution::Full => full,
        }
    }
}

/// The benchmarks, in the order the suite runs them.
pub const BENCHMARKS: [&str; 15] = [
    "couette",
    "elliptical-drop",
    "dam-break",
    "free-jet",
    "still-tank",
    "laplace-disc",
    "laplace-sphere",
    "oscillating-drop",
    "square-drop",
    "contact-angle-60",
    "contact-angle-90",
    "contact-angle-120",
    "contact-angle-3d-60",
    "contact-angle-3d-90",
    "contact-angle-3d-120",
];

/// One comparison: a measured number against its reference, and whether it is close enough.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// The benchmark it belongs to.
    pub case: String,
    /// What is compared, e.g. `Z/L at T = 1.153`.
    pub quantity: String,
    /// Units of `reference` and `measured` (empty when dimensionless).
    pub unit: String,
    pub reference: f64,
    /// NaN when the run gave nothing to measure.
    pub measured: f64,
    /// |measured - reference| / scale.
    pub error: f64,
    /// The largest error that passes.
    pub tolerance: f64,
    /// What the error is relative to, e.g. `of the reference`, `of U0`.
    pub basis: String,
}

impl Check {
    /// A comparison whose error is relative to `scale` (the reference itself, or a scale of
    /// the flow where the reference can be zero).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        case: &str,
        quantity: impl Into<String>,
        unit: &str,
        reference: f64,
        measured: f64,
        scale: f64,
        tolerance: f64,
        basis: &str,
    ) -> Self {
        Self {
            case: case.to_string(),
            quantity: quantity.into(),
            unit: unit.to_string(),
            reference,
            measured,
            error: (measured - reference).abs() / scale.abs(),
            tolerance,
            basis: basis.to_string(),
        }
    }

    /// A comparison relative to the reference value.
    pub fn relative(
        case: &str,
        quantity: impl Into<String>,
        unit: &str,
        reference: f64,
        measured: f64,
        tolerance: f64,
    ) -> Self {
        Self::new(
            case,
            quantity,
            unit,
            reference,
            measured,
            reference,
            tolerance,
            "of the reference",
        )
    }

    /// NaN errors (nothing measured) fail.
    pub fn passed(&self) -> bool {
        self.error <= self.tolerance
    }
}

/// A table of numbers, written as `<case>.csv`: measured against reference over time or space.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    pub columns: Vec<String>,
    /// NaN is written as an empty field (no reference at that point, say).
    pub rows: Vec<Vec<f64>>,
}

impl Series {
    pub fn new(columns: &[&str]) -> Self {
        Self {
            columns: columns.iter().map(|c| c.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    pub fn push(&mut self, row: Vec<f64>) {
        debug_assert_eq!(row.len(), self.columns.len());
        self.rows.push(row);
    }

    pub fn to_csv(&self) -> String {
        let mut out = self.columns.join(",");
        out.push('\n');
        for row in &self.rows {
            let fields: Vec<String> = row
                .iter()
                .map(|v| {
                    if v.is_finite() {
                        format!("{v:e}")
                    } else {
                        String::new()
                    }
                })
                .collect();
            out.push_str(&fields.join(","));
            out.push('\n');
        }
        out
    }
}

/// What one benchmark did: its set-up, the case that ran, its checks and its series.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// One of [`BENCHMARKS`].
    pub name: String,
    pub title: String,
    /// Markdown: the set-up and its resolution, in words.
    pub setup: String,
    /// Markdown: the reference and where it comes from, and why the tolerances are what they are.
    pub reference: String,
    /// The case as run (defaults filled), valid input to `jetsph run`.
    pub case: Value,
    pub checks: Vec<Check>,
    pub series: Series,
    /// Wall time of the whole benchmark, s.
    pub wall_seconds: f64,
    /// Fluid particles at the start (or the most at once, for a jet).
    pub particles: usize,
    /// Set when the run itself failed (diverged, say): its checks then fail too.
    pub failure: Option<String>,
}

impl Outcome {
    /// A benchmark before its run: nothing measured yet, its series with these columns.
    pub(crate) fn new(
        name: impl Into<String>,
        title: impl Into<String>,
        setup: impl Into<String>,
        reference: impl Into<String>,
        case: Value,
        series_columns: &[&str],
    ) -> Self {
        Self {
            name: name.into(),
            title: title.into(),
            setup: setup.into(),
            reference: reference.into(),
            case,
            checks: Vec::new(),
            series: Series::new(series_columns),
            wall_seconds: 0.0,
            particles: 0,
            failure: None,
        }
    }

    pub fn passed(&self) -> bool {
        self.failure.is_none() && !self.checks.is_empty() && self.checks.iter().all(Check::passed)
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct SuiteOptions {
    pub resolution: Resolution,
    /// Worker threads per run (`None`: every core).
    pub threads: Option<usize>,
    /// Run only these benchmarks (all when empty).
    pub only: Vec<String>,
}

impl SuiteOptions {
    pub fn new(resolution: Resolution) -> Self {
        Self {
            resolution,
            threads: None,
            only: Vec::new(),
        }
    }
}

/// Runs every benchmark (or those in `options.only`), calling `done` after each. Fails only
/// for a benchmark name that does not exist.
pub fn run_suite(
    options: &SuiteOptions,
    mut done: impl FnMut(&Outcome),
) -> Result<Vec<Outcome>, String> {
    for name in &options.only {
        if !BENCHMARKS.contains(&name.as_str()) {
            return Err(format!(
                "no benchmark {name:?}; the suite has {}",
                BENCHMARKS.join(", ")
            ));
        }
    }
    let mut outcomes = Vec::new();
    for name in BENCHMARKS {
        if !options.only.is_empty() && !options.only.iter().any(|o| o == name) {
            continue;
        }
        let outcome = run_benchmark(name, options.resolution, options.threads)?;
        done(&outcome);
        outcomes.push(outcome);
    }
    Ok(outcomes)
}

/// Runs one benchmark by name.
pub fn run_benchmark(
    name: &str,
    resolution: Resolution,
    threads: Option<usize>,
) -> Result<Outcome, String> {
    let start = Instant::now();
    let mut outcome = match name {
        "couette" => couette::run(resolution, threads),
        "elliptical-drop" => drop::run(resolution, threads),
        "dam-break" => dam_break::run(resolution, threads),
        "free-jet" => free_jet::run(resolution, threads),
        "still-tank" => still_tank::run(resolution, threads),
        "laplace-disc" => capillary::run_laplace(2, resolution, threads),
        "laplace-sphere" => capillary::run_laplace(3, resolution, threads),
        "oscillating-drop" => capillary::run_oscillation(resolution, threads),
        "square-drop" => capillary::run_square(resolution, threads),
        "contact-angle-60" => wetting::run(60.0, 2, resolution, threads),
        "contact-angle-90" => wetting::run(90.0, 2, resolution, threads),
        "contact-angle-120" => wetting::run(120.0, 2, resolution, threads),
        "contact-angle-3d-60" => wetting::run(60.0, 3, resolution, threads),
        "contact-angle-3d-90" => wetting::run(90.0, 3, resolution, threads),
        "contact-angle-3d-120" => wetting::run(120.0, 3, resolution, threads),
        other => return Err(format!("no benchmark {other:?}")),
    };
    outcome.wall_seconds = start.elapsed().as_secs_f64();
    Ok(outcome)
}

/// Parses a suite case exactly as a user's case is parsed.
pub(crate) fn parse(value: &Value) -> Result<Case, String> {
    Case::from_value(value, &CaseLimits::default()).map_err(|e| format!("invalid case: {e}"))
}

/// Parses `outcome.case`, runs it, and records in the outcome the case as run (defaults
/// filled) and its particle count: the start every benchmark shares.
pub(crate) fn run_outcome(
    outcome: &mut Outcome,
    threads: Option<usize>,
) -> Result<Samples, String> {
    let case = parse(&outcome.case)?;
    outcome.case = case.to_value();
    let (summary, samples) = run_recorded(&case, threads)?;
    outcome.particles = summary.particles_final;
    Ok(samples)
}

/// Gauge samples: (time, one value per gauge column).
pub(crate) type Samples = Vec<(f64, Vec<Option<f64>>)>;

/// Runs a case through `run_case`, as `jetsph run` does (without writing files), and returns
/// its summary and every gauge sample. A run that does not complete is an error.
pub(crate) fn run_recorded(
    case: &Case,
    threads: Option<usize>,
) -> Result<(Summary, Samples), String> {
    struct Recorder(Samples);
    impl Observer for Recorder {
        fn sample(&mut self, time: f64, values: &[Option<f64>]) {
            self.0.push((time, values.to_vec()));
        }
    }
    let options = RunOptions {
        threads,
        out_dir: None,
        write_vtu: false,
        write_csv: false,
        ..Default::default()
    };
    let mut recorder = Recorder(Vec::new());
    let summary = run_case(case, &options, &mut recorder).map_err(|e| e.to_string())?;
    if summary.status != RunStatus::Completed {
        return Err(format!(
            "the run {:?} at t = {:.4} s: {}",
            summary.status,
            summary.simulated_time,
            summary.error.as_deref().unwrap_or("no reason given")
        ));
    }
    Ok((summary, recorder.0))
}

/// The sample nearest `time`.
pub(crate) fn nearest(samples: &Samples, time: f64) -> Option<&(f64, Vec<Option<f64>>)> {
    samples
        .iter()
        .min_by(|a, b| (a.0 - time).abs().total_cmp(&(b.0 - time).abs()))
}

/// Column `column` at `time`, linear between the samples around it (`None` where either is
/// missing, or `time` is outside the samples).
pub(crate) fn interpolate(samples: &Samples, column: usize, time: f64) -> Option<f64> {
    let after = samples.iter().position(|(t, _)| *t >= time)?;
    let (t1, v1) = (samples[after].0, samples[after].1[column]?);
    if after == 0 || t1 == time {
        return (t1 == time).then_some(v1);
    }
    let (t0, v0) = (samples[after - 1].0, samples[after - 1].1[column]?);
    Some(v0 + (v1 - v0) * (time - t0) / (t1 - t0))
}

/// The outcome of a benchmark whose run failed: one failing check that says why.
pub(crate) fn failed(mut outcome: Outcome, reason: String) -> Outcome {
    outcome.checks = vec![Check {
        case: outcome.name.clone(),
        quantity: "the run".into(),
        unit: String::new(),
        reference: f64::NAN,
        measured: f64::NAN,
        error: f64::NAN,
        tolerance: 0.0,
        basis: reason.clone(),
    }];
    outcome.failure = Some(reason);
    outcome
}
