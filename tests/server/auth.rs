//! Identity and tenancy through real HTTP: every route of the route table without a token,
//! with a wrong, malformed or revoked one, without its scope, and with another tenant's ids;
//! the progress WebSocket without a ticket, with a used or foreign ticket and from a foreign
//! origin; the sign-in cookie; cross-site requests posing as JSON; an open server on loopback
//! and one that refuses to start open elsewhere; and logs that never hold a secret.

use crate::server_support;

use std::time::{Duration, Instant};

use futures_util::StreamExt;
use jetsph::server::services::access::{Access, Scope};
use reqwest::Method;
use serde_json::{json, Value};
use server_support::*;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;

/// A server with two tenants' tokens and tenant a's job (finished), saved case, sweep and
/// study.
struct World {
    server: Server,
    a_rw: String,
    a_read: String,
    b_rw: String,
    admin: String,
    revoked: String,
    job: String,
    case: String,
    sweep: String,
    study: String,
}

async fn world(dir: &std::path::Path, log: &str) -> World {
    let a_rw = create_token(dir, "a-rw", "a", "read,submit", "");
    let a_read = create_token(dir, "a-read", "a", "read", "");
    let b_rw = create_token(dir, "b-rw", "b", "read,submit", "");
    let admin = create_token(dir, "ops", "ops", "admin", "");
    let revoked = create_token(dir, "gone", "a", "read,submit", "");
    let out = jetsph_token(dir, &["revoke", "gone"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let server = Server::start(dir, &["--log", log]);
    let a = bearer_client(&a_rw);
    let job = submit(&a, &server, &json!({ "case": quick_case(0.01) })).await;
    let job = job["id"].as_str().expect("an id").to_string();
    wait_for(&a, &server, &job, Duration::from_secs(60), |j| {
        status(j) == "succeeded"
    })
    .await;
    let case = a
        .post(server.url("/v1/cases"))
        .json(&quick_case(0.01))
        .send()
        .await
        .expect("POST /v1/cases");
    assert_eq!(case.status(), 201);
    let case: Value = case.json().await.expect("JSON");
    let sweep = a
        .post(server.url("/v1/sweeps"))
        .json(&json!({
            "case": quick_case(0.01),
            "parameter": "fluid.sound_speed",
            "values": [20.0],
        }))
        .send()
        .await
        .expect("POST /v1/sweeps");
    assert_eq!(sweep.status(), 201);
    let sweep: Value = sweep.json().await.expect("JSON");
    let study = a
        .post(server.url("/v1/studies"))
        .json(&json!({
            "case": quick_case(0.01),
            "refine": { "parameter": "particles_across", "values": [3, 4, 5] },
            "metrics": ["fountain.max"],
        }))
        .send()
        .await
        .expect("POST /v1/studies");
    assert_eq!(study.status(), 201);
    let study: Value = study.json().await.expect("JSON");
    World {
        a_rw,
        a_read,
        b_rw,
        admin,
        revoked,
        job,
        case: case["id"].as_str().expect("an id").to_string(),
        sweep: sweep["id"].as_str().expect("an id").to_string(),
        study: study["id"].as_str().expect("an id").to_string(),
        server,
    }
}

impl World {
    /// A route's path with tenant a's ids in it.
    fn path(&self, template: &str) -> String {
        let id = if template.starts_with("/v1/cases/") {
            &self.case
        } else if template.starts_with("/v1/sweeps/") {
            &self.sweep
        } else if template.starts_with("/v1/studies/") {
            &self.study
        } else {
            &self.job
        };
        template
            .replace("{id}", id)
            .replace("{index}", "0")
            .replace("{file}", "fountain.png")
            .replace("{name}", "plane_jet")
    }

    async fn call(&self, method: &Method, path: &str, auth: Option<&str>) -> (u16, Value, String) {
        let client = client();
        let mut request = client.request(method.clone(), self.server.url(path));
        if let Some(auth) = auth {
            request = request.header("authorization", auth);
        }
        if *method == Method::POST {
            request = request.json(&json!({}));
        }
        let response = request.send().await.expect("a response");
        let status = response.status().as_u16();
        let challenge = response
            .headers()
            .get("www-authenticate")
            .and_then(|v| v.to_str().ok())
            .unwrap_or_default()
            .to_string();
        let body = response.json::<Value>().await.unwrap_or(Value::Null);
        (status, body, challenge)
    }
}

fn bearer(token: &str) -> String {
    format!("Bearer {token}")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_route_refuses_missing_bad_revoked_unscoped_and_foreign_credentials() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let w = world(dir.path(), "info,tower_http=warn").await;
    let wrong = bearer(&format!("jetsph_{}", "0".repeat(64)));
    let revoked = bearer(&w.revoked);
    let a_read = bearer(&w.a_read);
    let a_rw = bearer(&w.a_rw);
    let b_rw = bearer(&w.b_rw);
    let admin = bearer(&w.admin);
    let mut checked = 0;
    for (method, template, access) in jetsph::server::access_table() {
        let method = Method::from_bytes(method.as_str().as_bytes()).expect("a method");
        let path = w.path(template);
        if access == Access::Public {
            continue;
        }
        let what = format!("{method} {path}");
        // No credential, a wrong one, a malformed one, a revoked one: 401 with the challenge.
        for (auth, code) in [
            (None, "missing_token"),
            (Some(wrong.as_str()), "invalid_token"),
            (Some("Basic YTpi"), "invalid_token"),
            (Some("Bearer not-a-token"), "invalid_token"),
            (Some(revoked.as_str()), "invalid_token"),
        ] {
            let (status, body, challenge) = w.call(&method, &path, auth).await;
            assert_eq!(status, 401, "{what} with {auth:?}: {body}");
            assert_eq!(body["error"]["code"], code, "{what}: {body}");
            assert!(challenge.starts_with("Bearer"), "{what}: {challenge:?}");
        }
        // Without the scope: 403.
        if access == Access::Scope(Scope::Submit) {
            let (status, body, _) = w.call(&method, &path, Some(&a_read)).await;
            assert_eq!(status, 403, "{what} with a read token: {body}");
            assert_eq!(body["error"]["code"], "insufficient_scope");
        }
        // Another tenant's ids: 404, as if they did not exist (and nothing happens to them).
        if template.contains("{id}") {
            let (status, body, _) = w.call(&method, &path, Some(&b_rw)).await;
            assert_eq!(status, 404, "{what} as tenant b: {body}");
            assert_eq!(body["error"]["code"], "not_found", "{what}: {body}");
            // The owner and an admin get past the check (deletes are left for the end).
            if method != Method::DELETE {
                for auth in [&a_rw, &admin] {
                    let (status, body, _) = w.call(&method, &path, Some(auth)).await;
                    assert!(
                        ![401, 403, 404].contains(&status),
                        "{what} as its tenant or an admin: {status} {body}"
                    );
                }
            }
        }
        checked += 1;
    }
    assert!(checked >= 25, "only {checked} routes checked");

    // Lists show a tenant its own rows only; an admin sees every tenant's.
    for list in ["/v1/jobs", "/v1/cases", "/v1/sweeps", "/v1/studies"] {
        let key = &list[4..];
        let (_, mine, _) = w.call(&Method::GET, list, Some(&a_rw)).await;
        let (_, theirs, _) = w.call(&Method::GET, list, Some(&b_rw)).await;
        let (_, all, _) = w.call(&Method::GET, list, Some(&admin)).await;
        let ids = |page: &Value| -> Vec<Value> {
            page[key]
                .as_array()
                .map(|rows| rows.iter().map(|r| r["id"].clone()).collect())
                .unwrap_or_default()
        };
        assert!(!ids(&mine).is_empty(), "{mine}");
        assert_eq!(
            ids(&theirs),
            Vec::<Value>::new(),
            "{list} as tenant b: {theirs}"
        );
        assert_eq!(ids(&all), ids(&mine), "{list} as an admin");
    }
    // A saved case of tenant a cannot be run by tenant b, which learns nothing of it.
    let response = bearer_client(&w.b_rw)
        .post(w.server.url("/v1/jobs"))
        .json(&json!({ "case_id": w.case }))
        .send()
        .await
        .expect("POST");
    let body = expect_error(response, 422, "invalid_request").await;
    assert!(body.to_string().contains("no saved case"), "{body}");

    // Deletes last: tenant b's left everything in place; tenant a's own work.
    for path in [
        format!("/v1/jobs/{}", w.job),
        format!("/v1/cases/{}", w.case),
        format!("/v1/sweeps/{}", w.sweep),
        format!("/v1/studies/{}", w.study),
    ] {
        let (status, ..) = w.call(&Method::GET, &path, Some(&a_rw)).await;
        assert_eq!(status, 200, "{path} survived tenant b's delete");
        // A batch cancelled above answers 409 until its running job has stopped.
        let deadline = Instant::now() + Duration::from_secs(60);
        let (status, body) = loop {
            let (status, body, _) = w.call(&Method::DELETE, &path, Some(&a_rw)).await;
            if status != 409 || Instant::now() > deadline {
                break (status, body);
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        };
        assert_eq!(status, 204, "{path}: {body}");
    }
    // The health check needs nothing, and ignores a bad credential.
    for auth in [None, Some(wrong.as_str())] {
        let (status, ..) = w.call(&Method::GET, "/healthz", auth).await;
        assert_eq!(status, 200);
    }
}

/// The progress WebSocket's upgrade request with `headers`.
async fn upgrade(server: &Server, path: &str, headers: &[(&str, &str)]) -> Result<Vec<Value>, u16> {
    let mut request = format!("{}{path}", server.ws_base)
        .into_client_request()
        .expect("a request");
    for (name, value) in headers {
        request.headers_mut().insert(
            tokio_tungstenite::tungstenite::http::HeaderName::from_bytes(name.as_bytes())
                .expect("a header name"),
            HeaderValue::from_str(value).expect("a header value"),
        );
    }
    match tokio_tungstenite::connect_async(request).await {
        Ok((mut socket, _)) => {
            let mut messages = Vec::new();
            while let Some(Ok(message)) = socket.next().await {
                if let Message::Text(text) = message {
                    messages.push(serde_json::from_str(text.as_str()).expect("JSON"));
                }
            }
            Ok(messages)
        }
        Err(tokio_tungstenite::tungstenite::Error::Http(response)) => {
            Err(response.status().as_u16())
        }
        Err(e) => panic!("the WebSocket failed: {e}"),
    }
}

async fn new_ticket(client: &reqwest::Client, server: &Server, job: &str) -> (u16, Value) {
    let response = client
        .post(server.url(&format!("/v1/jobs/{job}/progress-ticket")))
        .json(&json!({}))
        .send()
        .await
        .expect("POST");
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn progress_websockets_take_a_single_use_ticket_and_check_the_origin() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let w = world(dir.path(), "info,tower_http=warn").await;
    let a = bearer_client(&w.a_rw);
    let b = bearer_client(&w.b_rw);
    let progress = format!("/v1/jobs/{}/progress", w.job);

    // No ticket, a made-up one: refused before the upgrade.
    assert_eq!(upgrade(&w.server, &progress, &[]).await, Err(401));
    let fake = format!("{progress}?ticket={}", "ab".repeat(32));
    assert_eq!(upgrade(&w.server, &fake, &[]).await, Err(401));
    // The long-lived token in the URL is not a credential.
    let in_url = format!("{progress}?token={}&access_token={}", w.a_rw, w.a_rw);
    assert_eq!(upgrade(&w.server, &in_url, &[]).await, Err(401));

    // A ticket works once, for its job, from the server's own origin or none.
    let (status, ticket) = new_ticket(&a, &w.server, &w.job).await;
    assert_eq!(status, 201, "{ticket}");
    let url = ticket["url"].as_str().expect("a url").to_string();
    assert_eq!(
        url,
        format!(
            "{progress}?ticket={}",
            ticket["ticket"].as_str().unwrap_or("")
        )
    );
    let own_origin = w.server.base.clone();
    let messages = upgrade(&w.server, &url, &[("origin", own_origin.as_str())])
        .await
        .expect("the ticket opens the WebSocket");
    assert_eq!(
        messages.last().map(|m| m["type"].clone()),
        Some(json!("final"))
    );
    assert_eq!(
        upgrade(&w.server, &url, &[]).await,
        Err(401),
        "a used ticket"
    );

    // A ticket from a foreign origin: 403, and the ticket is not used up by the refusal.
    let (_, ticket) = new_ticket(&a, &w.server, &w.job).await;
    let url = ticket["url"].as_str().expect("a url").to_string();
    let refused = upgrade(&w.server, &url, &[("origin", "https://evil.example")]).await;
    assert_eq!(refused, Err(403));
    assert!(upgrade(&w.server, &url, &[]).await.is_ok());

    // A ticket for one job does not open another's progress.
    let other = submit(&a, &w.server, &json!({ "case": quick_case(0.01) })).await;
    let other = other["id"].as_str().expect("an id").to_string();
    let (_, ticket) = new_ticket(&a, &w.server, &w.job).await;
    let elsewhere = format!(
        "/v1/jobs/{other}/progress?ticket={}",
        ticket["ticket"].as_str().unwrap_or("")
    );
    assert_eq!(upgrade(&w.server, &elsewhere, &[]).await, Err(401));

    // Another tenant cannot get a ticket for the job, nor watch it with its own token.
    let (status, _) = new_ticket(&b, &w.server, &w.job).await;
    assert_eq!(status, 404);
    let header = bearer(&w.b_rw);
    assert_eq!(
        upgrade(&w.server, &progress, &[("authorization", header.as_str())]).await,
        Err(404)
    );
    // A client that can set headers may use its token, as for any other route.
    let header = bearer(&w.a_rw);
    assert!(
        upgrade(&w.server, &progress, &[("authorization", header.as_str())])
            .await
            .is_ok()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_browser_signs_in_with_a_cookie_and_cross_site_posts_are_refused() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let w = world(dir.path(), "debug,tower_http=trace,hyper=info,sqlx=debug").await;
    let plain = client();

    // Sign in: the cookie is HttpOnly and SameSite=Strict, and never holds the token.
    let response = plain
        .post(w.server.url("/v1/session"))
        .json(&json!({ "token": w.a_rw }))
        .send()
        .await
        .expect("POST /v1/session");
    assert_eq!(response.status(), 200);
    let cookie = response
        .headers()
        .get("set-cookie")
        .and_then(|v| v.to_str().ok())
        .expect("a cookie")
        .to_string();
    for attribute in ["HttpOnly", "SameSite=Strict", "Path=/"] {
        assert!(cookie.contains(attribute), "{cookie}");
    }
    assert!(
        !cookie.contains(&w.a_rw),
        "the cookie must not be the token: {cookie}"
    );
    let session = cookie.split(';').next().expect("name=value").to_string();
    let me: Value = response.json().await.expect("JSON");
    assert_eq!(me["tenant"], "a");
    assert_eq!(me["scopes"], json!(["read", "submit"]));

    let with_cookie = |method: Method, path: &str| {
        plain
            .request(method, w.server.url(path))
            .header("cookie", session.as_str())
    };
    let response = with_cookie(Method::GET, "/v1/jobs")
        .send()
        .await
        .expect("GET");
    assert_eq!(response.status(), 200);
    let response = with_cookie(Method::GET, "/v1/session")
        .send()
        .await
        .expect("GET");
    assert_eq!(
        response.json::<Value>().await.expect("JSON")["via"],
        "session"
    );
    // The cookie opens the progress WebSocket too (a browser sends it with the upgrade).
    let progress = format!("/v1/jobs/{}/progress", w.job);
    assert!(
        upgrade(&w.server, &progress, &[("cookie", session.as_str())])
            .await
            .is_ok()
    );

    // A page on another site: its browser would send the cookie only if SameSite allowed,
    // and the Origin check refuses the post whatever it sends.
    let job = json!({ "case": quick_case(0.01) });
    let response = with_cookie(Method::POST, "/v1/jobs")
        .header("origin", "https://evil.example")
        .json(&job)
        .send()
        .await
        .expect("POST");
    expect_error(response, 403, "origin_not_allowed").await;
    // A "simple" cross-site request (no preflight): text/plain, a form type, or no type.
    for content_type in [
        Some("text/plain"),
        Some("application/x-www-form-urlencoded"),
        Some("multipart/form-data; boundary=x"),
        None,
    ] {
        let mut request = with_cookie(Method::POST, "/v1/jobs").body(job.to_string());
        if let Some(content_type) = content_type {
            request = request.header("content-type", content_type);
        }
        let response = request.send().await.expect("POST");
        expect_error(response, 415, "unsupported_media_type").await;
    }
    // From the server's own origin the same post is fine.
    let response = with_cookie(Method::POST, "/v1/jobs")
        .header("origin", w.server.base.as_str())
        .json(&job)
        .send()
        .await
        .expect("POST");
    assert_eq!(response.status(), 202);

    // A bad token does not sign in; signing out ends the session.
    let response = plain
        .post(w.server.url("/v1/session"))
        .json(&json!({ "token": w.revoked }))
        .send()
        .await
        .expect("POST");
    expect_error(response, 401, "invalid_token").await;
    let response = with_cookie(Method::DELETE, "/v1/session")
        .send()
        .await
        .expect("DELETE");
    assert_eq!(response.status(), 204);
    let cleared = response
        .headers()
        .get("set-cookie")
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default();
    assert!(cleared.contains("Max-Age=0"), "{cleared}");
    let response = with_cookie(Method::GET, "/v1/jobs")
        .send()
        .await
        .expect("GET");
    expect_error(response, 401, "invalid_token").await;

    // Revoking a token ends its sessions at once.
    let response = plain
        .post(w.server.url("/v1/session"))
        .json(&json!({ "token": w.a_read }))
        .send()
        .await
        .expect("POST");
    let cookie = response.headers()["set-cookie"]
        .to_str()
        .expect("text")
        .split(';')
        .next()
        .expect("name=value")
        .to_string();
    let out = jetsph_token(dir.path(), &["revoke", "a-read"]);
    assert!(out.status.success());
    let response = plain
        .get(w.server.url("/v1/jobs"))
        .header("cookie", cookie.as_str())
        .send()
        .await
        .expect("GET");
    expect_error(response, 401, "invalid_token").await;

    // Nothing secret reached the log, at trace level: no token, session or ticket.
    let (_, ticket) = new_ticket(&bearer_client(&w.a_rw), &w.server, &w.job).await;
    let ticket = ticket["ticket"].as_str().expect("a ticket").to_string();
    let _ = upgrade(&w.server, &format!("{progress}?ticket={ticket}"), &[]).await;
    let session_secret = session.split('=').nth(1).expect("a value").to_string();
    let log = w.server.log();
    assert!(
        log.contains("/v1/jobs"),
        "the log should show requests at trace level"
    );
    for secret in [
        &w.a_rw,
        &w.b_rw,
        &w.admin,
        &w.revoked,
        &ticket,
        &session_secret,
    ] {
        assert!(
            !log.contains(secret.as_str()),
            "a secret in the log: {secret}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idempotency_key_belongs_to_its_tenant() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let a_token = create_token(dir.path(), "a", "a", "read,submit", "");
    let b_token = create_token(dir.path(), "b", "b", "read,submit", "");
    let server = Server::start(dir.path(), &[]);
    let (a, b) = (bearer_client(&a_token), bearer_client(&b_token));
    let post = |client: &reqwest::Client, body: Value| {
        client
            .post(server.url("/v1/jobs"))
            .header("idempotency-key", "nightly-1")
            .json(&body)
            .send()
    };
    let first = post(&a, json!({ "case": quick_case(0.01) }))
        .await
        .expect("POST");
    assert_eq!(first.status(), 202);
    let first: Value = first.json().await.expect("JSON");
    // The same key from tenant b, with another body: a job of its own, not a's replayed, not
    // a 422 that would tell it the key is taken.
    let theirs = post(&b, json!({ "case": quick_case(0.02) }))
        .await
        .expect("POST");
    assert_eq!(theirs.status(), 202);
    assert!(theirs.headers().get("idempotent-replayed").is_none());
    let theirs: Value = theirs.json().await.expect("JSON");
    assert_ne!(theirs["id"], first["id"]);
    assert_eq!(theirs["tenant"], "b");
    // Within a tenant the key still replays.
    let again = post(&a, json!({ "case": quick_case(0.01) }))
        .await
        .expect("POST");
    assert_eq!(again.headers()["idempotent-replayed"], "true");
    let again: Value = again.json().await.expect("JSON");
    assert_eq!(again["id"], first["id"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_open_server_serves_loopback_only_and_closes_when_a_token_exists() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &[]);
    let http = client();
    // Open: no token needed, as the README's commands expect; it says so at start-up.
    let me = get_json(&http, &server, "/v1/session").await;
    assert_eq!(
        (me["tenant"].clone(), me["open"].clone()),
        (json!("default"), json!(true))
    );
    assert!(server.log().contains("OPEN"), "{}", server.log());
    // A page whose DNS name was rebound to 127.0.0.1 is not loopback to the server.
    let response = http
        .get(server.url("/v1/jobs"))
        .header("host", "rebound.evil.example:8080")
        .send()
        .await
        .expect("GET");
    expect_error(response, 421, "host_not_allowed").await;
    // A page on another site cannot post jobs to it, even as a "simple" request.
    let job = json!({ "case": quick_case(0.01) });
    let response = http
        .post(server.url("/v1/jobs"))
        .header("origin", "http://evil.example")
        .json(&job)
        .send()
        .await
        .expect("POST");
    expect_error(response, 403, "origin_not_allowed").await;
    let response = http
        .post(server.url("/v1/jobs"))
        .header("content-type", "text/plain")
        .body(job.to_string())
        .send()
        .await
        .expect("POST");
    expect_error(response, 415, "unsupported_media_type").await;
    // `priority: i64::MIN` is a 422, not a panic.
    let response = http
        .post(server.url("/v1/jobs"))
        .header("content-type", "application/json")
        .body(format!(
            "{{\"case\": {}, \"priority\": -9223372036854775808}}",
            quick_case(0.01)
        ))
        .send()
        .await
        .expect("POST");
    let body = expect_error(response, 422, "invalid_request").await;
    assert_eq!(body["error"]["details"][0]["path"], "priority");

    // A token created while it runs closes it within a second or two.
    let token = create_token(dir.path(), "first", "default", "admin", "");
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let status = http
            .get(server.url("/v1/jobs"))
            .send()
            .await
            .expect("GET")
            .status();
        if status == 401 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "still open after the first token"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let jobs = get_json(&bearer_client(&token), &server, "/v1/jobs").await;
    assert!(jobs["jobs"].is_array());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_server_refuses_to_start_open_on_a_public_address() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_jetsph"))
        .args(["serve", "--bind", "0.0.0.0:0", "--data-dir"])
        .arg(dir.path())
        .env_remove("JETSPH_BIND")
        .output()
        .expect("jetsph serve runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("refusing to serve") && stderr.contains("jetsph token create"),
        "{stderr}"
    );
    // With a token it starts (and then needs it).
    let token = create_token(dir.path(), "admin", "default", "admin", "");
    let server = Server::start(dir.path(), &["--bind", "0.0.0.0:0"]);
    let port = server.base.rsplit(':').next().expect("a port").to_string();
    let local = format!("http://127.0.0.1:{port}/v1/jobs");
    assert_eq!(
        client().get(&local).send().await.expect("GET").status(),
        401
    );
    assert_eq!(
        bearer_client(&token)
            .get(&local)
            .send()
            .await
            .expect("GET")
            .status(),
        200
    );
}

#[test]
fn token_list_shows_no_secrets_and_revoke_needs_a_live_token() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let token = create_token(
        dir.path(),
        "ci",
        "lab",
        "submit",
        "queued_jobs=5,stored_bytes=1G",
    );
    let out = jetsph_token(dir.path(), &["list"]);
    assert!(out.status.success());
    let listing = String::from_utf8_lossy(&out.stdout);
    assert!(listing.contains("ci\tlab\tsubmit"), "{listing}");
    assert!(
        listing.contains("queued_jobs=5,stored_bytes=1073741824"),
        "{listing}"
    );
    assert!(
        !listing.contains(&token[7..]),
        "the listing shows the token"
    );
    // Bad input: a non-zero exit and a message.
    for args in [
        vec!["create", "--name", "x", "--scopes", "write"],
        vec!["create", "--name", "x", "--tenant", "Bad/Name"],
        vec!["create", "--name", "x", "--quota", "colour=3"],
        vec!["revoke", "nobody"],
    ] {
        let out = jetsph_token(dir.path(), &args);
        assert!(!out.status.success(), "{args:?}");
        assert!(!out.stderr.is_empty(), "{args:?}");
    }
    let out = jetsph_token(dir.path(), &["revoke", "ci"]);
    assert!(out.status.success());
    let out = jetsph_token(dir.path(), &["revoke", "ci"]);
    assert!(!out.status.success(), "revoked twice");
}
