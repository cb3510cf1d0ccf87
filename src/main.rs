//! `jetsph`: run a case from the command line, or serve the HTTP API.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "jetsph",
    version,
    about = "Weakly compressible SPH for liquid jets and free-surface flows"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case file to its end and write summary.json, gauges.csv and frames/.
    Run(jetsph::cli::run::RunArgs),
    /// Serve the HTTP API: a job queue on an embedded SQLite file (or a shared PostgreSQL),
    /// workers (none with --workers 0), WebSocket progress.
    Serve(jetsph::server::ServeArgs),
    /// Run jobs from a shared database without serving the API: a worker node. Its port
    /// answers GET /healthz (and /metrics) for orchestrators.
    Worker(jetsph::server::ServeArgs),
    /// Run the validation suite (Couette flow, elliptical drop, bursting dam, free jet, still
    /// tank; surface tension's Laplace pressure, drop oscillation, square drop and contact
    /// angles) against its references; exits non-zero if any check fails.
    Validate(jetsph::cli::validate::ValidateArgs),
    /// Run a resolution study: one case at three or more particle spacings, and each metric
    /// extrapolated to zero spacing with its GCI and statistical uncertainty (study.json,
    /// study.csv and a PNG per metric in --out).
    Study(jetsph::cli::study::StudyArgs),
    /// Create, list and revoke API tokens (and set their tenants' quotas) on the database of
    /// `jetsph serve` (the same --data-dir and --database-url).
    Token(jetsph::cli::token::TokenArgs),
}

fn main() -> ExitCode {
    jetsph_core::process_memory::keep_large_blocks_mapped();
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => jetsph::cli::run::main(args),
        Command::Serve(args) => jetsph::server::main(args),
        Command::Worker(args) => jetsph::server::worker_main(args),
        Command::Validate(args) => jetsph::cli::validate::main(args),
        Command::Study(args) => jetsph::cli::study::main(args),
        Command::Token(args) => jetsph::cli::token::main(args),
    }
}
