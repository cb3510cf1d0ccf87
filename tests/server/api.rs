//! The API's contract at its edges: every class of bad input gets its 4xx in the JSON error
//! shape, conditional GETs answer 304, saved cases and pagination work.

use crate::server_support;

use std::time::Duration;

use serde_json::{json, Value};
use server_support::*;

on_both_databases!(
    bad_requests_get_their_status_and_the_error_shape,
    a_full_queue_answers_429_and_a_running_job_cannot_be_deleted,
    etags_answer_304_and_saved_cases_page_newest_first,
);

async fn bad_requests_get_their_status_and_the_error_shape(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &["--max-body-bytes", "4096"]);
    let client = client();

    // 400: a body that is not JSON, an empty body, a bad query, a bad idempotency key.
    let response = client
        .post(server.url("/v1/jobs"))
        .header("content-type", "application/json")
        .body("{\"case\": {")
        .send()
        .await
        .expect("POST");
    let body = expect_error(response, 400, "invalid_json").await;
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap_or_default()
            .contains("line 1"),
        "{body}"
    );
    let response = client
        .post(server.url("/v1/cases/validate"))
        .send()
        .await
        .expect("POST");
    expect_error(response, 400, "invalid_json").await;
    for (path, code) in [
        ("/v1/jobs?limit=abc", "invalid_query"),
        ("/v1/jobs?status=done", "invalid_query"),
        ("/v1/jobs?cursor=zzz", "invalid_cursor"),
        // As the spec's patterns: an empty value is not "no filter".
        ("/v1/jobs?status=", "invalid_query"),
        ("/v1/jobs?status=queued,,running", "invalid_query"),
        ("/v1/cases?cursor=", "invalid_cursor"),
    ] {
        let response = client.get(server.url(path)).send().await.expect("GET");
        expect_error(response, 400, code).await;
    }
    let response = client
        .post(server.url("/v1/jobs"))
        .header("Idempotency-Key", "")
        .json(&json!({ "case": smoke_case() }))
        .send()
        .await
        .expect("POST");
    expect_error(response, 400, "invalid_idempotency_key").await;

    // 404: unknown jobs, cases, routes; the WebSocket endpoint of an unknown job.
    let missing = "00000000-0000-4000-8000-000000000000";
    for path in [
        format!("/v1/jobs/{missing}"),
        format!("/v1/jobs/{missing}/metrics"),
        format!("/v1/jobs/{missing}/frames"),
        format!("/v1/jobs/{missing}/frames/0"),
        format!("/v1/jobs/{missing}/progress"),
        format!("/v1/cases/{missing}"),
    ] {
        let response = client.get(server.url(&path)).send().await.expect("GET");
        expect_error(response, 404, "not_found").await;
    }
    let response = client
        .post(server.url(&format!("/v1/jobs/{missing}/cancel")))
        .send()
        .await
        .expect("POST");
    expect_error(response, 404, "not_found").await;
    let response = client
        .delete(server.url(&format!("/v1/jobs/{missing}")))
        .send()
        .await
        .expect("DELETE");
    expect_error(response, 404, "not_found").await;
    let response = client
        .get(server.url("/v2/nothing"))
        .send()
        .await
        .expect("GET");
    expect_error(response, 404, "route_not_found").await;
    let response = client
        .put(server.url("/v1/jobs"))
        .send()
        .await
        .expect("PUT");
    expect_error(response, 405, "method_not_allowed").await;
    let error =
        tokio_tungstenite::connect_async(format!("{}/v1/jobs/{missing}/progress", server.ws_base))
            .await
            .expect_err("no WebSocket for an unknown job");
    assert!(error.to_string().contains("404"), "{error}");

    // 413: a body over --max-body-bytes.
    let mut big = smoke_case();
    big["description"] = json!("x".repeat(8192));
    let response = client
        .post(server.url("/v1/jobs"))
        .json(&json!({ "case": big }))
        .send()
        .await
        .expect("POST");
    let body = expect_error(response, 413, "payload_too_large").await;
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap_or_default()
            .contains("4096"),
        "{body}"
    );

    // 422: every problem of an invalid case, each with its path under `case.`, plus the
    // submission's own fields.
    let mut bad = smoke_case();
    bad["inlets"][0]["direction"] = json!([0.0, 0.0]);
    bad["fluid"]
        .as_object_mut()
        .expect("fluid")
        .remove("density");
    bad["colour"] = json!("blue");
    let response = client
        .post(server.url("/v1/jobs"))
        .json(&json!({ "case": bad }))
        .send()
        .await
        .expect("POST");
    let body = expect_error(response, 422, "invalid_case").await;
    let paths: Vec<&str> = body["error"]["details"]
        .as_array()
        .expect("details")
        .iter()
        .filter_map(|d| d["path"].as_str())
        .collect();
    for wanted in [
        "case.inlets[0].direction",
        "case.fluid.density",
        "case.colour",
    ] {
        assert!(paths.contains(&wanted), "{wanted} missing from {paths:?}");
    }
    assert!(body["error"]["details"]
        .as_array()
        .expect("details")
        .iter()
        .all(|d| d["reason"].is_string()));
    let response = client
        .post(server.url("/v1/jobs"))
        .json(&json!({ "case": bad, "priority": "high", "threads": 0 }))
        .send()
        .await
        .expect("POST");
    let body = expect_error(response, 422, "invalid_request").await;
    let paths: Vec<&str> = body["error"]["details"]
        .as_array()
        .expect("details")
        .iter()
        .filter_map(|d| d["path"].as_str())
        .collect();
    for wanted in ["priority", "threads", "case.inlets[0].direction"] {
        assert!(paths.contains(&wanted), "{wanted} missing from {paths:?}");
    }
    // The validate endpoint's body is the case itself: paths are the case's own.
    let response = client
        .post(server.url("/v1/cases/validate"))
        .json(&bad)
        .send()
        .await
        .expect("POST");
    let body = expect_error(response, 422, "invalid_case").await;
    assert!(body["error"]["details"]
        .as_array()
        .expect("details")
        .iter()
        .any(|d| d["path"] == "inlets[0].direction"));
    let response = client
        .post(server.url("/v1/jobs"))
        .json(&json!({ "case_id": "no-such-case" }))
        .send()
        .await
        .expect("POST");
    let body = expect_error(response, 422, "invalid_request").await;
    assert_eq!(body["error"]["details"][0]["path"], "case_id");
    // A case over the server's particle limit.
    let limited = Server::start_with(&db, &dir.path().join("limited"), &["--max-particles", "10"]);
    let response = client
        .post(limited.url("/v1/cases/validate"))
        .json(&smoke_case())
        .send()
        .await
        .expect("POST");
    expect_error(response, 422, "invalid_case").await;
}

async fn a_full_queue_answers_429_and_a_running_job_cannot_be_deleted(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &["--max-queued-jobs", "1"]);
    let client = client();

    let first = submit(&client, &server, &json!({ "case": long_case(2.0) })).await;
    let first_id = first["id"].as_str().expect("id").to_string();
    wait_for(&client, &server, &first_id, Duration::from_secs(20), |j| {
        status(j) == "running"
    })
    .await;
    let second = submit(&client, &server, &json!({ "case": smoke_case() })).await;
    let second_id = second["id"].as_str().expect("id").to_string();
    let response = client
        .post(server.url("/v1/jobs"))
        .json(&json!({ "case": smoke_case() }))
        .send()
        .await
        .expect("POST");
    assert!(response.headers().get("retry-after").is_some());
    expect_error(response, 429, "queue_full").await;
    let health = get_json(&client, &server, "/healthz").await;
    assert_eq!(health["status"], "ok");
    assert_eq!(health["queued"], 1);
    assert_eq!(health["running"], 1);

    for id in [&first_id, &second_id] {
        let response = client
            .delete(server.url(&format!("/v1/jobs/{id}")))
            .send()
            .await
            .expect("DELETE");
        expect_error(response, 409, "conflict").await;
    }
    for id in [&second_id, &first_id] {
        client
            .post(server.url(&format!("/v1/jobs/{id}/cancel")))
            .send()
            .await
            .expect("cancel");
    }
    wait_for(&client, &server, &first_id, Duration::from_secs(5), |j| {
        status(j) == "cancelled"
    })
    .await;
    let frames_dir = server.data_dir.join("jobs").join(&first_id);
    assert!(frames_dir.exists());
    let response = client
        .delete(server.url(&format!("/v1/jobs/{first_id}")))
        .send()
        .await
        .expect("DELETE");
    assert_eq!(response.status().as_u16(), 204);
    assert!(!frames_dir.exists(), "the job's files are removed");
    let response = client
        .get(server.url(&format!("/v1/jobs/{first_id}")))
        .send()
        .await
        .expect("GET");
    expect_error(response, 404, "not_found").await;
    // With room in the queue again, submissions are accepted.
    submit(&client, &server, &json!({ "case": smoke_case() })).await;
}

async fn etags_answer_304_and_saved_cases_page_newest_first(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &[]);
    let client = client();

    // Validation: no warnings for a shared example, and the core's estimate.
    let validation = {
        let response = client
            .post(server.url("/v1/cases/validate"))
            .json(&smoke_case())
            .send()
            .await
            .expect("POST");
        assert_eq!(response.status().as_u16(), 200);
        response.json::<Value>().await.expect("JSON")
    };
    let estimate = &validation["estimate"];
    assert_eq!(validation["valid"], true);
    assert_eq!(validation["warnings"], json!([]), "{validation}");
    // The smoke jet's nozzle feeds all of its 480 particles within the run.
    assert_eq!(estimate["particles"]["peak"], 480, "{validation}");
    assert_eq!(estimate["threads"], 1, "{validation}");
    let dt = estimate["steps"]["dt"].as_f64().expect("dt");
    let steps = estimate["steps"]["steps"].as_f64().expect("steps");
    assert!(steps >= 0.15 / dt, "{validation}");
    assert!(estimate["wall_seconds"].as_f64().is_some_and(|s| s > 0.0));

    // Saved cases: three, then pages of two, newest first.
    let mut ids = Vec::new();
    for i in 0..3 {
        let mut case = smoke_case();
        case["name"] = json!(format!("saved-{i}"));
        let response = client
            .post(server.url("/v1/cases"))
            .json(&case)
            .send()
            .await
            .expect("POST");
        assert_eq!(response.status().as_u16(), 201);
        let location = response.headers()["location"]
            .to_str()
            .unwrap_or_default()
            .to_string();
        let saved: Value = response.json().await.expect("JSON");
        assert_eq!(
            location,
            format!("/v1/cases/{}", saved["id"].as_str().unwrap_or_default())
        );
        ids.push(saved["id"].as_str().expect("id").to_string());
    }
    let page = get_json(&client, &server, "/v1/cases?limit=2").await;
    let names: Vec<&str> = page["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .filter_map(|c| c["name"].as_str())
        .collect();
    assert_eq!(names, ["saved-2", "saved-1"]);
    let cursor = page["next_cursor"]
        .as_str()
        .expect("a next page")
        .to_string();
    let page = get_json(
        &client,
        &server,
        &format!("/v1/cases?limit=2&cursor={cursor}"),
    )
    .await;
    let names: Vec<&str> = page["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .filter_map(|c| c["name"].as_str())
        .collect();
    assert_eq!(names, ["saved-0"]);
    assert!(page["next_cursor"].is_null());
    let saved = get_json(&client, &server, &format!("/v1/cases/{}", ids[0])).await;
    assert_eq!(saved["case"]["name"], "saved-0");
    assert_eq!(saved["case"]["time"]["cfl"], 0.25);

    // A job from a saved case; cancel it at once so the test stays short.
    let job = submit(
        &client,
        &server,
        &json!({ "case_id": ids[1], "tags": ["from-saved"] }),
    )
    .await;
    let id = job["id"].as_str().expect("id").to_string();
    assert_eq!(job["case_id"], ids[1].as_str());
    assert_eq!(job["name"], "saved-1");
    client
        .post(server.url(&format!("/v1/jobs/{id}/cancel")))
        .send()
        .await
        .expect("cancel");
    wait_for(&client, &server, &id, Duration::from_secs(5), |j| {
        status(j) == "cancelled"
    })
    .await;

    // ETag and If-None-Match on the job list and on the job.
    for path in ["/v1/jobs".to_string(), format!("/v1/jobs/{id}")] {
        let response = client.get(server.url(&path)).send().await.expect("GET");
        assert_eq!(response.status().as_u16(), 200);
        let etag = response.headers()["etag"]
            .to_str()
            .expect("an ETag")
            .to_string();
        let response = client
            .get(server.url(&path))
            .header("If-None-Match", &etag)
            .send()
            .await
            .expect("GET");
        assert_eq!(response.status().as_u16(), 304, "{path}");
        assert_eq!(
            response.headers()["etag"].to_str().unwrap_or_default(),
            etag
        );
        assert!(response.text().await.expect("body").is_empty());
        let response = client
            .get(server.url(&path))
            .header("If-None-Match", "\"something-else\"")
            .send()
            .await
            .expect("GET");
        assert_eq!(response.status().as_u16(), 200);
    }
    // A change gives a new ETag.
    let before = client
        .get(server.url("/v1/jobs"))
        .send()
        .await
        .expect("GET")
        .headers()["etag"]
        .clone();
    let other = submit(&client, &server, &json!({ "case": smoke_case() })).await;
    let after = client
        .get(server.url("/v1/jobs"))
        .send()
        .await
        .expect("GET")
        .headers()["etag"]
        .clone();
    assert_ne!(before, after);
    let other_id = other["id"].as_str().unwrap_or_default();
    client
        .post(server.url(&format!("/v1/jobs/{other_id}/cancel")))
        .send()
        .await
        .expect("cancel");
}

/// Every response carries a request id (the client's own when it sent a sane one), and
/// `/metrics` counts requests by route template, with the queue by status.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn responses_carry_request_ids_and_metrics_count_them_by_route() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &[]);
    let client = client();
    let request_id = |response: &reqwest::Response| {
        response
            .headers()
            .get("x-request-id")
            .and_then(|v| v.to_str().ok())
            .unwrap_or_default()
            .to_string()
    };
    let echoed = client
        .get(server.url("/healthz"))
        .header("x-request-id", "trace-abc.123")
        .send()
        .await
        .expect("GET");
    assert_eq!(request_id(&echoed), "trace-abc.123");
    let replaced = client
        .get(server.url("/v1/jobs/no-such-job"))
        .header("x-request-id", "not a sane id")
        .send()
        .await
        .expect("GET");
    assert_eq!(replaced.status().as_u16(), 404);
    let id = request_id(&replaced);
    assert!(uuid::Uuid::parse_str(&id).is_ok(), "{id:?}");
    let response = client
        .get(server.url("/metrics"))
        .send()
        .await
        .expect("GET /metrics");
    assert!(response
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .is_some_and(|t| t.starts_with("text/plain; version=0.0.4")));
    let text = response.text().await.expect("text");
    for wanted in [
        "jetsph_http_request_duration_seconds_count{method=\"GET\",route=\"/v1/jobs/{id}\",status=\"404\"} 1",
        "jetsph_http_request_duration_seconds_count{method=\"GET\",route=\"/healthz\",status=\"200\"} 1",
        "jetsph_jobs{status=\"queued\"} 0",
        "jetsph_node_workers{node=\"jetsph-",
        "# TYPE jetsph_claim_busy_retries_total counter",
        "# TYPE jetsph_claim_duration_seconds histogram",
        "jetsph_claim_duration_seconds_count ",
    ] {
        assert!(text.contains(wanted), "no {wanted:?} in\n{text}");
    }
}
