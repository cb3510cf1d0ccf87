//! Per-tenant quotas and fair share through real HTTP: a tenant over each quota gets 429 with
//! `Retry-After` and the quota's name while another tenant goes on unaffected; the claim
//! never runs more of a tenant's jobs than its running-jobs quota; and one worker shared by
//! two tenants alternates between them instead of draining the older backlog first.

use crate::server_support;

use std::time::Duration;

use serde_json::{json, Value};
use server_support::*;

/// Asserts a 429 over `quota` and returns its body.
async fn over(response: reqwest::Response, quota: &str) -> Value {
    let retry_after = response
        .headers()
        .get("retry-after")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u32>().ok());
    let body = expect_error(response, 429, "quota_exceeded").await;
    assert!(retry_after.is_some_and(|s| s > 0), "no Retry-After: {body}");
    assert_eq!(
        body["error"]["details"][0]["path"],
        format!("quota.{quota}"),
        "{body}"
    );
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap_or_default()
            .contains(quota),
        "{body}"
    );
    body
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tenant_over_each_quota_gets_429_naming_it_and_others_are_unaffected() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let d = dir.path();
    // running_jobs=0 keeps a tenant's jobs queued, so that its queue can fill.
    let queue = create_token(
        d,
        "queue",
        "t-queue",
        "read,submit",
        "queued_jobs=2,running_jobs=0",
    );
    let particles = create_token(
        d,
        "particles",
        "t-particles",
        "read,submit",
        "particles_per_job=10",
    );
    let wall = create_token(
        d,
        "wall",
        "t-wall",
        "read,submit",
        "wall_seconds_per_job=30,running_jobs=0",
    );
    let bytes = create_token(d, "bytes", "t-bytes", "read,submit", "stored_bytes=6K");
    let free = create_token(d, "free", "t-free", "read,submit", "");
    let server = Server::start(d, &[]);
    let job = json!({ "case": quick_case(0.01) });

    // queued_jobs: two fit, the third does not, and neither does a sweep of one.
    let queue = bearer_client(&queue);
    for _ in 0..2 {
        assert_eq!(post(&queue, &server, "/v1/jobs", &job).await.status(), 202);
    }
    over(post(&queue, &server, "/v1/jobs", &job).await, "queued_jobs").await;
    let sweep =
        json!({"case": quick_case(0.01), "parameter": "fluid.sound_speed", "values": [20.0]});
    over(
        post(&queue, &server, "/v1/sweeps", &sweep).await,
        "queued_jobs",
    )
    .await;
    let listed = get_json(&queue, &server, "/v1/jobs").await;
    assert_eq!(
        listed["jobs"].as_array().map(Vec::len),
        Some(2),
        "nothing more was queued"
    );

    // particles_per_job: the quick smoke jet holds a few dozen particles, more than 10.
    let particles = bearer_client(&particles);
    let body = over(
        post(&particles, &server, "/v1/jobs", &job).await,
        "particles_per_job",
    )
    .await;
    assert!(body.to_string().contains("estimated at"), "{body}");

    // wall_seconds_per_job: asking for more is refused; asking for nothing gets the quota.
    let wall = bearer_client(&wall);
    let long = json!({ "case": quick_case(0.01), "max_wall_seconds": 100 });
    over(
        post(&wall, &server, "/v1/jobs", &long).await,
        "wall_seconds_per_job",
    )
    .await;
    let response = post(&wall, &server, "/v1/jobs", &job).await;
    assert_eq!(response.status(), 202);
    let accepted: Value = response.json().await.expect("JSON");
    assert_eq!(accepted["max_wall_seconds"], 30.0);

    // stored_bytes: saved cases (a few KB each) and jobs (their output budget) count.
    let bytes = bearer_client(&bytes);
    over(
        post(&bytes, &server, "/v1/jobs", &job).await,
        "stored_bytes",
    )
    .await;
    let mut saved = 0;
    loop {
        let response = post(&bytes, &server, "/v1/cases", &quick_case(0.01)).await;
        if response.status() == 429 {
            over(response, "stored_bytes").await;
            break;
        }
        assert_eq!(response.status(), 201);
        saved += 1;
        assert!(saved < 10, "6K held {saved} cases");
    }
    assert!(saved >= 1, "not even one case fitted");

    // The tenant without quotas is unaffected: its job runs and finishes, while the queue
    // tenant's jobs wait (running_jobs=0).
    let free = bearer_client(&free);
    let mine = submit(&free, &server, &job).await;
    let id = mine["id"].as_str().expect("an id");
    wait_for(&free, &server, id, Duration::from_secs(60), |j| {
        status(j) == "succeeded"
    })
    .await;
    let waiting = get_json(&queue, &server, "/v1/jobs?status=queued").await;
    assert_eq!(waiting["jobs"].as_array().map(Vec::len), Some(2));
}

/// `started_at` of a job, once it has finished.
async fn finished(client: &reqwest::Client, server: &Server, id: &str) -> Value {
    wait_for(client, server, id, Duration::from_secs(120), |j| {
        status(j) == "succeeded"
    })
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_worker_alternates_between_two_tenants() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let big = bearer_client(&create_token(dir.path(), "big", "big", "read,submit", ""));
    let small = bearer_client(&create_token(
        dir.path(),
        "small",
        "small",
        "read,submit",
        "",
    ));
    let server = Server::start(dir.path(), &["--workers", "1"]);
    let job = json!({ "case": quick_case(0.02) });
    let mut backlog = Vec::new();
    for _ in 0..3 {
        let queued = submit(&big, &server, &job).await;
        backlog.push(queued["id"].as_str().expect("an id").to_string());
    }
    // The small tenant's one job comes after the whole backlog...
    let one = submit(&small, &server, &job).await;
    let one = one["id"].as_str().expect("an id").to_string();
    // ...and is told so: it runs second.
    let queued = get_json(&small, &server, &format!("/v1/jobs/{one}")).await;
    if status(&queued) == "queued" {
        assert!(
            queued["queue_position"].as_i64().is_some_and(|p| p <= 2),
            "{queued}"
        );
    }
    let mut starts = Vec::new();
    for id in &backlog {
        let done = finished(&big, &server, id).await;
        starts.push(done["started_at"].as_str().expect("a start").to_string());
    }
    let done = finished(&small, &server, &one).await;
    let small_start = done["started_at"].as_str().expect("a start").to_string();
    // RFC 3339 times of one clock compare as text.
    assert!(
        small_start < starts[1],
        "the small tenant's job started at {small_start}, after the big tenant's second \
         ({starts:?})"
    );
    assert!(starts[0] < small_start);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_running_jobs_quota_holds_at_the_claim() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let capped = bearer_client(&create_token(
        dir.path(),
        "capped",
        "capped",
        "read,submit",
        "running_jobs=1",
    ));
    let other = bearer_client(&create_token(
        dir.path(),
        "other",
        "other",
        "read,submit",
        "",
    ));
    let server = Server::start(dir.path(), &["--workers", "2"]);
    let job = json!({ "case": quick_case(0.02) });
    let first = submit(&capped, &server, &job).await;
    let second = submit(&capped, &server, &job).await;
    let theirs = submit(&other, &server, &job).await;
    let id = |v: &Value| v["id"].as_str().expect("an id").to_string();
    let (first, second, theirs) = (id(&first), id(&second), id(&theirs));
    let first = finished(&capped, &server, &first).await;
    let second = finished(&capped, &server, &second).await;
    let theirs = finished(&other, &server, &theirs).await;
    let at = |v: &Value, key: &str| v[key].as_str().expect("a time").to_string();
    // The capped tenant's second job waited for its first, while the other tenant's job ran
    // on the second worker.
    assert!(
        at(&second, "started_at") >= at(&first, "finished_at"),
        "capped jobs overlapped: {first}\n{second}"
    );
    assert!(
        at(&theirs, "started_at") < at(&first, "finished_at"),
        "{theirs}\n{first}"
    );
}
