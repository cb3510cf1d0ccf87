//! The dashboard in a real browser: headless Chromium (Debian's, installed by
//! `scripts/test-browser.sh` when missing) driven over WebDriver against the real `jetsph serve`
//! binary with a token, so that every page goes through the sign-in cookie.
//!
//! One walk through the product, in order: sign in with a token; the queue page shows a job
//! submitted elsewhere and follows it to the end without a reload; the smoke case pasted into
//! the new-job form is estimated, submitted, and its progress bar reaches 100%, its gauge plot
//! is drawn and a frame image loads; a bad parameter's 422 appears next to its field; a
//! running job is cancelled (and then deleted) from its page; a sweep's table and plot fill in;
//! every page fits 360 px; the queue page's weight and first paint are measured. No console
//! errors anywhere (the 4xx answers the test provokes aside). Screenshots go to
//! `JETSPH_SCREENSHOTS_DIR` (default `target/dashboard-screenshots`), with `measurements.json`.
//!
//! A browser that cannot be installed or started fails the test; it never skips.

mod server_support;
#[path = "dashboard_support/webdriver.rs"]
mod webdriver;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use server_support::{
    bearer_client, create_token, get_json, long_case, quick_case, smoke_case, Server,
};
use webdriver::Browser;

fn screenshots_dir() -> PathBuf {
    match std::env::var_os("JETSPH_SCREENSHOTS_DIR") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/dashboard-screenshots"),
    }
}

/// Fails on any console error but those the test provokes on purpose: 401 from the session
/// probe before signing in, and 422 from the checks of a bad form.
async fn assert_quiet_console(browser: &Browser, page: &str) {
    let bad: Vec<_> = browser
        .console()
        .await
        .into_iter()
        .filter(|(level, _, _)| level == "SEVERE")
        .filter(|(_, source, message)| {
            let provoked = source == "network"
                && message.contains("/v1/")
                && (message.contains("status of 422") || message.contains("status of 401"));
            !provoked
        })
        .collect();
    assert!(bad.is_empty(), "console errors on {page}: {bad:#?}");
}

/// Every visible form control has a label, and the page is no wider than the window.
async fn assert_labelled_and_fits(browser: &Browser, page: &str) {
    let unlabelled = browser
        .js(
            "return [...document.querySelectorAll('input, select, textarea')]
               .filter((e) => e.type !== 'hidden' && e.offsetParent !== null)
               .filter((e) => !(e.labels && e.labels.length) && !e.getAttribute('aria-label')
                              && !e.getAttribute('aria-labelledby'))
               .map((e) => e.id || e.name || e.outerHTML.slice(0, 80));",
            vec![],
        )
        .await;
    assert_eq!(unlabelled, json!([]), "unlabelled controls on {page}");
    let widths = browser
        .js(
            "return [document.documentElement.scrollWidth, window.innerWidth];",
            vec![],
        )
        .await;
    let (scroll, inner) = (
        widths[0].as_i64().unwrap_or(0),
        widths[1].as_i64().unwrap_or(0),
    );
    assert!(
        scroll <= inner,
        "{page} is {scroll} px wide in a {inner} px window"
    );
}

/// The queue page's load: bytes of every response body it needed, bytes transferred, first
/// paint and first contentful paint (ms after navigation start).
async fn queue_page_figures(browser: &Browser) -> Value {
    browser
        .js(
            "const nav = performance.getEntriesByType('navigation')[0];
             const resources = performance.getEntriesByType('resource');
             const paint = (name) => (performance.getEntriesByName(name)[0] || {}).startTime ?? null;
             const body = nav.encodedBodySize + resources.reduce((s, r) => s + r.encodedBodySize, 0);
             const transferred = nav.transferSize + resources.reduce((s, r) => s + r.transferSize, 0);
             return {
               requests: 1 + resources.length,
               body_bytes: body,
               transferred_bytes: transferred,
               first_paint_ms: paint('first-paint'),
               first_contentful_paint_ms: paint('first-contentful-paint'),
               dom_content_loaded_ms: nav.domContentLoadedEventEnd,
               resources: resources.map((r) => [r.name.replace(location.origin, ''), r.encodedBodySize, r.transferSize]),
             };",
            vec![],
        )
        .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_in_a_real_browser() {
    let started = Instant::now();
    let shots = screenshots_dir();
    let dir = tempfile::tempdir().expect("a temp dir");
    let token = create_token(dir.path(), "dashboard", "lab", "read,submit", "");
    // The cancelled job is long on purpose: the estimate (from a rate measured on this
    // loaded machine) must not refuse it.
    let server = Server::start(dir.path(), &["--max-wall-seconds", "86400"]);
    let api = bearer_client(&token);
    let mut browser = Browser::start(1280, 1000).await;
    let mut figures = json!({});

    // Signing in: the token goes once to POST /v1/session; the cookie is HttpOnly.
    browser.goto(&server.url("/")).await;
    browser
        .wait_for(
            "the sign-in form",
            "return !!document.getElementById('token')",
            Duration::from_secs(10),
        )
        .await;
    browser.screenshot(&shots.join("sign-in.png")).await;
    browser.type_into("#token", &token).await;
    browser.click("#signin button[type=submit]").await;
    browser
        .wait_for("the queue page", "return !!document.getElementById('counts') && document.getElementById('who').innerText.includes('lab')", Duration::from_secs(10))
        .await;
    let cookie_seen_by_script = browser.js("return document.cookie", vec![]).await;
    assert_eq!(
        cookie_seen_by_script,
        json!(""),
        "the session cookie must be HttpOnly"
    );
    let stored = browser
        .js(
            "return JSON.stringify(localStorage) + JSON.stringify(sessionStorage) + location.href",
            vec![],
        )
        .await;
    assert!(
        !stored.as_str().unwrap_or_default().contains(&token[7..]),
        "the token is kept somewhere: {stored}"
    );
    assert_quiet_console(&browser, "sign-in").await;

    // The queue page follows a job submitted elsewhere, with no reload.
    browser
        .js("window.__sameDocument = 'yes'; return true;", vec![])
        .await;
    let mut elsewhere = quick_case(0.05);
    elsewhere["name"] = json!("submitted-elsewhere");
    let job = server_support::submit(
        &api,
        &server,
        &json!({ "case": elsewhere, "tags": ["via-api"] }),
    )
    .await;
    let elsewhere_id = job["id"].as_str().expect("an id").to_string();
    browser
        .wait_for(
            "the queue page to show the job finished",
            &format!(
                "const a = document.querySelector('#jobs a[href=\"/jobs/{elsewhere_id}\"]');
                 return a && a.closest('tr').querySelector('.status').textContent === 'succeeded'
                        && window.__sameDocument === 'yes';"
            ),
            Duration::from_secs(90),
        )
        .await;
    browser
        .wait_for(
            "the counts",
            "return document.querySelector('[data-status=succeeded] .n').textContent === '1'",
            Duration::from_secs(15),
        )
        .await;
    assert_quiet_console(&browser, "the queue").await;

    // The smoke case pasted into the form: estimated as it is typed, then submitted.
    browser.goto(&server.url("/new")).await;
    browser.click("input[name=mode][value=case]").await;
    let smoke = serde_json::to_string_pretty(&smoke_case()).expect("JSON");
    browser
        .js(
            "const t = document.getElementById('case-json'); t.value = arguments[0];
             t.dispatchEvent(new Event('input', { bubbles: true })); return true;",
            vec![json!(smoke)],
        )
        .await;
    let particles = browser
        .wait_for(
            "the estimate",
            "const e = document.getElementById('estimate-particles'); return e && e.textContent",
            Duration::from_secs(10),
        )
        .await;
    assert!(
        particles
            .as_str()
            .is_some_and(|p| p.chars().any(|c| c.is_ascii_digit())),
        "{particles}"
    );
    browser.screenshot(&shots.join("new-job-case.png")).await;
    browser.click("#submit").await;
    let path = browser
        .wait_for(
            "the job page",
            "return location.pathname.startsWith('/jobs/') && location.pathname",
            Duration::from_secs(10),
        )
        .await;
    let smoke_id = path
        .as_str()
        .expect("a path")
        .trim_start_matches("/jobs/")
        .to_string();
    let mut seen = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let state = browser
            .js(
                "const bar = document.getElementById('job-progress');
                 const status = document.querySelector('[data-fact=status]');
                 return [bar ? bar.value : null, status ? status.textContent : ''];",
                vec![],
            )
            .await;
        let progress = state[0].as_f64().unwrap_or(0.0);
        if seen.last() != Some(&progress) {
            seen.push(progress);
        }
        if progress >= 1.0 && state[1] == "succeeded" {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the progress bar stopped at {seen:?}: {state}\n{}",
            server.log()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    figures["smoke_progress_values_seen"] = json!(seen);
    // A gauge plot drawn: samples in it, and pixels of its line's colour on the canvas.
    let drawn = browser
        .wait_for(
            "the fountain plot drawn",
            "const c = document.querySelector('canvas[data-gauge=fountain]');
             if (!c || !(Number(c.dataset.points) > 1)) return 0;
             const colour = getComputedStyle(document.documentElement).getPropertyValue('--plot-1').trim();
             const probe = document.createElement('canvas').getContext('2d');
             probe.fillStyle = colour; probe.fillRect(0, 0, 1, 1);
             const [r, g, b] = probe.getImageData(0, 0, 1, 1).data;
             const data = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
             let n = 0;
             for (let i = 0; i < data.length; i += 4) {
               if (Math.abs(data[i] - r) + Math.abs(data[i + 1] - g) + Math.abs(data[i + 2] - b) < 60 && data[i + 3] > 200) n++;
             }
             return n > 30 ? n : 0;",
            Duration::from_secs(15),
        )
        .await;
    figures["fountain_plot_line_pixels"] = drawn;
    browser
        .wait_for(
            "a frame image",
            "const i = document.getElementById('frame-image');
             return i && i.complete && i.naturalWidth > 0 && i.src.startsWith('blob:');",
            Duration::from_secs(30),
        )
        .await;
    browser
        .wait_for(
            "the summary table",
            "return document.querySelector('#summary table') !== null",
            Duration::from_secs(10),
        )
        .await;
    browser.screenshot(&shots.join("job-finished.png")).await;
    assert_labelled_and_fits(&browser, "a finished job").await;
    assert_quiet_console(&browser, "the smoke job").await;

    // A bad parameter: the 422's message next to the field its path names, as typed and on
    // submit.
    browser.goto(&server.url("/new")).await;
    browser.find("#p-froude").await;
    browser.type_into("#p-froude", "-1").await;
    let live = browser
        .wait_for(
            "the froude error",
            "return document.getElementById('err-parameters-froude').textContent",
            Duration::from_secs(10),
        )
        .await;
    let beside = browser
        .js(
            "const input = document.getElementById('p-froude');
             return input.getAttribute('aria-invalid') === 'true'
                 && input.closest('.field').contains(document.getElementById('err-parameters-froude'))
                 && input.getAttribute('aria-describedby').includes('err-parameters-froude');",
            vec![],
        )
        .await;
    assert_eq!(
        beside,
        json!(true),
        "the error sits beside its field: {live}"
    );
    browser.click("#submit").await;
    browser
        .wait_for(
            "the submission's 422 at the field",
            "return document.activeElement && document.activeElement.id === 'p-froude'
                 && document.getElementById('err-parameters-froude').textContent !== '';",
            Duration::from_secs(10),
        )
        .await;
    figures["froude_error"] = live;
    browser.screenshot(&shots.join("new-job-422.png")).await;
    assert_labelled_and_fits(&browser, "the new-job form").await;
    assert_quiet_console(&browser, "the new-job form").await;

    // Cancel a running job from its page (with the confirmation), then delete it.
    let mut long = long_case(3.0);
    long["name"] = json!("cancel-me");
    long["time"]["output_interval"] = json!(0.05);
    long["time"]["sample_interval"] = json!(0.005);
    let job = server_support::submit(&api, &server, &json!({ "case": long })).await;
    let long_id = job["id"].as_str().expect("an id").to_string();
    browser.goto(&server.url(&format!("/jobs/{long_id}"))).await;
    browser
        .wait_for(
            "the job running with live plots",
            "return document.querySelector('[data-fact=status]')?.textContent === 'running'
                 && document.getElementById('job-progress').value > 0
                 && Number(document.querySelector('canvas[data-gauge=fountain]')?.dataset.points) > 10
                 && document.getElementById('frame-image')?.naturalWidth > 0;",
            Duration::from_secs(60),
        )
        .await;
    browser.screenshot(&shots.join("job-running.png")).await;
    browser.click("#cancel").await;
    confirm(&browser).await;
    browser
        .wait_for(
            "the job cancelled",
            "return document.querySelector('[data-fact=status]')?.textContent === 'cancelled'",
            Duration::from_secs(30),
        )
        .await;
    let cancelled = get_json(&api, &server, &format!("/v1/jobs/{long_id}")).await;
    assert_eq!(cancelled["status"], "cancelled", "{cancelled}");
    browser.click("#delete").await;
    confirm(&browser).await;
    browser
        .wait_for(
            "the queue after the delete",
            "return location.pathname === '/'",
            Duration::from_secs(10),
        )
        .await;
    let gone = api
        .get(server.url(&format!("/v1/jobs/{long_id}")))
        .send()
        .await
        .expect("GET");
    assert_eq!(gone.status().as_u16(), 404);
    assert_quiet_console(&browser, "cancel and delete").await;

    // A sweep: its table and plot fill in as its jobs finish.
    let answer = api
        .post(server.url("/v1/sweeps"))
        .json(&json!({ "case": quick_case(0.05), "parameter": "inlets[0].speed", "values": [1.5, 2.0] }))
        .send()
        .await
        .expect("POST /v1/sweeps");
    assert_eq!(answer.status().as_u16(), 201);
    let sweep: Value = answer.json().await.expect("JSON");
    let sweep_id = sweep["id"].as_str().expect("an id").to_string();
    browser.goto(&server.url("/sweeps")).await;
    browser
        .wait_for(
            "the sweep listed",
            &format!("return !!document.querySelector('#sweeps a[href=\"/sweeps/{sweep_id}\"]')"),
            Duration::from_secs(10),
        )
        .await;
    browser
        .goto(&server.url(&format!("/sweeps/{sweep_id}")))
        .await;
    browser
        .wait_for(
            "the sweep's table and plot",
            "const rows = [...document.querySelectorAll('#sweep-rows tbody tr')];
             const img = document.getElementById('plot-image');
             return rows.length === 2 && rows.every((r) => r.querySelector('.status').textContent === 'succeeded')
                 && img && img.complete && img.naturalWidth > 0;",
            Duration::from_secs(120),
        )
        .await;
    browser.screenshot(&shots.join("sweep.png")).await;
    assert_labelled_and_fits(&browser, "a sweep").await;
    assert_quiet_console(&browser, "the sweep").await;

    // The queue page with history: its weight and first paint (loopback; the figures go to
    // measurements.json), then every page at 360 px.
    // The first load with an empty cache (every byte crosses the wire), then two warm ones.
    let mut loads = Vec::new();
    for i in 0..3 {
        if i == 0 {
            browser.cdp("Network.clearBrowserCache", json!({})).await;
        }
        browser.goto(&server.url("/")).await;
        browser
            .wait_for(
                "the jobs table",
                "return document.querySelectorAll('#jobs tbody tr').length >= 4",
                Duration::from_secs(15),
            )
            .await;
        loads.push(queue_page_figures(&browser).await);
    }
    browser.screenshot(&shots.join("queue.png")).await;
    assert_labelled_and_fits(&browser, "the queue").await;
    let cold = loads[0]["transferred_bytes"].as_f64().unwrap_or(f64::MAX);
    assert!(
        cold < 300_000.0,
        "the queue page transferred {cold} bytes: {}",
        loads[0]
    );
    assert!(
        cold > 20_000.0,
        "a cold load moves the dashboard's files: {}",
        loads[0]
    );
    figures["queue_page_loads"] = json!(loads);

    browser.set_size(360, 800).await;
    for (page, url, ready, shot) in [
        (
            "the queue at 360 px",
            "/".to_string(),
            "document.querySelectorAll('#jobs tbody tr').length >= 4",
            "queue-360.png",
        ),
        (
            "the form at 360 px",
            "/new".to_string(),
            "!!document.getElementById('estimate-particles')",
            "new-job-360.png",
        ),
        (
            "a job at 360 px",
            format!("/jobs/{smoke_id}"),
            "document.getElementById('frame-image')?.naturalWidth > 0",
            "job-360.png",
        ),
    ] {
        browser.goto(&server.url(&url)).await;
        browser
            .wait_for(page, &format!("return {ready};"), Duration::from_secs(20))
            .await;
        browser.screenshot(&shots.join(shot)).await;
        assert_labelled_and_fits(&browser, page).await;
    }
    assert_quiet_console(&browser, "the 360 px pages").await;

    figures["test_seconds"] = json!(started.elapsed().as_secs_f64());
    std::fs::create_dir_all(&shots).expect("the screenshots folder");
    std::fs::write(
        shots.join("measurements.json"),
        serde_json::to_string_pretty(&figures).expect("JSON"),
    )
    .expect("measurements.json");
    println!(
        "dashboard screenshots and measurements in {}",
        shots.display()
    );
    println!("{}", serde_json::to_string_pretty(&figures).expect("JSON"));
}

/// Without a browser: every page is the shell, with a strict policy; the files are embedded,
/// revalidated by ETag; an unknown file is the API's JSON 404.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pages_and_files_are_served_from_the_binary() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let server = Server::start(dir.path(), &["--workers", "0"]);
    let client = server_support::client();
    for path in [
        "/",
        "/new",
        "/jobs/abc",
        "/sweeps",
        "/sweeps/abc",
        "/studies/abc",
    ] {
        let response = client.get(server.url(path)).send().await.expect("GET");
        assert_eq!(response.status().as_u16(), 200, "{path}");
        let policy = response
            .headers()
            .get("content-security-policy")
            .and_then(|v| v.to_str().ok())
            .unwrap_or_default()
            .to_string();
        assert!(
            policy.contains("default-src 'none'") && policy.contains("script-src 'self'"),
            "{path}: {policy}"
        );
        let text = response.text().await.expect("a body");
        assert!(
            text.contains("<script type=\"module\" src=\"/ui/app.js\">"),
            "{path}"
        );
        // Nothing from elsewhere: no absolute URL in the shell.
        assert!(
            !text.contains("http://") && !text.contains("https://"),
            "{path}"
        );
    }
    let response = client
        .get(server.url("/ui/app.js"))
        .send()
        .await
        .expect("GET");
    assert_eq!(response.status().as_u16(), 200);
    assert!(response.headers()["content-type"]
        .to_str()
        .unwrap_or_default()
        .starts_with("text/javascript"));
    let etag = response.headers()["etag"]
        .to_str()
        .expect("an ETag")
        .to_string();
    let again = client
        .get(server.url("/ui/app.js"))
        .header("if-none-match", &etag)
        .send()
        .await
        .expect("GET");
    assert_eq!(again.status().as_u16(), 304);
    let missing = client
        .get(server.url("/ui/nothing.js"))
        .send()
        .await
        .expect("GET");
    server_support::expect_error(missing, 404, "not_found").await;
}

/// Answers yes in the dashboard's confirmation dialog, once it is open.
async fn confirm(browser: &Browser) {
    browser
        .wait_for(
            "the confirmation",
            "return document.getElementById('confirm').open",
            Duration::from_secs(5),
        )
        .await;
    browser.click("#confirm-yes").await;
}
