//! Solver speed on the best CPU peer's standard dam breaks (`bench-dambreak-2d.json`, about
//! 99,000 fluid particles, and `bench-dambreak-3d.json`, about 130,000) and on the same columns
//! in a developed flow (`benches/cases/bench-sliding-*.json`: they slide along the floor, so the
//! neighbour lists are rebuilt every few steps as in a splash), and on a small case
//! (`benches/cases/bench-small-2d.json`: the 2D column at spacing 0.02 m, 5,000 fluid particles,
//! RKF45), where a step's passes and the threads' synchronisation weigh against its pair sums.
//!
//! Two measures, as the peer's and as a user's:
//! - fluid particle updates per second: fluid particles times rate evaluations, per second of
//!   stepping (the cost of one evaluation);
//! - wall seconds per simulated second, with the steps and rate evaluations per simulated second
//!   behind it (the cost of an answer).
//!
//! `cargo bench -p jetsph-core --bench throughput [-- RUNS [THREADS]] [WORD ...] [CASE.json]
//! [end=SECONDS] [FIELD=VALUE ...]` prints each run, the medians, and the whole process's peak
//! memory per particle. A word keeps only the built-in cases whose name contains it (`2d`,
//! `3d`, `dambreak`, `sliding`, `small`); a path to a case file runs that case instead; `end=` cuts every
//! case to that simulated time, and any other `FIELD=VALUE` sets that field of the case's
//! `time` (`integrator=symplectic`, `cfl=0.2`, `tolerance=1e-3`). Each case runs in a process of its own, so that its peak memory is
//! its own (with the process's code and libraries, about 5.5 MB of it, which the bench prints
//! beside it). A case with gauges also prints their statistics from the last run. `out=DIR` writes
//! `summary.json`, `gauges.csv` and CSV frames to `DIR/<case file stem>` (each run over the one
//! before; exact decimals, so that two builds' results compare bit for bit; the writing is then
//! in the timings).

use std::path::{Path, PathBuf};
use std::process::Command;

use jetsph_core::case::CaseLimits;
use jetsph_core::{run_case, Case, RunOptions, RunStatus};

/// The built-in cases, smallest first.
const CASES: [&str; 5] = [
    "crates/jetsph-core/benches/cases/bench-small-2d.json",
    "examples/cases/bench-dambreak-2d.json",
    "crates/jetsph-core/benches/cases/bench-sliding-2d.json",
    "examples/cases/bench-dambreak-3d.json",
    "crates/jetsph-core/benches/cases/bench-sliding-3d.json",
];

struct Options {
    runs: usize,
    threads: Option<usize>,
    end: Option<f64>,
    /// Where to write each case's results (`out=DIR`).
    out: Option<PathBuf>,
    /// `time` fields to set, as `name=value` (`integrator=symplectic`, `cfl=0.2`, ...).
    time: Vec<(String, String)>,
    cases: Vec<PathBuf>,
}

fn options(args: &[String]) -> Options {
    let mut numbers = Vec::new();
    let mut words = Vec::new();
    let mut files = Vec::new();
    let mut end = None;
    let mut out = None;
    let mut time = Vec::new();
    for arg in args.iter().filter(|a| !a.starts_with("--")) {
        if let Ok(n) = arg.parse::<usize>() {
            numbers.push(n);
        } else if let Some(t) = arg.strip_prefix("end=") {
            end = Some(t.parse::<f64>().expect("end=SECONDS"));
        } else if let Some(dir) = arg.strip_prefix("out=") {
            out = Some(PathBuf::from(dir));
        } else if let Some((field, value)) = arg.split_once('=') {
            time.push((field.to_string(), value.to_string()));
        } else if arg.ends_with(".json") {
            files.push(PathBuf::from(arg));
        } else {
            words.push(arg.clone());
        }
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let cases = if files.is_empty() {
        CASES
            .iter()
            .filter(|c| words.iter().all(|w| c.contains(w.as_str())))
            .map(|c| root.join(c))
            .collect()
    } else {
        files
    };
    Options {
        runs: numbers.first().copied().unwrap_or(3),
        threads: numbers.get(1).copied(),
        end,
        out,
        time,
        cases,
    }
}

fn main() {
    jetsph_core::process_memory::keep_large_blocks_mapped();
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(i) = args.iter().position(|a| a == "--one-case") {
        let options = options(&args[..i]);
        measure(&PathBuf::from(&args[i + 1]), &options);
        return;
    }
    let options = options(&args);
    let me = std::env::current_exe().expect("the benchmark's own path");
    for case in &options.cases {
        let status = Command::new(&me)
            .args(&args)
            .arg("--one-case")
            .arg(case)
            .status()
            .expect("the benchmark runs itself");
        assert!(status.success(), "{}", case.display());
    }
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn measure(path: &Path, options: &Options) {
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let text = std::fs::read_to_string(path).expect("the case file");
    let mut value: serde_json::Value = serde_json::from_str(&text).expect("a JSON case");
    for (field, setting) in &options.time {
        let setting = serde_json::from_str(setting).unwrap_or(serde_json::json!(setting));
        value["time"][field] = setting;
    }
    let mut case =
        Case::from_json_str_with(&value.to_string(), &CaseLimits::default()).expect("a valid case");
    if let Some(end) = options.end {
        case.time.end = end;
        case.time.output_interval = case.time.output_interval.min(end);
        case.time.sample_interval = case.time.sample_interval.min(end);
    }
    let (mut rates, mut per_simulated) = (Vec::new(), Vec::new());
    let mut last = None;
    for run in 0..options.runs {
        let run_options = RunOptions {
            threads: options.threads,
            out_dir: options
                .out
                .as_ref()
                .map(|dir| dir.join(path.file_stem().unwrap())),
            write_vtu: false,
            ..Default::default()
        };
        let summary =
            run_case(&case, &run_options, &mut jetsph_core::run::NoObserver).expect("a run");
        assert_eq!(summary.status, RunStatus::Completed, "{:?}", summary.error);
        let rate = summary.fluid_particle_updates as f64 / summary.wall_seconds;
        let wall_per_simulated = summary.wall_seconds / summary.simulated_time;
        println!(
            "{name} run {}: {} fluid particles, {} steps ({} rejected), {} evaluations, {} neighbour \
             list builds, {} s simulated in {:.2} s: {:.2} million fluid particle updates/s, {:.0} wall \
             s per simulated s",
            run + 1,
            summary.particles_final,
            summary.steps,
            summary.rejected_steps,
            summary.force_evaluations,
            summary.neighbour_list_builds,
            summary.simulated_time,
            summary.wall_seconds,
            rate / 1e6,
            wall_per_simulated,
        );
        rates.push(rate);
        per_simulated.push(wall_per_simulated);
        last = Some(summary);
    }
    let summary = last.expect("at least one run");
    let threads = options.threads.unwrap_or_else(rayon::current_num_threads);
    let simulated = summary.simulated_time;
    println!(
        "{name}: median of {} on {threads} threads: {:.2} million fluid particle updates/s; {:.0} \
         wall s per simulated s ({:.0} steps, {:.0} rejected tries and {:.0} evaluations per \
         simulated s, lists rebuilt every {:.1} steps)",
        options.runs,
        median(rates) / 1e6,
        median(per_simulated),
        summary.steps as f64 / simulated,
        summary.rejected_steps as f64 / simulated,
        summary.force_evaluations as f64 / simulated,
        summary.steps as f64 / summary.neighbour_list_builds.max(1) as f64,
    );
    for (column, stats) in &summary.gauges {
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
        println!(
            "{name}: gauge {column}: last {}, max {}, mean {} (max and mean over the second half)",
            show(stats.last),
            show(stats.max),
            show(stats.mean)
        );
    }
    if let (Some(peak), Some(mapped)) = (status_bytes("VmHWM:"), status_bytes("RssFile:")) {
        let particles = summary.particles_final.max(1) as f64;
        println!(
            "{name}: peak resident memory {:.1} MiB, {:.0} bytes per particle (whole process); \
             {:.1} MiB of the process's pages are the code and libraries it maps, about {:.0} \
             bytes per particle besides them",
            peak as f64 / 1048576.0,
            peak as f64 / particles,
            mapped as f64 / 1048576.0,
            peak.saturating_sub(mapped) as f64 / particles,
        );
    }
}

/// A size from /proc/self/status (Linux), bytes: `VmHWM:`, the peak resident memory, or
/// `RssFile:`, the resident pages of mapped files (the program's code and its libraries,
/// shared with every process that maps them; read at the end of the run, when it has mapped
/// all it runs, their share of the peak is about that).
fn status_bytes(field: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}
