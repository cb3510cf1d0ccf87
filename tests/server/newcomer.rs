//! The mistakes of a new user's first hour, through the real server over HTTP: each with the
//! status, the error code, the JSON path and the words that say how to fix it. The command
//! line's table is `tests/cli.rs` (`newcomer_mistakes_get_a_status_a_path_and_a_fix`); the case
//! reader's own is `crates/jetsph-core/tests/case_newcomers.rs`.

use crate::server_support;

use serde_json::{json, Value};
use server_support::*;

/// What a request must be answered with.
struct Row {
    mistake: &'static str,
    method: &'static str,
    path: String,
    /// The body as sent: JSON text, or text that is not JSON.
    body: Option<String>,
    status: u16,
    /// The error's `code`, or `None` for a success.
    code: Option<&'static str>,
    /// How many details (errors, or warnings for a success) the answer has.
    count: usize,
    /// The path of one of them (`""` for a 400, whose message is checked instead)...
    at: &'static str,
    /// ...and words its reason (or the message) must contain.
    says: &'static str,
}

fn edited(change: impl FnOnce(&mut Value)) -> Value {
    let mut case = smoke_case();
    change(&mut case);
    case
}

fn job(case: Value) -> Option<String> {
    Some(json!({ "case": case }).to_string())
}

fn rows(sweep: &str) -> Vec<Row> {
    let row = |mistake, method, path: &str, body, status, code, count, at, says| Row {
        mistake,
        method,
        path: path.to_string(),
        body,
        status,
        code,
        count,
        at,
        says,
    };
    vec![
        row(
            "a case posted without the {\"case\": ...} wrapper",
            "POST",
            "/v1/jobs",
            Some(smoke_case().to_string()),
            422,
            Some("invalid_case"),
            1,
            "case",
            "the body looks like a case itself; send it wrapped, as {\"case\": <the case>}",
        ),
        row(
            "a sweep posted as a bare case",
            "POST",
            "/v1/sweeps",
            Some(smoke_case().to_string()),
            422,
            Some("invalid_case"),
            1,
            "case",
            "a sweep also needs parameter and values",
        ),
        row(
            "a request body posted to validate, which takes the case itself",
            "POST",
            "/v1/cases/validate",
            job(smoke_case()),
            422,
            Some("invalid_case"),
            1,
            "case",
            "this is a request body ({\"case\": ...}), not a case",
        ),
        row(
            "a typo in a required case field",
            "POST",
            "/v1/jobs",
            job(edited(|v| {
                let dx = v
                    .as_object_mut()
                    .unwrap()
                    .remove("particle_spacing")
                    .unwrap();
                v["particle_spcaing"] = dx;
            })),
            422,
            Some("invalid_case"),
            1,
            "case.particle_spcaing",
            "did you mean `particle_spacing`, which is required?",
        ),
        row(
            "a field in the wrong object",
            "POST",
            "/v1/cases/validate",
            Some(edited(|v| v["sound_speed"] = json!(25.0)).to_string()),
            422,
            Some("invalid_case"),
            1,
            "sound_speed",
            "belongs in `fluid`",
        ),
        row(
            "a typo in a request field",
            "POST",
            "/v1/jobs",
            Some(json!({ "case": smoke_case(), "max_wall_second": 60 }).to_string()),
            422,
            Some("invalid_request"),
            1,
            "max_wall_second",
            "unknown field; did you mean `max_wall_seconds`?",
        ),
        row(
            "a job request with nothing to run",
            "POST",
            "/v1/jobs",
            Some(json!({ "priority": 1 }).to_string()),
            422,
            Some("invalid_case"),
            1,
            "case",
            "required: the case to run (or case_id, a saved case, or template with parameters)",
        ),
        row(
            "a sweep without its parameter and values",
            "POST",
            "/v1/sweeps",
            Some(json!({ "template": "plane_jet" }).to_string()),
            422,
            Some("invalid_sweep"),
            2,
            "values",
            "required: the values to sweep over",
        ),
        row(
            "malformed JSON (a trailing comma)",
            "POST",
            "/v1/jobs",
            Some("{\n  \"case\": {},\n}".into()),
            400,
            Some("invalid_json"),
            0,
            "",
            "the request body is not valid JSON (a syntax error at line 3, column 1)",
        ),
        row(
            "a truncated body",
            "POST",
            "/v1/cases/validate",
            Some("{\"name\": \"x\", \"fluid\": {".into()),
            400,
            Some("invalid_json"),
            0,
            "",
            "the text ends early",
        ),
        row(
            "a frame interval longer than the run: one error, none for the sample interval \
             derived from it",
            "POST",
            "/v1/cases/validate",
            Some(edited(|v| v["time"]["output_interval"] = json!(1.0)).to_string()),
            422,
            Some("invalid_case"),
            1,
            "time.output_interval",
            "must be <= time.end",
        ),
        row(
            "a jet faster than sound (Mach 1.2)",
            "POST",
            "/v1/jobs",
            job(edited(|v| v["inlets"][0]["speed"] = json!(30.0))),
            422,
            Some("invalid_case"),
            1,
            "case.fluid.sound_speed",
            "Mach number 1.2",
        ),
        row(
            "a 10 m nozzle in a 0.16 m domain, through the wall",
            "POST",
            "/v1/jobs",
            job(edited(|v| v["inlets"][0]["width"] = json!(10.0))),
            422,
            Some("invalid_case"),
            3,
            "case.inlets[0].width",
            "pokes through walls[0]",
        ),
        row(
            "a whole case typed in millimetres",
            "POST",
            "/v1/cases/validate",
            Some(
                edited(|v| {
                    v["particle_spacing"] = json!(2.5);
                    v["walls"][0]["point"] = json!([40.0, 0.0]);
                    v["inlets"][0]["width"] = json!(10.0);
                    v["domain"] = json!({ "min": [-120.0, -80.0], "max": [40.0, 300.0] });
                    v["time"]["end"] = json!(150.0);
                    v["time"]["output_interval"] = json!(50.0);
                })
                .to_string(),
            ),
            422,
            Some("invalid_case"),
            3,
            "particle_spacing",
            "millimetres typed as metres",
        ),
        row(
            "a coarse nozzle: validated, with a warning",
            "POST",
            "/v1/cases/validate",
            Some(edited(|v| v["particle_spacing"] = json!(0.0033)).to_string()),
            200,
            None,
            1,
            "inlets[0].width",
            "only 3.0 particles across the nozzle",
        ),
        row(
            "a coarse nozzle: queued, with the warning at its path in the request",
            "POST",
            "/v1/jobs",
            job(edited(|v| v["particle_spacing"] = json!(0.0033))),
            202,
            None,
            1,
            "case.inlets[0].width",
            "only 3.0 particles across the nozzle",
        ),
        row(
            "a sound speed only 5 times the fastest speed (Mach 0.2): queued, warned",
            "POST",
            "/v1/jobs",
            job(edited(|v| v["fluid"]["sound_speed"] = json!(12.0))),
            202,
            None,
            1,
            "case.fluid.sound_speed",
            "should be at least 23.",
        ),
        row(
            "a template at 3 particles across: queued, warned at the parameter",
            "POST",
            "/v1/jobs",
            Some(
                json!({
                    "template": "plane_jet",
                    "parameters": { "particles_across": 3, "duration": 20 },
                })
                .to_string(),
            ),
            202,
            None,
            1,
            "parameters.particles_across",
            "particles across",
        ),
        row(
            "a job estimated past its own wall-time limit",
            "POST",
            "/v1/jobs",
            Some(json!({ "case": smoke_case(), "max_wall_seconds": 0.001 }).to_string()),
            422,
            Some("invalid_request"),
            1,
            "max_wall_seconds",
            "use a coarser particle_spacing",
        ),
        row(
            // 24 across: about five times the limit at the solver's speed of 2026-12-17 (16
            // across, the case this row had, came within 10% of it once the solver got faster,
            // so the row measured the machine rather than the check).
            "a fine round jet estimated past the server's wall-time limit",
            "POST",
            "/v1/jobs",
            Some(
                json!({
                    "template": "paper-round-jet-fr2",
                    "parameters": { "particles_across": 24 },
                })
                .to_string(),
            ),
            422,
            Some("invalid_request"),
            1,
            "parameters.particles_across",
            "above the limit of 3600 s",
        ),
        row(
            "a template name with a typo",
            "POST",
            "/v1/jobs",
            Some(json!({ "template": "plane-jet" }).to_string()),
            422,
            Some("invalid_request"),
            1,
            "template",
            "did you mean \"plane_jet\"?",
        ),
        row(
            "a template parameter with a typo",
            "POST",
            "/v1/jobs",
            Some(
                json!({ "template": "plane_jet", "parameters": { "particles_accross": 5 } })
                    .to_string(),
            ),
            422,
            Some("invalid_request"),
            1,
            "parameters.particles_accross",
            "unknown parameter; did you mean `particles_across`?",
        ),
        row(
            "two problems in one request: the count is plural",
            "POST",
            "/v1/jobs",
            Some(json!({ "case": smoke_case(), "priority": 1e9, "threads": 0 }).to_string()),
            422,
            Some("invalid_request"),
            2,
            "threads",
            "must be an integer from 1",
        ),
        row(
            "a sweep's plot without its metric",
            "GET",
            &format!("/v1/sweeps/{sweep}/plot.png"),
            None,
            422,
            Some("invalid_query"),
            1,
            "metric",
            "required: the summary metric to plot (?metric=gauge.stat), one of fountain.last",
        ),
        row(
            "a sweep's plot with a misspelt metric",
            "GET",
            &format!("/v1/sweeps/{sweep}/plot.png?metric=fountain.mx"),
            None,
            422,
            Some("unknown_metric"),
            1,
            "metric",
            "did you mean \"fountain.max\"?",
        ),
    ]
}

/// Sends a row's request; the status, the body and its details (errors or warnings).
async fn send(client: &reqwest::Client, server: &Server, row: &Row) -> (u16, Value) {
    let request = match row.method {
        "GET" => client.get(server.url(&row.path)),
        _ => client.post(server.url(&row.path)),
    };
    let request = match &row.body {
        Some(body) => request
            .header("content-type", "application/json")
            .body(body.clone()),
        None => request,
    };
    let response = request.send().await.expect("the request is answered");
    let status = response.status().as_u16();
    let text = response.text().await.expect("a body");
    let body = serde_json::from_str(&text).unwrap_or_else(|_| json!({ "text": text }));
    (status, body)
}

/// What is wrong with the answer to `row`, if anything.
fn judge(row: &Row, status: u16, body: &Value) -> Option<String> {
    let mut wrong = Vec::new();
    if status != row.status {
        wrong.push(format!("status {status}, wanted {}", row.status));
    }
    let details = match row.code {
        Some(code) => {
            if body["error"]["code"] != code {
                wrong.push(format!("code {}, wanted {code}", body["error"]["code"]));
            }
            &body["error"]["details"]
        }
        None => &body["warnings"],
    };
    let details = details.as_array().cloned().unwrap_or_default();
    if details.len() != row.count {
        wrong.push(format!("{} details, wanted {}", details.len(), row.count));
    }
    if row.at.is_empty() {
        let message = body["error"]["message"].as_str().unwrap_or_default();
        if !message.contains(row.says) {
            wrong.push(format!("message {message:?} lacks {:?}", row.says));
        }
    } else if !details
        .iter()
        .any(|d| d["path"] == row.at && d["reason"].as_str().is_some_and(|r| r.contains(row.says)))
    {
        wrong.push(format!("no detail at {:?} saying {:?}", row.at, row.says));
    }
    if let Some(message) = body["error"]["message"].as_str() {
        // Singular and plural right: "1 problem", "2 problems", never "problem(s)".
        let n = body["error"]["details"].as_array().map_or(0, Vec::len);
        if message.contains("(s)") || (n == 1 && message.contains(" 1 problems")) {
            wrong.push(format!("message {message:?} miscounts"));
        }
        if n > 1 && message.contains(" has ") && !message.contains(&format!("{n} ")) {
            wrong.push(format!("message {message:?} does not count {n}"));
        }
    }
    (!wrong.is_empty()).then(|| format!("{}: {}:\n  {body}", row.mistake, wrong.join("; ")))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn newcomer_mistakes_get_a_status_a_path_and_a_fix() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &[]);
    let client = client();
    let response = client
        .post(server.url("/v1/sweeps"))
        .json(&json!({
            "case": smoke_case(), "parameter": "inlets[0].speed", "values": [1.5, 2.0],
        }))
        .send()
        .await
        .expect("POST /v1/sweeps");
    assert_eq!(response.status().as_u16(), 201);
    let sweep: Value = response.json().await.expect("JSON");
    let sweep = sweep["id"].as_str().expect("an id").to_string();

    let mut failures = Vec::new();
    for row in rows(&sweep) {
        let (status, body) = send(&client, &server, &row).await;
        if let Some(failure) = judge(&row, status, &body) {
            failures.push(failure);
        }
    }
    assert!(
        failures.is_empty(),
        "\n{}\n{}",
        failures.join("\n"),
        server.log()
    );
}

async fn cancel(client: &reqwest::Client, server: &Server, path: &str) {
    let response = client.post(server.url(path)).send().await.expect("cancel");
    assert!(
        response.status().is_success(),
        "{path}: {}",
        response.status()
    );
}

/// The answers that echo what a first try will do: the resolution a template chose, the
/// estimate, the simulated time and the window the means cover.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn first_tries_echo_their_resolution_estimate_and_window() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &[]);
    let client = client();

    // The schema the spec references, served.
    let schema = get_json(&client, &server, "/v1/schema/case").await;
    assert_eq!(
        schema["$schema"],
        "https://json-schema.org/draft/2020-12/schema"
    );
    let in_docs: Value = serde_json::from_str(
        &std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/case.schema.json"),
        )
        .expect("docs/case.schema.json"),
    )
    .expect("JSON");
    assert_eq!(schema, in_docs);
    let spec: serde_yaml::Value = serde_yaml::from_str(
        &std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("api/openapi.yaml"),
        )
        .expect("api/openapi.yaml"),
    )
    .expect("YAML");
    assert_eq!(
        spec["components"]["schemas"]["Case"]["$ref"].as_str(),
        Some("../docs/case.schema.json"),
        "the spec's case is the generated schema"
    );

    // A template with nothing but its name: the cheap default resolution, echoed back.
    let job = submit(&client, &server, &json!({ "template": "plane_jet" })).await;
    let template = &job["template"];
    assert_eq!(template["parameters"]["particles_across"], 4, "{job}");
    assert_eq!(template["particle_spacing"], 0.0025, "{job}");
    let end = template["simulated_seconds"].as_f64().expect("seconds");
    assert_eq!(template["averaging_window"], json!([end / 2.0, end]));
    assert_eq!(job["warnings"], json!([]), "{job}");
    let estimate = &job["estimate"];
    assert!(
        estimate["wall_seconds"].as_f64().is_some_and(|s| s > 0.0),
        "{job}"
    );
    assert!(estimate["particles"]["fed"].as_u64().is_some_and(|n| n > 0));
    // The job's own page gives the same estimate, from the frozen case (whose re-read
    // direction may differ in the last bit).
    let id = job["id"].as_str().expect("an id");
    let again = get_json(&client, &server, &format!("/v1/jobs/{id}")).await;
    assert_eq!(again["estimate"]["particles"], estimate["particles"]);
    assert_eq!(
        again["estimate"]["steps"]["steps"],
        estimate["steps"]["steps"]
    );
    let seconds = |e: &Value| e["wall_seconds"].as_f64().expect("seconds");
    assert!((seconds(&again["estimate"]) / seconds(estimate) - 1.0).abs() < 1e-9);
    // The run itself is not this test's business.
    cancel(&client, &server, &format!("/v1/jobs/{id}/cancel")).await;

    // The expansion, with its detail.
    let response = client
        .post(server.url("/v1/templates/paper-round-jet-fr2/expand?detail=true"))
        .json(&json!({}))
        .send()
        .await
        .expect("POST expand");
    assert_eq!(response.status().as_u16(), 200);
    let expansion: Value = response.json().await.expect("JSON");
    assert_eq!(expansion["template"], "paper-round-jet-fr2");
    assert_eq!(expansion["parameters"]["particles_across"], 4);
    assert_eq!(
        expansion["simulated_seconds"],
        expansion["case"]["time"]["end"]
    );
    assert_eq!(expansion["estimate"]["dimensions"], 3);
    assert!(expansion["case"]["particle_spacing"].is_number());

    // A sweep over froude at a fixed duration in nozzle times: each row states its simulated
    // time and window, and the sweep says that they differ...
    let sweep = |parameters: Value| {
        let client = client.clone();
        let url = server.url("/v1/sweeps");
        async move {
            let response = client
                .post(url)
                .json(&json!({
                    "template": "paper-plane-jet-30", "parameters": parameters,
                    "parameter": "froude", "values": [5.0, 8.0],
                }))
                .send()
                .await
                .expect("POST /v1/sweeps");
            assert_eq!(response.status().as_u16(), 201);
            response.json::<Value>().await.expect("JSON")
        }
    };
    let varying = sweep(json!({ "duration": 4 })).await;
    let rows = varying["rows"].as_array().expect("rows");
    let ends: Vec<f64> = rows
        .iter()
        .map(|r| r["simulated_seconds"].as_f64().expect("seconds"))
        .collect();
    // U = Fr sqrt(g L): 4 nozzle times last 4 L / U.
    for (end, froude) in ends.iter().zip([5.0, 8.0]) {
        let u = froude * (9.81f64 * 0.01).sqrt();
        assert!((end - 4.0 * 0.01 / u).abs() < 1e-9, "{varying}");
    }
    assert_eq!(rows[1]["averaging_window"], json!([ends[1] / 2.0, ends[1]]));
    assert!(rows[0]["estimate"]["wall_seconds"].is_number(), "{varying}");
    let warned: Vec<&Value> = varying["warnings"]
        .as_array()
        .expect("warnings")
        .iter()
        .filter(|w| w["path"] == "parameters.duration_seconds")
        .collect();
    assert_eq!(warned.len(), 1, "{varying}");
    let id = varying["id"].as_str().expect("an id");
    cancel(&client, &server, &format!("/v1/sweeps/{id}/cancel")).await;
    let csv = client
        .get(server.url(&format!("/v1/sweeps/{id}?format=csv")))
        .send()
        .await
        .expect("GET csv")
        .text()
        .await
        .expect("CSV");
    assert!(
        csv.starts_with(
            "index,froude,job_id,status,wall_seconds,simulated_seconds,averaging_from,averaging_to,"
        ),
        "{csv}"
    );

    // ...and duration_seconds holds it fixed, without the warning.
    let fixed = sweep(json!({ "duration_seconds": 0.02 })).await;
    let id = fixed["id"].as_str().expect("an id");
    cancel(&client, &server, &format!("/v1/sweeps/{id}/cancel")).await;
    for row in fixed["rows"].as_array().expect("rows") {
        assert_eq!(row["simulated_seconds"], 0.02, "{fixed}");
        assert_eq!(row["averaging_window"], json!([0.01, 0.02]));
    }
    assert!(
        !fixed["warnings"]
            .as_array()
            .expect("warnings")
            .iter()
            .any(|w| w["path"] == "parameters.duration_seconds"),
        "{fixed}"
    );
}
