//! The run loop, `run_case`: steps to the end, landing exactly on every sample and frame time,
//! and turns the simulation's state into files, observer events and a summary (the types it
//! speaks in are in `run`).

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

use crate::case::Case;
use crate::gauges::GaugeSet;
use crate::integrators::Divergence;
use crate::output::{write_frame_csv, write_frame_vtu, GaugeTable, PartFile};
use crate::run::{
    Control, FrameRecord, GaugeStats, Observer, Progress, RunError, RunOptions, RunStatus, Summary,
};
use crate::simulation::Simulation;

/// Runs `case` to `time.end` (or until the observer cancels, or it diverges).
pub fn run_case(
    case: &Case,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<Summary, RunError> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(threads) = options.threads {
        builder = builder.num_threads(threads.max(1));
    }
    let pool = builder.build().map_err(|e| {
        RunError::Io(std::io::Error::other(format!(
            "cannot start worker threads: {e}"
        )))
    })?;
    // The loop and the observer stay on the caller's thread; only the steps go to the pool.
    let summary = match case.dimensions {
        2 => run::<2>(case, options, observer, &pool),
        3 => run::<3>(case, options, observer, &pool),
        d => Ok(failed_summary(
            case,
            format!("dimensions must be 2 or 3, not {d}"),
        )),
    };
    // The run's arrays are freed by now; the small ones (a slab's neighbour lists, tens of
    // kilobytes each) were in the allocator's arenas, which would keep them resident into the
    // next run of the process.
    crate::process_memory::release_free_memory();
    summary
}

fn failed_summary(case: &Case, error: String) -> Summary {
    Summary {
        name: case.name.clone(),
        dimensions: case.dimensions,
        status: RunStatus::Failed,
        error: Some(error),
        simulated_time: 0.0,
        steps: 0,
        rejected_steps: 0,
        force_evaluations: 0,
        fluid_particle_updates: 0,
        neighbour_list_builds: 0,
        wall_seconds: 0.0,
        particles_final: 0,
        particles_injected: 0,
        particles_removed: 0,
        gauge_columns: Vec::new(),
        gauges: BTreeMap::new(),
        frames: Vec::new(),
    }
}

/// Event times k * interval, computed by multiplication so that they never drift.
struct Schedule {
    interval: f64,
    next_index: u64,
}

impl Schedule {
    fn new(interval: f64) -> Self {
        Self {
            interval,
            next_index: 0,
        }
    }
    fn next_time(&self) -> f64 {
        self.next_index as f64 * self.interval
    }
    /// True (and moves on) if `time` has reached the next event, within a rounding tolerance.
    fn due(&mut self, time: f64) -> bool {
        if time >= self.next_time() - 1e-9 * self.interval {
            self.next_index += 1;
            true
        } else {
            false
        }
    }
}

fn run<const D: usize>(
    case: &Case,
    options: &RunOptions,
    observer: &mut dyn Observer,
    pool: &rayon::ThreadPool,
) -> Result<Summary, RunError> {
    let out_dir = options.out_dir.as_deref();
    if let Some(dir) = out_dir {
        std::fs::create_dir_all(dir.join("frames"))?;
    }
    let mut sim = match Simulation::<D>::from_case(case) {
        Ok(sim) => sim,
        Err(e) => {
            let summary = failed_summary(case, e);
            write_summary(out_dir, &summary)?;
            return Ok(summary);
        }
    };
    let gauges = match GaugeSet::new(case, &sim.model().faces, &sim.nozzles, sim.model().gravity) {
        Ok(g) => g,
        Err(e) => {
            let summary = failed_summary(case, e);
            write_summary(out_dir, &summary)?;
            return Ok(summary);
        }
    };
    let columns = gauges.columns().to_vec();
    let mut table = match out_dir {
        Some(dir) => Some(GaugeTable::create(&dir.join("gauges.csv"), &columns)?),
        None => None,
    };

    let end = case.time.end;
    let mut samples_at = Schedule::new(case.time.sample_interval);
    let mut frames_at = Schedule::new(case.time.output_interval);
    let mut samples: Vec<(f64, Vec<Option<f64>>)> = Vec::new();
    let mut frames: Vec<FrameRecord> = Vec::new();
    let mut stepping_seconds = 0.0;
    let mut last_report = Instant::now();
    let mut status = RunStatus::Completed;
    let mut error = None;

    loop {
        if samples_at.due(sim.time) {
            let values = gauges.sample(&sim.particles, sim.model());
            if let Some(table) = table.as_mut() {
                table.row(sim.time, &values)?;
            }
            observer.sample(sim.time, &values);
            samples.push((sim.time, values));
        }
        if frames_at.due(sim.time) {
            let record = write_frame(out_dir, &sim, frames.len(), options)?;
            observer.frame(&record);
            frames.push(record);
        }
        if sim.time >= end * (1.0 - 1e-12) {
            break;
        }
        let next_event = samples_at.next_time().min(frames_at.next_time()).min(end);
        let started = Instant::now();
        // Steps run in batches inside the pool, up to the next sample or frame or until the
        // next progress report is due: entering the pool once per step costs a thread wake-up
        // each time, which a small case feels.
        let report_due = options
            .progress_interval
            .saturating_sub(last_report.elapsed());
        let stepped: Result<(), Divergence> = pool.install(|| loop {
            let max_dt = (next_event - sim.time).max(1e-15);
            sim.step(max_dt)?;
            if sim.time >= next_event * (1.0 - 1e-12) || started.elapsed() >= report_due {
                return Ok(());
            }
        });
        stepping_seconds += started.elapsed().as_secs_f64();
        if let Err(divergence) = stepped {
            status = RunStatus::Failed;
            error = Some(format!(
                "{} at t = {:.6} s (step {})",
                divergence.0, sim.time, sim.counters.steps
            ));
            break;
        }
        if let Some(limit) = options.max_wall_seconds {
            if stepping_seconds > limit {
                status = RunStatus::Failed;
                error = Some(format!(
                    "stopped: the run used its wall-time limit of {limit} s at t = {:.6} s of {end} s",
                    sim.time
                ));
                break;
            }
        }
        if last_report.elapsed() >= options.progress_interval {
            last_report = Instant::now();
            let progress = progress(&sim, end, stepping_seconds, &columns, samples.last());
            if observer.progress(&progress) == Control::Cancel {
                status = RunStatus::Cancelled;
                error = Some(format!("cancelled at t = {:.6} s", sim.time));
                break;
            }
        }
    }
    if let Some(table) = table.as_mut() {
        table.flush()?;
    }
    // The final frame of a run stopped between frame times, so the last state can be seen.
    if status != RunStatus::Completed && frames.last().is_none_or(|f| f.time < sim.time) {
        let record = write_frame(out_dir, &sim, frames.len(), options)?;
        observer.frame(&record);
        frames.push(record);
    }
    observer.progress(&progress(
        &sim,
        end,
        stepping_seconds,
        &columns,
        samples.last(),
    ));

    let summary = Summary {
        name: case.name.clone(),
        dimensions: D,
        status,
        error,
        simulated_time: sim.time,
        steps: sim.counters.steps,
        rejected_steps: sim.counters.rejected_steps,
        force_evaluations: sim.counters.force_evaluations,
        fluid_particle_updates: sim.counters.fluid_particle_updates,
        neighbour_list_builds: sim.evaluator.list_builds(),
        wall_seconds: stepping_seconds,
        particles_final: sim.particles.len(),
        particles_injected: sim.counters.injected,
        particles_removed: sim.counters.removed,
        gauges: gauge_statistics(&columns, &samples, sim.time),
        gauge_columns: columns,
        frames,
    };
    write_summary(out_dir, &summary)?;
    Ok(summary)
}

fn progress<const D: usize>(
    sim: &Simulation<D>,
    end: f64,
    stepping_seconds: f64,
    columns: &[String],
    latest: Option<&(f64, Vec<Option<f64>>)>,
) -> Progress {
    let eta_seconds =
        (sim.time > 0.0).then(|| stepping_seconds * (end - sim.time).max(0.0) / sim.time);
    Progress {
        step: sim.counters.steps,
        time: sim.time,
        end_time: end,
        dt: sim.last_dt,
        particles: sim.particles.len(),
        wall_seconds: stepping_seconds,
        steps_per_second: if stepping_seconds > 0.0 {
            sim.counters.steps as f64 / stepping_seconds
        } else {
            0.0
        },
        eta_seconds,
        gauges: latest
            .map(|(_, values)| {
                columns
                    .iter()
                    .cloned()
                    .zip(values.iter().copied())
                    .collect()
            })
            .unwrap_or_default(),
    }
}

fn write_frame<const D: usize>(
    out_dir: Option<&Path>,
    sim: &Simulation<D>,
    index: usize,
    options: &RunOptions,
) -> Result<FrameRecord, RunError> {
    let mut record = FrameRecord {
        index,
        time: sim.time,
        particles: sim.particles.len(),
        vtu: None,
        csv: None,
    };
    if let Some(dir) = out_dir {
        let eos = &sim.model().eos;
        if options.write_vtu {
            let name = format!("frames/frame_{index:04}.vtu");
            write_frame_vtu(&dir.join(&name), &sim.particles, eos, sim.time)?;
            record.vtu = Some(name);
        }
        if options.write_csv {
            let name = format!("frames/frame_{index:04}.csv");
            write_frame_csv(&dir.join(&name), &sim.particles, eos)?;
            record.csv = Some(name);
        }
    }
    Ok(record)
}

fn write_summary(out_dir: Option<&Path>, summary: &Summary) -> Result<(), RunError> {
    if let Some(dir) = out_dir {
        let text = serde_json::to_string_pretty(summary)
            .map_err(|e| RunError::Io(std::io::Error::other(e)))?;
        let mut out = PartFile::create(&dir.join("summary.json"))?;
        out.write_all(text.as_bytes())?;
        out.write_all(b"\n")?;
        out.commit()?;
    }
    Ok(())
}

/// `last` is the final sample; `max` and `mean` (with its standard error) are over samples in
/// the second half of the simulated time, skipping samples where the gauge had nothing to
/// measure.
fn gauge_statistics(
    columns: &[String],
    samples: &[(f64, Vec<Option<f64>>)],
    end: f64,
) -> BTreeMap<String, GaugeStats> {
    let window = crate::statistics::AveragingWindow::default();
    crate::statistics::gauge_statistics(columns, samples, end, &window)
}
