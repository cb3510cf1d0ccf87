//! The queue's speed on both databases, and the API's latency while jobs run.
//!
//!     cargo bench --bench queue [-- JOBS [WORKERS]]
//!
//! 1. Claims: JOBS (default 2000) queued jobs, WORKERS (default 8) workers in one process
//!    claiming as fast as they can, each claim followed by the job's finish (an instant run),
//!    on an SQLite file and on PostgreSQL (started by `scripts/test-postgres.sh`, as the
//!    tests do). Prints claims per second (claim and finish, end to end) and the latency of
//!    one claim (p50, p99, max).
//! 2. API p99: a real `jetsph serve` with two workers running the smoke jet, and a client
//!    polling `GET /v1/jobs/{id}` and `GET /v1/jobs?limit=50` as a dashboard does; p50/p99
//!    per backend.
//!
//! Timings on a shared machine are noisy: run it twice, and compare the backends in one run.

#[path = "../tests/server_support/mod.rs"]
mod server_support;

use std::time::{Duration, Instant};

use jetsph::server::store::{
    Attempt, Database, Finish, InsertOutcome, JobStatus, NewJob, Store, StoreOptions,
};
use serde_json::json;
use server_support::*;

fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

fn percentile(sorted: &[Duration], q: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    sorted[((sorted.len() as f64 - 1.0) * q).round() as usize]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

async fn claims(label: &str, store: Store, jobs: usize, workers: usize) {
    let columns = ["h".to_string()];
    for i in 0..jobs {
        let id = format!("bench-{i}");
        let job = NewJob {
            id: &id,
            case_id: None,
            name: "bench",
            dimensions: 2,
            estimated_particles: 1,
            priority: (i % 3) as i64,
            idempotency_key: None,
            request_digest: None,
            tags: &[],
            threads: None,
            max_wall_seconds: 1.0,
            case_json: "{}",
            gauge_columns: &columns,
            end_time: 1.0,
            tenant: "default",
            output_bytes: 0,
        };
        match store.insert_job(&job, u32::MAX, now_ms()).await {
            Ok(InsertOutcome::Inserted(_)) => {}
            _ => panic!("cannot queue job {i}"),
        }
    }
    let started = Instant::now();
    let tasks: Vec<_> = (0..workers)
        .map(|w| {
            let store = store.clone();
            tokio::spawn(async move {
                let owner = format!("bench-worker-{w}");
                let mut latencies = Vec::new();
                let mut busy = 0_usize;
                loop {
                    let asked = Instant::now();
                    let claimed = match store
                        .claim_next(&owner, Duration::from_secs(60), now_ms())
                        .await
                    {
                        Ok(claimed) => claimed,
                        // A claim that waited past SQLite's busy timeout for the write lock: the
                        // server's worker loop goes round again, and so does this one, counted.
                        Err(error) if is_busy(&error) => {
                            busy += 1;
                            continue;
                        }
                        Err(error) => panic!("claim: {error:?}"),
                    };
                    let Some(job) = claimed else { break };
                    latencies.push(asked.elapsed());
                    let attempt = Attempt {
                        job_id: &job.row.id,
                        owner: &owner,
                        attempt: job.row.attempts,
                    };
                    let end = Finish {
                        status: JobStatus::Succeeded,
                        summary: None,
                        error: None,
                        message: "done",
                    };
                    loop {
                        match store.finish(attempt, &end, now_ms()).await {
                            Ok(finished) => break assert!(finished),
                            Err(error) if is_busy(&error) => busy += 1,
                            Err(error) => panic!("finish: {error:?}"),
                        }
                    }
                }
                (latencies, busy)
            })
        })
        .collect();
    let mut latencies = Vec::new();
    let mut busy = 0;
    for task in tasks {
        let (worker_latencies, worker_busy) = task.await.expect("a worker");
        latencies.extend(worker_latencies);
        busy += worker_busy;
    }
    let took = started.elapsed();
    assert_eq!(latencies.len(), jobs, "every job claimed once");
    latencies.sort();
    println!(
        "queue {label:<9} {jobs} jobs, {workers} workers: {:>7.0} claims/s (claim + finish)  \
         claim latency p50 {:>6.2} ms  p99 {:>6.2} ms  max {:>6.2} ms  busy retries {busy} \
         (seen by workers) + {} (inside the store's claim)",
        jobs as f64 / took.as_secs_f64(),
        ms(percentile(&latencies, 0.5)),
        ms(percentile(&latencies, 0.99)),
        ms(percentile(&latencies, 1.0)),
        store.busy_retries(),
    );
    store.close().await;
}

/// SQLite's "database is locked" (SQLITE_BUSY, code 5): a writer gave up waiting for the lock.
fn is_busy(error: &sqlx::Error) -> bool {
    error
        .as_database_error()
        .and_then(|e| e.code())
        .is_some_and(|code| code == "5")
}

async fn api_latency(label: &str, db: &Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(
        db,
        dir.path(),
        &["--workers", "2", "--threads-per-job", "1"],
    );
    let client = client();
    let mut ids = Vec::new();
    for _ in 0..6 {
        let job = submit(&client, &server, &json!({ "case": long_case(0.5) })).await;
        ids.push(job["id"].as_str().expect("id").to_string());
    }
    wait_for(&client, &server, &ids[0], Duration::from_secs(60), |j| {
        status(j) == "running"
    })
    .await;
    let mut detail = Vec::new();
    let mut list = Vec::new();
    for i in 0..400 {
        let id = &ids[i % ids.len()];
        let asked = Instant::now();
        let response = client
            .get(server.url(&format!("/v1/jobs/{id}")))
            .send()
            .await
            .expect("GET");
        let _ = response.bytes().await;
        detail.push(asked.elapsed());
        let asked = Instant::now();
        let response = client
            .get(server.url("/v1/jobs?limit=50"))
            .send()
            .await
            .expect("GET");
        let _ = response.bytes().await;
        list.push(asked.elapsed());
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let running = get_json(&client, &server, "/healthz").await;
    for (what, mut samples) in [
        ("GET /v1/jobs/{id}", detail),
        ("GET /v1/jobs?limit=50", list),
    ] {
        samples.sort();
        println!(
            "api   {label:<9} {what:<22} n={} while {} jobs run: p50 {:>6.2} ms  p99 {:>6.2} ms  max {:>6.2} ms",
            samples.len(),
            running["running"],
            ms(percentile(&samples, 0.5)),
            ms(percentile(&samples, 0.99)),
            ms(percentile(&samples, 1.0)),
        );
    }
}

#[tokio::main(flavor = "multi_thread")]
async fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let jobs: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(2000);
    let workers: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(8);
    let options = StoreOptions::default();

    let dir = tempfile::tempdir().expect("a temp dir");
    let sqlite = Store::open_with(&Database::File(dir.path().join("bench.db")), &options)
        .await
        .expect("SQLite opens");
    claims("sqlite", sqlite, jobs, workers).await;
    let url = postgres::fresh_database().await;
    let pg = Store::open_with(&Database::Url(url.clone()), &options)
        .await
        .expect("PostgreSQL opens");
    claims("postgres", pg, jobs, workers).await;

    api_latency("sqlite", &Db::Sqlite).await;
    api_latency("postgres", &Db::Postgres(postgres::fresh_database().await)).await;
}
