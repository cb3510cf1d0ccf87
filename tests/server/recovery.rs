//! Nothing is lost when the server dies: kill -9 during a run, restart on the same data
//! directory, and the job runs again from the start and completes; a finished job's record,
//! metrics and frames survive restarts; SIGTERM hands a running job back to the queue.

use crate::server_support;

use std::time::Duration;

use serde_json::{json, Value};
use server_support::*;

on_both_databases!(
    a_job_interrupted_by_kill_9_runs_again_after_a_restart,
    sigterm_hands_a_running_job_back_to_the_queue,
);

async fn a_job_interrupted_by_kill_9_runs_again_after_a_restart(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let client = client();
    let mut server = Server::start_with(&db, dir.path(), &[]);
    let job = submit(
        &client,
        &server,
        &json!({ "case": smoke_case(), "tags": ["crash"] }),
    )
    .await;
    let id = job["id"].as_str().expect("id").to_string();
    // Kill it once the run has made progress and written samples and a frame.
    wait_for(&client, &server, &id, Duration::from_secs(20), |j| {
        status(j) == "running" && j["progress"].as_f64().is_some_and(|p| p > 0.4)
    })
    .await;
    let partial = get_json(&client, &server, &format!("/v1/jobs/{id}/metrics")).await;
    assert!(
        !partial["time"].as_array().expect("times").is_empty(),
        "samples are recorded while it runs"
    );
    server.kill9();

    let server = Server::start_with(&db, dir.path(), &[]);
    let job = wait_for(&client, &server, &id, Duration::from_secs(60), |j| {
        status(j) == "succeeded"
    })
    .await;
    assert_eq!(job["attempts"], 2, "{job}");
    let history: Vec<&str> = job["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter_map(|e| e["status"].as_str())
        .collect();
    assert_eq!(
        history,
        ["queued", "running", "queued", "running", "succeeded"],
        "{job}"
    );

    // The first attempt's samples and frames were cleared: one clean series, four frames.
    let metrics = get_json(&client, &server, &format!("/v1/jobs/{id}/metrics")).await;
    let times: Vec<f64> = metrics["time"]
        .as_array()
        .expect("times")
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    assert!(
        times.windows(2).all(|w| w[0] < w[1]),
        "a clean series: {times:?}"
    );
    assert!(
        times.first().is_some_and(|t| *t == 0.0) && times.last().is_some_and(|t| *t > 0.14),
        "{times:?}"
    );
    let frames = get_json(&client, &server, &format!("/v1/jobs/{id}/frames")).await;
    assert_eq!(
        frames["frames"].as_array().map(Vec::len),
        Some(4),
        "{frames}"
    );

    // The finished job survives another kill -9 and restart: record, metrics, frames.
    let mut server = server;
    server.kill9();
    let server = Server::start_with(&db, dir.path(), &[]);
    let again = get_json(&client, &server, &format!("/v1/jobs/{id}")).await;
    assert_eq!(status(&again), "succeeded");
    assert_eq!(again["summary"], job["summary"]);
    let metrics_again = get_json(&client, &server, &format!("/v1/jobs/{id}/metrics")).await;
    assert_eq!(metrics_again, metrics);
    let response = client
        .get(server.url(&format!("/v1/jobs/{id}/frames/2?format=vtu")))
        .send()
        .await
        .expect("GET frame");
    assert_eq!(response.status().as_u16(), 200);
    assert!(response.text().await.expect("VTU").contains("<VTKFile"));
}

async fn sigterm_hands_a_running_job_back_to_the_queue(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let client = client();
    let mut server = Server::start_with(&db, dir.path(), &[]);
    let job = submit(&client, &server, &json!({ "case": smoke_case() })).await;
    let id = job["id"].as_str().expect("id").to_string();
    wait_for(&client, &server, &id, Duration::from_secs(20), |j| {
        status(j) == "running" && j["step"].as_u64().is_some_and(|s| s > 0)
    })
    .await;
    assert!(
        server.terminate(Duration::from_secs(10)),
        "the server exits cleanly on SIGTERM"
    );

    let server = Server::start_with(&db, dir.path(), &[]);
    let job = wait_for(&client, &server, &id, Duration::from_secs(30), |j| {
        status(j) == "succeeded"
    })
    .await;
    // The interrupted attempt does not count against the job.
    assert_eq!(job["attempts"], 1, "{job}");
}
