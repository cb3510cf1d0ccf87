//! Resolution studies through the real server and solver: a study of the smoke jet at three
//! coarse levels end to end (its table as it fills in, the same numbers as `jetsph study`, its
//! CSV and plot), a study cancelled while it runs, and the errors of each; the helpers here
//! also serve `refined_sweeps`. Runs are coarse (3 to 6 particles across the nozzle): seconds
//! each. Every test runs on SQLite and on a real PostgreSQL (`on_both_databases!`).
//!
//! Set `JETSPH_PICTURES_DIR` to keep the PNGs the tests fetch, to look at them.

use crate::server_support;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use server_support::*;

on_both_databases!(
    a_study_runs_its_levels_and_reports_each_metric_with_its_error_bars,
    a_running_study_is_cancelled_and_studies_page_newest_first,
    bad_study_requests_are_located_and_queue_nothing,
);

/// The plots' colours (`plots::LINE_COLOURS`): a study's levels and a sweep's extrapolated
/// values, a study's Richardson curve and a sweep's finest levels, a study's GCI bar.
pub(crate) const BLUE: [u8; 3] = [31, 119, 180];
pub(crate) const RED: [u8; 3] = [214, 39, 40];
pub(crate) const GREEN: [u8; 3] = [44, 160, 44];

/// The smoke jet for 0.1 s: the jet meets the wall at about 0.04 s and the fountain climbs
/// after; gauges sampled every 2.5 ms give the second half 21 samples to average.
fn short_smoke_jet() -> Value {
    let mut case = smoke_case();
    case["time"] = json!({"end": 0.1, "output_interval": 0.05, "sample_interval": 0.0025});
    case
}

fn smoke_study() -> Value {
    json!({
        "case": short_smoke_jet(),
        "refine": {"parameter": "particles_across", "values": [3, 5, 4]},
        "metrics": ["fountain.max", "fountain.mean"],
    })
}

pub(crate) async fn created(
    client: &reqwest::Client,
    server: &Server,
    path: &str,
    body: &Value,
) -> Value {
    let response = post(client, server, path, body).await;
    let status = response.status().as_u16();
    let location = response
        .headers()
        .get("location")
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    let text = response.text().await.expect("a body");
    assert_eq!(status, 201, "POST {path}: {text}\n{}", server.log());
    let value: Value = serde_json::from_str(&text).expect("JSON");
    let id = value["id"].as_str().expect("an id");
    assert_eq!(location.as_deref(), Some(format!("{path}/{id}").as_str()));
    value
}

pub(crate) async fn delete(
    client: &reqwest::Client,
    server: &Server,
    path: &str,
) -> reqwest::Response {
    client
        .delete(server.url(path))
        .send()
        .await
        .unwrap_or_else(|e| panic!("DELETE {path}: {e}"))
}

pub(crate) async fn text(client: &reqwest::Client, server: &Server, path: &str) -> String {
    let response = client.get(server.url(path)).send().await.expect("GET");
    assert_eq!(response.status().as_u16(), 200, "GET {path}");
    response.text().await.expect("a body")
}

/// A decoded PNG: its size and RGB pixels.
pub(crate) struct Picture {
    pub(crate) width: usize,
    pub(crate) height: usize,
    rgb: Vec<u8>,
}

impl Picture {
    pub(crate) fn count(&self, colour: [u8; 3]) -> usize {
        self.rgb.chunks_exact(3).filter(|p| *p == colour).count()
    }

    /// The longest vertical run of `colour` in any column: an error bar is one, a marker (10
    /// pixels across) or a line between points is not.
    pub(crate) fn longest_vertical_run(&self, colour: [u8; 3]) -> usize {
        let mut longest = 0;
        for x in 0..self.width {
            let mut run = 0;
            for y in 0..self.height {
                let at = 3 * (y * self.width + x);
                if self.rgb[at..at + 3] == colour {
                    run += 1;
                    longest = longest.max(run);
                } else {
                    run = 0;
                }
            }
        }
        longest
    }
}

/// Fetches and decodes a PNG (see [`png_bytes`]).
pub(crate) async fn picture(
    client: &reqwest::Client,
    server: &Server,
    path: &str,
    keep_as: &str,
) -> Picture {
    let bytes = png_bytes(client, server, path, keep_as).await;
    let mut reader = png::Decoder::new(&bytes[..]).read_info().expect("a PNG");
    let mut rgb = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut rgb).expect("a frame");
    assert_eq!(info.color_type, png::ColorType::Rgb, "GET {path}");
    rgb.truncate(info.buffer_size());
    Picture {
        width: info.width as usize,
        height: info.height as usize,
        rgb,
    }
}

/// Polls `path` until its `status` is no longer queued or running; returns every body seen.
pub(crate) async fn poll_until_done(
    client: &reqwest::Client,
    server: &Server,
    path: &str,
    within: Duration,
) -> Vec<Value> {
    let deadline = Instant::now() + within;
    let mut seen = Vec::new();
    loop {
        let body = get_json(client, server, path).await;
        let done = !matches!(body["status"].as_str(), Some("queued" | "running"));
        seen.push(body);
        if done {
            return seen;
        }
        assert!(
            Instant::now() < deadline,
            "{path} did not finish within {within:?}: {}\n{}",
            seen.last().unwrap_or(&Value::Null),
            server.log()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

pub(crate) fn number(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Runs `jetsph study` on `request` and returns its study.json.
fn command_line_study(request: &Value, dir: &Path) -> Value {
    let file = dir.join("study.json");
    std::fs::write(&file, request.to_string()).expect("the request is written");
    let out = dir.join("out");
    let output = Command::new(env!("CARGO_BIN_EXE_jetsph"))
        .arg("study")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--threads", "1"])
        .output()
        .expect("jetsph study runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(out.join("study.json")).expect("study.json");
    serde_json::from_str(&text).expect("JSON")
}

async fn a_study_runs_its_levels_and_reports_each_metric_with_its_error_bars(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &[]);
    let client = client();

    let mut request = smoke_study();
    request["tags"] = json!(["resolution"]);
    let study = created(&client, &server, "/v1/studies", &request).await;
    let id = study["id"].as_str().expect("an id").to_string();
    let levels = study["levels"].as_array().expect("levels");
    // Coarse to fine, each with its job; nothing analysed yet.
    let across: Vec<f64> = levels
        .iter()
        .map(|l| number(&l["parameter_value"]))
        .collect();
    assert_eq!(across, [3.0, 4.0, 5.0], "{study}");
    assert_eq!(study["refine"], "particles_across");
    assert_eq!(study["request"]["refine"]["values"], json!([3.0, 5.0, 4.0]));
    assert!(study["metrics"][0]["convergence"].is_null(), "{study}");
    let job_ids: Vec<String> = levels
        .iter()
        .map(|l| l["job_id"].as_str().expect("a job").to_string())
        .collect();
    let tagged = get_json(&client, &server, &format!("/v1/jobs?tag=study:{id}")).await;
    assert_eq!(tagged["jobs"].as_array().map(Vec::len), Some(3), "{tagged}");
    let tagged = get_json(&client, &server, "/v1/jobs?tag=resolution").await;
    assert_eq!(tagged["jobs"].as_array().map(Vec::len), Some(3), "{tagged}");

    let seen = poll_until_done(
        &client,
        &server,
        &format!("/v1/studies/{id}"),
        Duration::from_secs(120),
    )
    .await;
    // The table fills in as the levels finish: a finished level has its value before the
    // analysis, which waits for all three.
    let partial = seen.iter().find(|s| {
        let done = s["levels"].as_array().map_or(0, |l| {
            l.iter().filter(|l| l["state"] == "completed").count()
        });
        (1..3).contains(&done)
    });
    let partial = partial.unwrap_or_else(|| panic!("no partial table among {} polls", seen.len()));
    for (level, row) in partial["levels"]
        .as_array()
        .expect("levels")
        .iter()
        .zip(partial["metrics"][0]["levels"].as_array().expect("rows"))
    {
        assert_eq!(
            level["state"] == "completed",
            row["value"].is_number(),
            "{partial}"
        );
    }
    assert!(partial["metrics"][0]["convergence"].is_null(), "{partial}");

    let study = seen.last().expect("the last poll").clone();
    assert_eq!(study["status"], "succeeded", "{study}\n{}", server.log());
    assert_eq!(study["counts"]["succeeded"], 3);
    for (level, job) in study["levels"]
        .as_array()
        .expect("levels")
        .iter()
        .zip(&job_ids)
    {
        assert_eq!(level["job_id"], job.as_str());
        assert_eq!(level["status"], "succeeded");
        assert_eq!(level["state"], "completed");
    }
    assert_eq!(study["window_text"], "the second half of the run");
    for metric in study["metrics"].as_array().expect("metrics") {
        assert_eq!(metric["unit"], "m", "{metric}");
        for row in metric["levels"].as_array().expect("rows") {
            let value = number(&row["value"]);
            assert!(value.is_finite() && value >= 0.0, "{metric}");
            assert!(number(&row["spacing"]) > 0.0);
        }
        let convergence = &metric["convergence"];
        assert!(
            ["monotone", "oscillatory", "divergent", "indeterminate"]
                .contains(&convergence["convergence"].as_str().unwrap_or_default()),
            "{metric}"
        );
        assert_eq!(convergence["levels"].as_array().map(Vec::len), Some(3));
    }
    // The mean carries its time average's uncertainty beside the discretisation one.
    let mean = &study["metrics"][1];
    assert_eq!(mean["metric"], "fountain.mean");
    assert!(number(&mean["statistical_uncertainty"]) > 0.0, "{mean}");
    assert!(mean["levels"][2]["ci95"].is_number(), "{mean}");
    if mean["discretisation_uncertainty"].is_number() {
        assert!(mean["dominant"].is_string(), "{mean}");
    }

    // The same request through the command line gives the same numbers, to the last bit: the
    // server's job runs the planned case exactly, and its stored samples read back exactly.
    let cli = command_line_study(&smoke_study(), dir.path());
    for (served, computed) in study["metrics"]
        .as_array()
        .expect("metrics")
        .iter()
        .zip(cli["metrics"].as_array().expect("metrics"))
    {
        assert_eq!(served["metric"], computed["metric"]);
        for (a, b) in served["levels"]
            .as_array()
            .expect("rows")
            .iter()
            .zip(computed["levels"].as_array().expect("rows"))
        {
            assert_eq!(a["value"], b["value"]);
            assert_eq!(a["ci95"], b["ci95"]);
        }
        assert_eq!(served["convergence"], computed["convergence"]);
    }

    // CSV: per metric, one row per level and the extrapolation.
    let csv = text(&client, &server, &format!("/v1/studies/{id}?format=csv")).await;
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 2 * (3 + 1), "{csv}");
    assert!(
        lines[0].starts_with("metric,row,particles_across,spacing_m,value,"),
        "{csv}"
    );
    assert!(lines[1].starts_with("fountain.max,level 1,3,"), "{csv}");
    assert!(
        lines[4].starts_with("fountain.max,extrapolated,,0,"),
        "{csv}"
    );

    // The plot: the levels, and the curve and error bar where the analysis gives them.
    for metric in ["fountain.max", "fountain.mean"] {
        let plot = picture(
            &client,
            &server,
            &format!("/v1/studies/{id}/plot.png?metric={metric}"),
            &format!("study-{metric}.png"),
        )
        .await;
        assert_eq!((plot.width, plot.height), (900, 560));
        assert!(plot.count(BLUE) > 100, "{metric}: the level markers");
        let result = study["metrics"]
            .as_array()
            .and_then(|m| m.iter().find(|m| m["metric"] == metric))
            .expect("the metric");
        if result["convergence"]["convergence"] == "monotone" {
            assert!(plot.count(RED) > 200, "{metric}: the extrapolation curve");
        }
        if result["discretisation_uncertainty"].is_number() {
            assert!(
                plot.longest_vertical_run(GREEN) > 10,
                "{metric}: the GCI bar"
            );
        }
    }
    let small = picture(
        &client,
        &server,
        &format!("/v1/studies/{id}/plot.png?metric=fountain.max&width=640&height=400"),
        "study-small.png",
    )
    .await;
    assert_eq!((small.width, small.height), (640, 400));
    for (path, status, code, at) in [
        (
            format!("/v1/studies/{id}/plot.png?metric=spread.max"),
            422,
            "unknown_metric",
            vec!["metric"],
        ),
        (
            format!("/v1/studies/{id}/plot.png"),
            422,
            "unknown_metric",
            vec!["metric"],
        ),
        (
            format!("/v1/studies/{id}/plot.png?metric=fountain.max&width=5"),
            422,
            "invalid_query",
            vec!["width"],
        ),
        (
            format!("/v1/studies/{id}?format=xml"),
            400,
            "invalid_query",
            vec![],
        ),
    ] {
        let response = client.get(server.url(&path)).send().await.expect("GET");
        let error = expect_error(response, status, code).await;
        assert_eq!(paths(&error), at, "{path}: {error}");
    }

    let listed = get_json(&client, &server, "/v1/studies").await;
    assert_eq!(listed["studies"][0]["id"], id.as_str(), "{listed}");
    assert_eq!(listed["studies"][0]["status"], "succeeded");
    assert_eq!(
        listed["studies"][0]["metrics"],
        json!(["fountain.max", "fountain.mean"])
    );
    // The job's own metrics now carry the mean's uncertainty too.
    let metrics = get_json(
        &client,
        &server,
        &format!("/v1/jobs/{}/metrics", job_ids[2]),
    )
    .await;
    assert!(
        number(&metrics["summary"]["fountain"]["mean_ci95"]) > 0.0,
        "{}",
        metrics["summary"]
    );

    // Deleting a finished study removes its jobs too.
    let response = delete(&client, &server, &format!("/v1/studies/{id}")).await;
    assert_eq!(response.status().as_u16(), 204);
    let response = client
        .get(server.url(&format!("/v1/studies/{id}")))
        .send()
        .await
        .expect("GET");
    expect_error(response, 404, "not_found").await;
    let response = client
        .get(server.url(&format!("/v1/jobs/{}", job_ids[0])))
        .send()
        .await
        .expect("GET");
    expect_error(response, 404, "not_found").await;
}

async fn a_running_study_is_cancelled_and_studies_page_newest_first(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &[]);
    let client = client();

    // Long levels, so that the first runs while the rest wait; two more studies queue behind.
    let long = json!({
        "case": long_case(30.0),
        "refine": {"parameter": "particles_across", "values": [3, 4, 5]},
        "metrics": ["fountain.max"],
    });
    let first = created(&client, &server, "/v1/studies", &long).await;
    let id = first["id"].as_str().expect("an id").to_string();
    let coarsest = first["levels"][0]["job_id"]
        .as_str()
        .expect("a job")
        .to_string();
    let mut others = Vec::new();
    for _ in 0..2 {
        let study = created(&client, &server, "/v1/studies", &smoke_study()).await;
        others.push(study["id"].as_str().expect("an id").to_string());
    }
    wait_for(&client, &server, &coarsest, Duration::from_secs(30), |j| {
        status(j) == "running"
    })
    .await;
    let running = get_json(&client, &server, &format!("/v1/studies/{id}")).await;
    assert_eq!(running["status"], "running", "{running}");
    assert_eq!(running["levels"][0]["state"], "running");
    assert_eq!(running["levels"][1]["state"], "pending");

    // Pages, newest first, with a cursor.
    let page = get_json(&client, &server, "/v1/studies?limit=2").await;
    let ids: Vec<&str> = page["studies"]
        .as_array()
        .expect("studies")
        .iter()
        .filter_map(|s| s["id"].as_str())
        .collect();
    assert_eq!(ids, [others[1].as_str(), others[0].as_str()]);
    let cursor = page["next_cursor"].as_str().expect("a cursor");
    let rest = get_json(
        &client,
        &server,
        &format!("/v1/studies?limit=2&cursor={cursor}"),
    )
    .await;
    assert_eq!(rest["studies"].as_array().map(Vec::len), Some(1));
    assert_eq!(rest["studies"][0]["id"], id.as_str());
    assert!(rest["next_cursor"].is_null());
    let response = client
        .get(server.url("/v1/studies?cursor=42"))
        .send()
        .await
        .expect("GET");
    expect_error(response, 400, "invalid_cursor").await;

    // Queued studies cancel at once (200).
    for other in &others {
        let response = post(
            &client,
            &server,
            &format!("/v1/studies/{other}/cancel"),
            &json!({}),
        )
        .await;
        assert_eq!(response.status().as_u16(), 200);
        let body: Value = response.json().await.expect("JSON");
        assert_eq!(body["status"], "cancelled", "{body}");
    }
    // A running study cannot be deleted; cancelled, it stops within a moment.
    let response = delete(&client, &server, &format!("/v1/studies/{id}")).await;
    expect_error(response, 409, "conflict").await;
    let response = post(
        &client,
        &server,
        &format!("/v1/studies/{id}/cancel"),
        &json!({}),
    )
    .await;
    assert!([200, 202].contains(&response.status().as_u16()));
    let seen = poll_until_done(
        &client,
        &server,
        &format!("/v1/studies/{id}"),
        Duration::from_secs(30),
    )
    .await;
    let cancelled = seen.last().expect("a poll");
    assert_eq!(cancelled["status"], "cancelled", "{cancelled}");
    assert_eq!(cancelled["counts"]["cancelled"], 3, "{cancelled}");
    let states: Vec<&str> = cancelled["levels"]
        .as_array()
        .expect("levels")
        .iter()
        .filter_map(|l| l["state"].as_str())
        .collect();
    assert_eq!(states, ["cancelled"; 3]);

    // Every study, now finished, deletes with its jobs.
    for study in others.iter().chain([&id]) {
        let response = delete(&client, &server, &format!("/v1/studies/{study}")).await;
        assert_eq!(response.status().as_u16(), 204, "{study}");
    }
    let listed = get_json(&client, &server, "/v1/studies").await;
    assert_eq!(listed["studies"], json!([]), "{listed}");
    let jobs = get_json(&client, &server, "/v1/jobs").await;
    assert_eq!(jobs["jobs"], json!([]), "{jobs}");
}

async fn bad_study_requests_are_located_and_queue_nothing(db: Db) {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start_with(&db, dir.path(), &[]);
    let client = client();
    let still_tank: Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/cases/still-tank.json"),
        )
        .expect("the still tank"),
    )
    .expect("JSON");
    let mut heavy_fluid = short_smoke_jet();
    heavy_fluid["fluid"]["density"] = json!(-1);
    let levels = json!({"parameter": "particles_across", "values": [3, 4, 6]});

    let bad_studies = [
        (
            json!({"template": "plane_jet", "refine": {"parameter": "particles_across", "values": [3, 4]}, "metrics": ["fountain.max"]}),
            "invalid_study",
            vec!["refine.values"],
        ),
        (
            json!({"template": "plane_jet", "refine": levels, "metrics": ["spread.mean", "fountain.median"]}),
            "invalid_study",
            vec!["metrics[0]", "metrics[1]"],
        ),
        (
            json!({"template": "plane_jet", "refine": {"parameter": "particle_spacing", "values": [0.003, 0.002, 0.001]}, "metrics": ["fountain.max"]}),
            "invalid_study",
            vec!["refine.parameter"],
        ),
        (
            json!({"case": still_tank, "refine": levels, "metrics": ["pressure.mean"]}),
            "invalid_study",
            vec!["refine.parameter"],
        ),
        (
            json!({"case": short_smoke_jet(), "refine": {"parameter": "resolution", "values": [3, 4, 6]}, "metrics": ["fountain.max"]}),
            "invalid_study",
            vec!["refine.parameter"],
        ),
        (
            json!({"template": "plane_jet", "parameters": {"particles_across": 8}, "refine": levels, "metrics": ["fountain.max"]}),
            "invalid_study",
            vec!["parameters.particles_across"],
        ),
        (
            json!({"case": heavy_fluid, "refine": levels, "metrics": ["fountain.max"]}),
            "invalid_case",
            vec!["case.fluid.density"],
        ),
        (
            json!({"template": "plane_jet", "refine": levels, "metrics": ["fountain.max"], "priority": 1e9, "threads": 0, "colour": 1}),
            "invalid_study",
            vec!["colour", "priority", "threads"],
        ),
        (
            json!({"template": "plane_jet", "refine": levels, "metrics": ["fountain.max"], "window": {"start_time": 1e6}}),
            "invalid_study",
            vec!["window.start_time"],
        ),
        (json!([1]), "invalid_study", vec![""]),
    ];
    for (body, code, expected) in bad_studies {
        let response = post(&client, &server, "/v1/studies", &body).await;
        let error = expect_error(response, 422, code).await;
        assert_eq!(paths(&error), expected, "{body}: {error}");
    }
    let response = post(&client, &server, "/v1/studies", &json!({})).await;
    let error = expect_error(response, 422, "invalid_study").await;
    assert!(error["error"]["details"][0]["reason"]
        .as_str()
        .is_some_and(|r| r.contains("particles_across")));
    let response = client
        .post(server.url("/v1/studies"))
        .header("content-type", "application/json")
        .body("{not json")
        .send()
        .await
        .expect("POST");
    expect_error(response, 400, "invalid_json").await;

    // A sweep's refinement is checked whole: a shared problem once, a value's own at its index.
    let sweep = |extra: Value| {
        let mut body = json!({
            "template": "plane_jet",
            "parameter": "froude",
            "values": [4, 6],
            "refine": levels,
            "metrics": ["fountain.max"],
        });
        for (k, v) in extra.as_object().expect("an object") {
            body[k] = v.clone();
        }
        body
    };
    let bad_sweeps = [
        (
            sweep(json!({"refine": {"parameter": "particles_across", "values": [3, 4]}})),
            vec!["refine.values"],
        ),
        (
            sweep(json!({"metrics": ["spread.max"]})),
            vec!["metrics[0]"],
        ),
        (sweep(json!({"values": [4, -1]})), vec!["values[1]"]),
        (
            sweep(json!({"parameter": "particles_across"})),
            vec!["parameter"],
        ),
        (
            json!({"template": "plane_jet", "parameter": "froude", "values": [4], "metrics": ["fountain.max"]}),
            vec!["metrics"],
        ),
    ];
    for (body, expected) in bad_sweeps {
        let response = post(&client, &server, "/v1/sweeps", &body).await;
        let error = expect_error(response, 422, "invalid_sweep").await;
        assert_eq!(paths(&error), expected, "{body}: {error}");
    }
    let response = post(
        &client,
        &server,
        "/v1/sweeps",
        &sweep(json!({"values": [4, -1]})),
    )
    .await;
    let error = expect_error(response, 422, "invalid_sweep").await;
    let reason = error["error"]["details"][0]["reason"]
        .as_str()
        .unwrap_or_default();
    assert!(reason.starts_with("parameters.froude: "), "{error}");

    let jobs = get_json(&client, &server, "/v1/jobs").await;
    assert_eq!(jobs["jobs"], json!([]), "nothing was queued: {jobs}");
    let studies = get_json(&client, &server, "/v1/studies").await;
    assert_eq!(studies["studies"], json!([]));

    for path in [
        "/v1/studies/no-such-study",
        "/v1/studies/no-such-study/plot.png?metric=fountain.max",
    ] {
        let response = client.get(server.url(path)).send().await.expect("GET");
        expect_error(response, 404, "not_found").await;
    }
    let response = post(
        &client,
        &server,
        "/v1/studies/no-such-study/cancel",
        &json!({}),
    )
    .await;
    expect_error(response, 404, "not_found").await;
    for path in ["/v1/studies/no-such-study", "/v1/sweeps/no-such-sweep"] {
        let response = delete(&client, &server, path).await;
        expect_error(response, 404, "not_found").await;
    }
}
