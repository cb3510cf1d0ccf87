//! The real server and the real solver: run the smoke case while watching its WebSocket, read
//! its metrics and frames, cancel jobs, and resubmit with an idempotency key.

use crate::server_support;

use std::time::{Duration, Instant};

use serde_json::{json, Value};
use server_support::*;

on_both_databases!(
    smoke_job_streams_progress_then_serves_metrics_and_frames,
    cancel_a_queued_job_at_once_and_a_running_one_within_a_second,
    an_idempotency_key_makes_a_retry_return_the_first_job,
);

async fn smoke_job_streams_progress_then_serves_metrics_and_frames(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &[]);
    let client = client();

    let response = client
        .post(server.url("/v1/jobs"))
        .json(&json!({ "case": smoke_case(), "tags": ["smoke", "ci"], "priority": 5 }))
        .send()
        .await
        .expect("POST /v1/jobs");
    assert_eq!(response.status().as_u16(), 202);
    let location = response
        .headers()
        .get("location")
        .and_then(|v| v.to_str().ok())
        .expect("a Location header")
        .to_string();
    let job: Value = response.json().await.expect("JSON");
    let id = job["id"].as_str().expect("an id").to_string();
    assert_eq!(location, format!("/v1/jobs/{id}"));
    assert!(["queued", "running"].contains(&status(&job)), "{job}");
    assert_eq!(job["case"]["name"], "smoke-jet-2d");
    // The frozen case has the defaults filled in.
    assert_eq!(job["case"]["time"]["cfl"], 0.25);
    assert_eq!(job["tags"], json!(["smoke", "ci"]));

    let messages = watch_to_end(&server, &id, Duration::from_secs(60)).await;
    assert!(messages.len() >= 3, "{messages:?}");
    let (_, first) = &messages[0];
    assert!(
        ["state", "progress"].contains(&first["type"].as_str().unwrap_or_default()),
        "{first}"
    );
    let (_, last) = messages.last().expect("a final message");
    assert_eq!(last["type"], "final", "{last}");
    assert_eq!(last["status"], "succeeded", "{last}\n{}", server.log());
    assert!(
        last["progress"].as_f64().is_some_and(|p| p >= 0.999),
        "{last}"
    );

    // While running: at least two messages a second, each with the run's state.
    let running: Vec<&(Instant, Value)> = messages
        .iter()
        .filter(|(_, m)| m["status"] == "running" && m["type"] == "progress")
        .collect();
    assert!(running.len() >= 4, "only {} running events", running.len());
    let span = running.last().map(|(t, _)| *t).unwrap_or_else(Instant::now) - running[0].0;
    let rate = (running.len() - 1) as f64 / span.as_secs_f64().max(1e-3);
    assert!(rate >= 2.0, "{rate:.1} events/s over {span:?}");
    let mut gaps = running.windows(2).map(|w| w[1].0 - w[0].0);
    assert!(
        gaps.all(|gap| gap < Duration::from_millis(600)),
        "a gap over 600 ms between events"
    );
    let sample = &running[running.len() / 2].1;
    for field in [
        "step",
        "time",
        "dt",
        "particles",
        "progress",
        "eta_seconds",
        "end_time",
    ] {
        assert!(sample[field].is_number(), "{field} in {sample}");
    }
    assert!(sample["gauges"].get("fountain").is_some(), "{sample}");
    let steps: Vec<u64> = running
        .iter()
        .filter_map(|(_, m)| m["step"].as_u64())
        .collect();
    assert!(
        steps.windows(2).all(|w| w[0] <= w[1]),
        "steps go backwards: {steps:?}"
    );

    let job = get_json(&client, &server, &format!("/v1/jobs/{id}")).await;
    assert_eq!(status(&job), "succeeded");
    assert_eq!(job["attempts"], 1);
    assert_eq!(job["summary"]["status"], "completed");
    assert!(
        job["summary"]["gauges"]["fountain"]["max"]
            .as_f64()
            .is_some_and(|h| h > 0.0),
        "{job}"
    );
    assert!(job["finished_at"].is_string() && job["started_at"].is_string());
    let history: Vec<&str> = job["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter_map(|e| e["status"].as_str())
        .collect();
    assert_eq!(history, ["queued", "running", "succeeded"]);

    // Metrics as JSON ...
    let metrics = get_json(&client, &server, &format!("/v1/jobs/{id}/metrics")).await;
    assert_eq!(metrics["columns"], json!(["fountain"]));
    let times = metrics["time"].as_array().expect("times");
    assert!(times.len() >= 10, "{} samples", times.len());
    assert_eq!(
        metrics["series"]["fountain"].as_array().map(Vec::len),
        Some(times.len())
    );
    let t: Vec<f64> = times.iter().filter_map(Value::as_f64).collect();
    assert!(
        t.windows(2).all(|w| w[0] < w[1]),
        "sample times not increasing"
    );
    assert!(
        metrics["summary"]["fountain"]["max"].is_number(),
        "{metrics}"
    );
    // ... and as CSV.
    let response = client
        .get(server.url(&format!("/v1/jobs/{id}/metrics?format=csv")))
        .send()
        .await
        .expect("GET metrics csv");
    assert_eq!(response.status().as_u16(), 200);
    assert!(response.headers()["content-type"]
        .to_str()
        .unwrap_or_default()
        .starts_with("text/csv"));
    let csv = response.text().await.expect("CSV");
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("time,fountain"));
    assert_eq!(lines.count(), times.len());

    // Frames: the list, then each file in both formats.
    let frames = get_json(&client, &server, &format!("/v1/jobs/{id}/frames")).await;
    let list = frames["frames"].as_array().expect("frames");
    assert_eq!(list.len(), 4, "{frames}");
    assert_eq!(list[3]["index"], 3);
    assert!(list[3]["particles"].as_u64().is_some_and(|p| p > 100));
    let response = client
        .get(server.url(&format!("/v1/jobs/{id}/frames/3?format=vtu")))
        .send()
        .await
        .expect("GET frame vtu");
    assert_eq!(response.status().as_u16(), 200);
    assert!(response.headers()["content-type"]
        .to_str()
        .unwrap_or_default()
        .contains("xml"));
    let vtu = response.text().await.expect("VTU");
    assert!(
        vtu.contains("<VTKFile") && vtu.contains("UnstructuredGrid"),
        "{}",
        &vtu[..vtu.len().min(200)]
    );
    let response = client
        .get(server.url(&format!("/v1/jobs/{id}/frames/3?format=csv")))
        .send()
        .await
        .expect("GET frame csv");
    assert_eq!(response.status().as_u16(), 200);
    assert!(response.headers()["content-type"]
        .to_str()
        .unwrap_or_default()
        .starts_with("text/csv"));
    let rows = response.text().await.expect("CSV").lines().count();
    assert!(rows > 100, "{rows} rows");
    let response = client
        .get(server.url(&format!("/v1/jobs/{id}/frames/9")))
        .send()
        .await
        .expect("GET missing frame");
    expect_error(response, 404, "not_found").await;

    // A watcher of a finished job gets its final state, then the close.
    let again = watch_to_end(&server, &id, Duration::from_secs(5)).await;
    assert_eq!(again.len(), 1, "{again:?}");
    assert_eq!(again[0].1["type"], "final");
    assert_eq!(again[0].1["status"], "succeeded");

    // The tag filter finds it; another tag does not.
    let tagged = get_json(&client, &server, "/v1/jobs?tag=smoke&status=succeeded").await;
    assert_eq!(tagged["jobs"].as_array().map(Vec::len), Some(1));
    let other = get_json(&client, &server, "/v1/jobs?tag=nothing").await;
    assert_eq!(other["jobs"].as_array().map(Vec::len), Some(0));
}

async fn cancel_a_queued_job_at_once_and_a_running_one_within_a_second(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &[]);
    let client = client();

    let running = submit(&client, &server, &json!({ "case": long_case(2.0) })).await;
    let running_id = running["id"].as_str().expect("id").to_string();
    wait_for(
        &client,
        &server,
        &running_id,
        Duration::from_secs(20),
        |j| status(j) == "running" && j["step"].as_u64().is_some_and(|s| s > 0),
    )
    .await;
    let queued = submit(&client, &server, &json!({ "case": smoke_case() })).await;
    let queued_id = queued["id"].as_str().expect("id").to_string();
    assert_eq!(status(&queued), "queued");
    assert_eq!(queued["queue_position"], 1);

    // A watcher of the queued job sees it queued, then its cancellation, then the close.
    let watcher = {
        let ws_server_base = server.ws_base.clone();
        let id = queued_id.clone();
        tokio::spawn(async move {
            let url = format!("{ws_server_base}/v1/jobs/{id}/progress");
            let (socket, _) = tokio_tungstenite::connect_async(&url)
                .await
                .expect("connect");
            use futures_util::StreamExt;
            let messages: Vec<_> = socket
                .filter_map(|m| async move {
                    match m {
                        Ok(tokio_tungstenite::tungstenite::Message::Text(t)) => {
                            serde_json::from_str::<Value>(t.as_str()).ok()
                        }
                        _ => None,
                    }
                })
                .collect()
                .await;
            messages
        })
    };
    tokio::time::sleep(Duration::from_millis(300)).await;

    let response = client
        .post(server.url(&format!("/v1/jobs/{queued_id}/cancel")))
        .send()
        .await
        .expect("cancel queued");
    assert_eq!(response.status().as_u16(), 200);
    let cancelled: Value = response.json().await.expect("JSON");
    assert_eq!(
        status(&cancelled),
        "cancelled",
        "a queued job is cancelled at once"
    );
    let seen = tokio::time::timeout(Duration::from_secs(5), watcher)
        .await
        .expect("the queued job's watcher closes")
        .expect("the watcher task");
    assert_eq!(
        seen.first().map(|m| m["status"].clone()),
        Some(json!("queued")),
        "{seen:?}"
    );
    assert_eq!(
        seen.last().map(|m| m["status"].clone()),
        Some(json!("cancelled")),
        "{seen:?}"
    );

    let asked = Instant::now();
    let response = client
        .post(server.url(&format!("/v1/jobs/{running_id}/cancel")))
        .send()
        .await
        .expect("cancel running");
    assert_eq!(response.status().as_u16(), 202);
    let job: Value = response.json().await.expect("JSON");
    assert!(["cancelling", "cancelled"].contains(&status(&job)), "{job}");
    let job = wait_for(&client, &server, &running_id, Duration::from_secs(5), |j| {
        status(j) == "cancelled"
    })
    .await;
    let took = asked.elapsed();
    assert!(
        took < Duration::from_secs(1),
        "the running job took {took:?} to stop"
    );
    assert!(job["progress"].as_f64().is_some_and(|p| p < 1.0), "{job}");
    assert_eq!(job["summary"]["status"], "cancelled");

    // Cancel is idempotent.
    for id in [&running_id, &queued_id] {
        let response = client
            .post(server.url(&format!("/v1/jobs/{id}/cancel")))
            .send()
            .await
            .expect("cancel again");
        assert_eq!(response.status().as_u16(), 200);
        let job: Value = response.json().await.expect("JSON");
        assert_eq!(status(&job), "cancelled");
    }
    // The worker is free again: the next job runs.
    let next = submit(
        &client,
        &server,
        &json!({ "case": smoke_case(), "max_wall_seconds": 60 }),
    )
    .await;
    let next_id = next["id"].as_str().expect("id").to_string();
    wait_for(&client, &server, &next_id, Duration::from_secs(10), |j| {
        status(j) != "queued"
    })
    .await;
    client
        .post(server.url(&format!("/v1/jobs/{next_id}/cancel")))
        .send()
        .await
        .expect("cancel");
}

async fn an_idempotency_key_makes_a_retry_return_the_first_job(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &[]);
    let client = client();
    let body = json!({ "case": smoke_case(), "tags": ["retry"] });

    let mut ids = Vec::new();
    for attempt in 0..3 {
        let response = client
            .post(server.url("/v1/jobs"))
            .header("Idempotency-Key", "submit-7f3a")
            .json(&body)
            .send()
            .await
            .expect("POST");
        assert_eq!(response.status().as_u16(), 202);
        let replayed = response.headers().get("idempotent-replayed").is_some();
        assert_eq!(replayed, attempt > 0);
        let job: Value = response.json().await.expect("JSON");
        ids.push(job["id"].as_str().expect("id").to_string());
    }
    assert!(ids.iter().all(|id| id == &ids[0]), "{ids:?}");
    let listed = get_json(&client, &server, "/v1/jobs?tag=retry").await;
    assert_eq!(listed["jobs"].as_array().map(Vec::len), Some(1), "{listed}");

    // The same key with a different request is refused, not silently mapped to the first job.
    let mut other = body.clone();
    other["priority"] = json!(3);
    let response = client
        .post(server.url("/v1/jobs"))
        .header("Idempotency-Key", "submit-7f3a")
        .json(&other)
        .send()
        .await
        .expect("POST");
    expect_error(response, 422, "idempotency_key_reused").await;

    // A new key makes a new job.
    let response = client
        .post(server.url("/v1/jobs"))
        .header("Idempotency-Key", "submit-7f3b")
        .json(&body)
        .send()
        .await
        .expect("POST");
    assert_eq!(response.status().as_u16(), 202);
    let job: Value = response.json().await.expect("JSON");
    assert_ne!(job["id"].as_str(), Some(ids[0].as_str()));
    for id in [ids[0].as_str(), job["id"].as_str().unwrap_or_default()] {
        client
            .post(server.url(&format!("/v1/jobs/{id}/cancel")))
            .send()
            .await
            .expect("cancel");
    }
}
