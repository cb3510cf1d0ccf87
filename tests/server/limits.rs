//! Limits that hold, through real HTTP: caps on what a job may write (frames, samples,
//! gauges, bytes) refused at submission with the JSON path to change; the disk floor (507);
//! a wall-time limit over the whole job; retention and DELETE of cases and sweeps; paged and
//! streamed gauge series; WebSockets capped per tenant and in all, with a small inbound limit;
//! pictures drawn a few at a time; a request's body and a client's headers that come too
//! slowly cut off.

use crate::server_support;

use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use server_support::*;
use tokio_tungstenite::tungstenite::Message;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn what_a_job_would_write_is_capped_at_submission_with_the_path_to_change() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(
        dir.path(),
        &[
            "--max-frames",
            "20",
            "--max-samples",
            "100",
            "--max-gauges",
            "1",
        ],
    );
    let http = client();
    // A frame (and a sample) on every step: the intervals' floors.
    let mut every_step = quick_case(0.1);
    every_step["time"]["output_interval"] = json!(1e-6);
    every_step["time"]["sample_interval"] = json!(1e-6);
    let mut gauges = quick_case(0.1);
    gauges["gauges"] = json!([
        {"name": "a", "type": "fountain_height", "wall": 0, "inlet": 0},
        {"name": "b", "type": "fountain_height", "wall": 0, "inlet": 0},
    ]);
    let response = post(&http, &server, "/v1/jobs", &json!({ "case": every_step })).await;
    let body = expect_error(response, 422, "invalid_case").await;
    assert_eq!(
        paths(&body),
        ["case.time.output_interval", "case.time.sample_interval"]
    );
    assert!(body.to_string().contains("allows 20 per job"), "{body}");
    let response = post(&http, &server, "/v1/cases/validate", &gauges).await;
    let body = expect_error(response, 422, "invalid_case").await;
    assert_eq!(paths(&body), ["gauges"]);
    // A template names the parameter that sets it.
    let response = post(
        &http,
        &server,
        "/v1/jobs",
        &json!({"template": "plane_jet", "parameters": {"frames": 500, "particles_across": 3}}),
    )
    .await;
    let body = expect_error(response, 422, "invalid_request").await;
    assert!(
        paths(&body).contains(&"parameters.frames".to_string()),
        "{body}"
    );
    // Within the caps it is accepted.
    let response = post(
        &http,
        &server,
        "/v1/jobs",
        &json!({ "case": quick_case(0.01) }),
    )
    .await;
    assert_eq!(response.status(), 202);

    // Output bytes: the smoke jet's frames are far over 10 KB.
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &["--max-output-bytes", "10K"]);
    let response = post(
        &http,
        &server,
        "/v1/jobs",
        &json!({ "case": quick_case(0.1) }),
    )
    .await;
    let body = expect_error(response, 422, "invalid_case").await;
    assert_eq!(paths(&body), ["case.time.output_interval"]);
    assert!(body.to_string().contains("write fewer frames"), "{body}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn below_the_disk_floor_new_work_is_refused_with_507() {
    let dir = tempfile::tempdir().expect("a temp dir");
    // No disk here has a thousand terabytes free.
    let server = Server::start(dir.path(), &["--min-free-bytes", "1000T"]);
    let http = client();
    let sweep =
        json!({"case": quick_case(0.01), "parameter": "fluid.sound_speed", "values": [20.0]});
    for (path, body) in [
        ("/v1/jobs", json!({ "case": quick_case(0.01) })),
        ("/v1/cases", quick_case(0.01)),
        ("/v1/sweeps", sweep),
    ] {
        let response = post(&http, &server, path, &body).await;
        assert!(response.headers().contains_key("retry-after"));
        let body = expect_error(response, 507, "insufficient_storage").await;
        assert!(body.to_string().contains("below its floor"), "{body}");
    }
    // Reading goes on.
    let jobs = get_json(&http, &server, "/v1/jobs").await;
    assert_eq!(jobs["jobs"], json!([]));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_wall_time_limit_covers_the_whole_job() {
    let dir = tempfile::tempdir().expect("a temp dir");
    // Writing the first frame takes 4 s (the test builds' failpoint stalls there): a run whose
    // stepping is estimated well inside its 2 s limit, and so accepted, still ends at the
    // limit, since the limit counts the writes too.
    let server = Server::start_role_env(
        "serve",
        dir.path(),
        &[],
        &[(
            "JETSPH_FAILPOINT".to_string(),
            "frame_written:stall=4".to_string(),
        )],
    );
    let http = client();
    let started = Instant::now();
    let job = submit(
        &http,
        &server,
        &json!({ "case": quick_case(0.01), "max_wall_seconds": 2 }),
    )
    .await;
    assert!(
        job["estimate"]["wall_seconds"]
            .as_f64()
            .is_some_and(|s| s < 1.0),
        "{job}"
    );
    let id = job["id"].as_str().expect("an id");
    let done = wait_for(&http, &server, id, Duration::from_secs(30), |j| {
        status(j) == "failed"
    })
    .await;
    let error = done["error"].as_str().unwrap_or_default();
    assert!(error.contains("wall-time limit of 2 s"), "{done}");
    assert!(error.contains("stepping and writing"), "{done}");
    assert!(started.elapsed() < Duration::from_secs(15));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cases_and_sweeps_are_deleted_and_retention_removes_old_results() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let mut server = Server::start(dir.path(), &[]);
    let http = client();
    // DELETE a saved case: 204, then 404; a job that ran it keeps its own copy.
    let saved: Value = post(&http, &server, "/v1/cases", &quick_case(0.01))
        .await
        .json()
        .await
        .expect("JSON");
    let case_id = saved["id"].as_str().expect("an id").to_string();
    let job = submit(&http, &server, &json!({ "case_id": case_id })).await;
    let job_id = job["id"].as_str().expect("an id").to_string();
    let case_path = format!("/v1/cases/{case_id}");
    let response = http
        .delete(server.url(&case_path))
        .send()
        .await
        .expect("DELETE");
    assert_eq!(response.status(), 204);
    let response = http.get(server.url(&case_path)).send().await.expect("GET");
    expect_error(response, 404, "not_found").await;
    let done = wait_for(&http, &server, &job_id, Duration::from_secs(60), |j| {
        status(j) == "succeeded"
    })
    .await;
    assert_eq!(done["case"]["name"], "smoke-jet-2d");

    // DELETE a sweep: 409 while a job of it runs, then 204 with its jobs and files gone.
    let sweep: Value = post(
        &http,
        &server,
        "/v1/sweeps",
        &json!({"case": long_case(5.0), "parameter": "fluid.sound_speed", "values": [20.0, 25.0]}),
    )
    .await
    .json()
    .await
    .expect("JSON");
    let sweep_id = sweep["id"].as_str().expect("an id").to_string();
    let sweep_path = format!("/v1/sweeps/{sweep_id}");
    let response = http
        .delete(server.url(&sweep_path))
        .send()
        .await
        .expect("DELETE");
    expect_error(response, 409, "conflict").await;
    let response = post(&http, &server, &format!("{sweep_path}/cancel"), &json!({})).await;
    assert!(response.status().is_success());
    let table = get_json(&http, &server, &sweep_path).await;
    let sweep_jobs: Vec<String> = table["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| r["job_id"].as_str().expect("a job").to_string())
        .collect();
    for id in &sweep_jobs {
        wait_for(&http, &server, id, Duration::from_secs(30), |j| {
            status(j) == "cancelled"
        })
        .await;
    }
    let response = http
        .delete(server.url(&sweep_path))
        .send()
        .await
        .expect("DELETE");
    assert_eq!(response.status(), 204);
    for path in std::iter::once(sweep_path.clone())
        .chain(sweep_jobs.iter().map(|id| format!("/v1/jobs/{id}")))
    {
        let response = http.get(server.url(&path)).send().await.expect("GET");
        assert_eq!(response.status(), 404, "{path}");
    }
    for id in &sweep_jobs {
        assert!(
            !server.data_dir.join("jobs").join(id).exists(),
            "files of {id} remain"
        );
    }

    // Retention: a restart with a retention of about a second removes the finished job and
    // its folder (retention runs at start-up, then every ten minutes).
    assert!(server.data_dir.join("jobs").join(&job_id).exists());
    assert!(server.terminate(Duration::from_secs(30)));
    std::thread::sleep(Duration::from_millis(1500));
    let server = Server::start(dir.path(), &["--retention-days", "0.00001"]);
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let response = http
            .get(server.url(&format!("/v1/jobs/{job_id}")))
            .send()
            .await
            .expect("GET");
        // The row goes first and the folder just after it (`services::retention`), so the
        // API may answer 404 a moment before the files are gone: wait for both.
        let folder = server.data_dir.join("jobs").join(&job_id);
        if response.status() == 404 && !folder.exists() {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "retention did not remove the job (status {}, folder left: {})",
            response.status(),
            folder.exists()
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gauge_series_are_paged_and_streamed() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    let mut case = quick_case(0.02);
    case["time"]["sample_interval"] = json!(0.0005);
    let job = submit(&http, &server, &json!({ "case": case })).await;
    let id = job["id"].as_str().expect("an id").to_string();
    wait_for(&http, &server, &id, Duration::from_secs(60), |j| {
        status(j) == "succeeded"
    })
    .await;
    let all = get_json(&http, &server, &format!("/v1/jobs/{id}/metrics")).await;
    let times: Vec<f64> = serde_json::from_value(all["time"].clone()).expect("times");
    assert_eq!(times.len(), 41, "{all}");
    assert_eq!(all["next_from"], Value::Null);
    // Pages of 10, each continuing from the last's next_from, add up to the whole series.
    let mut paged = Vec::new();
    let mut fountain = Vec::new();
    let mut from: Option<f64> = None;
    loop {
        let mut path = format!("/v1/jobs/{id}/metrics?limit=10");
        if let Some(from) = from {
            path.push_str(&format!("&from={from}"));
        }
        let page = get_json(&http, &server, &path).await;
        let t: Vec<f64> = serde_json::from_value(page["time"].clone()).expect("times");
        assert!(t.len() <= 10);
        paged.extend(t);
        fountain.extend(
            page["series"]["fountain"]
                .as_array()
                .expect("a series")
                .clone(),
        );
        match page["next_from"].as_f64() {
            Some(next) => from = Some(next),
            None => break,
        }
    }
    assert_eq!(paged, times);
    assert_eq!(Value::from(fountain), all["series"]["fountain"]);
    // A time window.
    let window = get_json(
        &http,
        &server,
        &format!("/v1/jobs/{id}/metrics?from=0.005&to=0.01"),
    )
    .await;
    let t: Vec<f64> = serde_json::from_value(window["time"].clone()).expect("times");
    assert!(
        !t.is_empty() && t.iter().all(|t| (0.005..=0.01).contains(t)),
        "{t:?}"
    );
    // CSV streams every row, or the first `limit`.
    let csv = http
        .get(server.url(&format!("/v1/jobs/{id}/metrics?format=csv")))
        .send()
        .await
        .expect("GET")
        .text()
        .await
        .expect("text");
    assert_eq!(csv.lines().count(), 42, "{csv}");
    assert!(csv.starts_with("time,fountain\n"));
    let csv = http
        .get(server.url(&format!(
            "/v1/jobs/{id}/metrics?format=csv&limit=5&from=0.01"
        )))
        .send()
        .await
        .expect("GET")
        .text()
        .await
        .expect("text");
    assert_eq!(csv.lines().count(), 6, "{csv}");
    for bad in ["limit=0", "limit=100001", "from=2&to=1", "from=x"] {
        let response = http
            .get(server.url(&format!("/v1/jobs/{id}/metrics?{bad}")))
            .send()
            .await
            .expect("GET");
        assert!([400, 422].contains(&response.status().as_u16()), "{bad}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn websockets_are_capped_per_tenant_and_in_all_and_may_not_send_much() {
    let dir = tempfile::tempdir().expect("a temp dir");
    // running_jobs=0: each tenant's job stays queued, so its watchers stay connected.
    let tokens: Vec<String> = ["a", "b", "c"]
        .iter()
        .map(|t| create_token(dir.path(), t, t, "read,submit", "running_jobs=0"))
        .collect();
    let server = Server::start(
        dir.path(),
        &["--max-websockets", "2", "--max-websockets-per-tenant", "1"],
    );
    let mut jobs = Vec::new();
    for token in &tokens {
        let job = submit(
            &bearer_client(token),
            &server,
            &json!({ "case": quick_case(0.01) }),
        )
        .await;
        jobs.push(job["id"].as_str().expect("an id").to_string());
    }
    let connect = |i: usize| {
        let url = format!("{}/v1/jobs/{}/progress", server.ws_base, jobs[i]);
        let header = format!("Bearer {}", tokens[i]);
        async move {
            use tokio_tungstenite::tungstenite::client::IntoClientRequest;
            let mut request = url.into_client_request().expect("a request");
            request
                .headers_mut()
                .insert("authorization", header.parse().expect("a header"));
            tokio_tungstenite::connect_async(request).await
        }
    };
    let refused = |result: Result<_, tokio_tungstenite::tungstenite::Error>| match result {
        Err(tokio_tungstenite::tungstenite::Error::Http(response)) => response.status().as_u16(),
        Ok(_) => 101,
        Err(e) => panic!("{e}"),
    };
    let (mut a1, _) = connect(0).await.expect("a's first WebSocket");
    assert_eq!(refused(connect(0).await), 429, "a's second");
    let (_b1, _) = connect(1).await.expect("b's first WebSocket");
    assert_eq!(refused(connect(2).await), 429, "c's, over the total");

    // A watcher that sends more than a few KB is cut off.
    assert!(matches!(a1.next().await, Some(Ok(Message::Text(_)))));
    a1.send(Message::Text("x".repeat(64 * 1024).into()))
        .await
        .expect("sent");
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    loop {
        match tokio::time::timeout_at(deadline, a1.next()).await {
            // Closed (1009, message too big) or dropped.
            Ok(Some(Ok(Message::Close(_)))) => break,
            Ok(Some(Ok(_))) => {}
            Ok(None) | Ok(Some(Err(_))) => break,
            Err(_) => panic!("the oversized message did not close the WebSocket"),
        }
    }
    drop(a1);
    // Its slot is free again.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        if refused(connect(0).await) == 101 {
            break;
        }
        assert!(Instant::now() < deadline, "the slot was not freed");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pictures_are_drawn_a_few_at_a_time_and_repeated_from_the_cache() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &["--max-renders", "1"]);
    let http = client();
    let job = submit(&http, &server, &json!({ "case": quick_case(0.02) })).await;
    let id = job["id"].as_str().expect("an id").to_string();
    wait_for(&http, &server, &id, Duration::from_secs(60), |j| {
        status(j) == "succeeded"
    })
    .await;
    let paths = [
        format!("/v1/jobs/{id}/frames/1.png"),
        format!("/v1/jobs/{id}/frames/2.png?color=pressure"),
        format!("/v1/jobs/{id}/metrics/fountain.png"),
    ];
    // Twelve requests at once through one renderer: every one answered, the same bytes for the
    // same picture.
    let requests = (0..12).map(|i| {
        let http = http.clone();
        let url = server.url(&paths[i % paths.len()]);
        async move {
            let response = http.get(url).send().await.expect("GET");
            (
                response.status().as_u16(),
                response.bytes().await.expect("bytes"),
            )
        }
    });
    let answers = futures_util::future::join_all(requests).await;
    for (i, (status, png)) in answers.iter().enumerate() {
        assert_eq!(*status, 200, "request {i}");
        assert!(png.starts_with(b"\x89PNG"));
        assert_eq!(png, &answers[i % paths.len()].1, "request {i}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_request_is_cut_off_and_a_case_too_long_is_refused() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &["--request-timeout-seconds", "0.5"]);
    // A client that announces a body and sends only part of it holds no connection for long.
    let address = server.base.trim_start_matches("http://").to_string();
    let mut socket = tokio::net::TcpStream::connect(&address)
        .await
        .expect("a connection");
    let head = format!(
        "POST /v1/cases/validate HTTP/1.1\r\nHost: {address}\r\nContent-Type: \
         application/json\r\nContent-Length: 1000\r\n\r\n{{\"name\":"
    );
    socket.write_all(head.as_bytes()).await.expect("sent");
    let started = Instant::now();
    let mut answer = String::new();
    let mut buffer = [0u8; 4096];
    while !answer.contains("request_timeout") {
        let read = tokio::time::timeout(Duration::from_secs(10), socket.read(&mut buffer))
            .await
            .expect("answered within the limit")
            .expect("read");
        if read == 0 {
            break;
        }
        answer.push_str(&String::from_utf8_lossy(&buffer[..read]));
    }
    assert!(answer.starts_with("HTTP/1.1 503"), "{answer}");
    assert!(answer.contains("request_timeout"), "{answer}");
    assert!(started.elapsed() < Duration::from_secs(5));

    // Too many walls, and a name longer than the server takes: each at its path.
    let mut case = smoke_case();
    case["walls"] = json!(vec![case["walls"][0].clone(); 65]);
    case["name"] = json!("n".repeat(201));
    let response = post(&client(), &server, "/v1/jobs", &json!({ "case": case })).await;
    let body = expect_error(response, 422, "invalid_case").await;
    assert_eq!(paths(&body), ["case.walls", "case.name"], "{body}");
}

/// Everything a raw connection receives until the server closes it; panics if it is still
/// open after 10 s.
async fn read_until_closed(mut socket: impl tokio::io::AsyncRead + Unpin) -> String {
    use tokio::io::AsyncReadExt;
    let mut answer = Vec::new();
    let mut buffer = [0u8; 1024];
    loop {
        match tokio::time::timeout(Duration::from_secs(10), socket.read(&mut buffer)).await {
            Ok(Ok(0)) | Ok(Err(_)) => return String::from_utf8_lossy(&answer).into_owned(),
            Ok(Ok(n)) => answer.extend_from_slice(&buffer[..n]),
            Err(_) => panic!("the connection is still open after 10 s"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_dribbling_its_headers_is_disconnected() {
    use tokio::io::AsyncWriteExt;
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &["--header-read-timeout-seconds", "1"]);
    let address = server.base.trim_start_matches("http://").to_string();
    let connect = || async {
        tokio::net::TcpStream::connect(&address)
            .await
            .expect("a connection")
    };
    // A request line, then one header byte every 100 ms: never a complete head.
    let mut socket = connect().await;
    socket
        .write_all(format!("GET /healthz HTTP/1.1\r\nHost: {address}\r\nX-Slow: ").as_bytes())
        .await
        .expect("sent");
    let started = Instant::now();
    let (reader, mut writer) = socket.into_split();
    let dribble = tokio::spawn(async move {
        let mut sent = 0usize;
        while writer.write_all(b"a").await.is_ok() && sent < 200 {
            sent += 1;
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        sent
    });
    // Meanwhile the server answers everyone else.
    let health = client()
        .get(server.url("/healthz"))
        .send()
        .await
        .expect("GET /healthz");
    assert_eq!(health.status(), 200);
    // The dribbler's connection is closed (no answer, or a 408) soon after the limit.
    let answer = read_until_closed(reader).await;
    let closed = started.elapsed();
    assert!(
        answer.is_empty() || answer.starts_with("HTTP/1.1 408"),
        "{answer}"
    );
    assert!(
        closed >= Duration::from_millis(900) && closed < Duration::from_secs(4),
        "closed after {closed:?}"
    );
    dribble.abort();

    // A complete request within the limit is answered on a connection of its own as usual,
    // and that connection, left idle, is closed after the same limit.
    let mut socket = connect().await;
    socket
        .write_all(format!("GET /healthz HTTP/1.1\r\nHost: {address}\r\n\r\n").as_bytes())
        .await
        .expect("sent");
    let answer = read_until_closed(socket).await;
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
}
