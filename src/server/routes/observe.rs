//! What every request goes through: a request id (the client's `x-request-id`, or a new one)
//! on its log lines and its response, and its latency in the node's HTTP histogram, by route
//! template. And `GET /metrics`, the node's counters and the cluster's queue in Prometheus'
//! text format.

use std::fmt::Write;
use std::time::Instant;

use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use tracing::Instrument;

use crate::server::error::ApiError;
use crate::server::metrics::label;
use crate::server::state::AppState;
use crate::server::store::JobStatus;

/// The header that carries a request's id, in and out.
pub const REQUEST_ID: &str = "x-request-id";

/// A client's request id, if it is short printable ASCII (anything else is replaced).
fn client_request_id(request: &Request) -> Option<String> {
    let value = request.headers().get(REQUEST_ID)?.to_str().ok()?;
    let ok = !value.is_empty()
        && value.len() <= 128
        && value
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.:".contains(&b));
    ok.then(|| value.to_string())
}

/// The middleware: a span with the request id around the handler, the id on the response,
/// and the latency recorded by route.
pub async fn observe(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let id = client_request_id(&request).unwrap_or_else(|| uuid::Uuid::new_v4().to_string());
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or("unmatched", |p| p.as_str())
        .to_string();
    let method = request.method().clone();
    let span = tracing::info_span!("request", request_id = %id, method = %method, route = %route);
    let started = Instant::now();
    let mut response = next.run(request).instrument(span.clone()).await;
    let took = started.elapsed();
    let status = response.status().as_u16();
    state
        .metrics()
        .http_request(method.as_str(), &route, status, took);
    span.in_scope(|| {
        tracing::debug!(status, millis = took.as_secs_f64() * 1e3, "request served");
    });
    if let Ok(value) = HeaderValue::from_str(&id) {
        response.headers_mut().insert(REQUEST_ID, value);
    }
    response
}

/// `GET /metrics`: Prometheus' text format.
pub async fn prometheus(State(state): State<AppState>) -> Result<Response, ApiError> {
    let mut out = String::with_capacity(8192);
    let counts = state.store().count_by_status().await?;
    out.push_str(
        "# HELP jetsph_jobs Jobs in the database, by status (the whole cluster's queue).\n",
    );
    out.push_str("# TYPE jetsph_jobs gauge\n");
    for status in JobStatus::ALL {
        let n = counts
            .iter()
            .find(|(s, _)| *s == status)
            .map_or(0, |(_, n)| *n);
        let _ = writeln!(out, "jetsph_jobs{{status=\"{}\"}} {n}", status.as_str());
    }
    out.push_str("# HELP jetsph_running_jobs Running jobs by the node that holds their lease.\n");
    out.push_str("# TYPE jetsph_running_jobs gauge\n");
    for (node, n) in state.store().running_by_owner().await? {
        let _ = writeln!(out, "jetsph_running_jobs{{node=\"{}\"}} {n}", label(&node));
    }
    out.push_str("# HELP jetsph_node_running_jobs Jobs running in this process now.\n");
    out.push_str("# TYPE jetsph_node_running_jobs gauge\n");
    let _ = writeln!(
        out,
        "jetsph_node_running_jobs{{node=\"{}\"}} {}",
        label(state.runs().owner()),
        state.runs().running_here()
    );
    out.push_str("# HELP jetsph_node_workers Workers configured on this node.\n");
    out.push_str("# TYPE jetsph_node_workers gauge\n");
    let _ = writeln!(
        out,
        "jetsph_node_workers{{node=\"{}\"}} {}",
        label(state.runs().owner()),
        state.settings().workers
    );
    out.push_str("# HELP jetsph_claim_busy_retries_total Claims this node retried after SQLite's busy timeout.\n");
    out.push_str("# TYPE jetsph_claim_busy_retries_total counter\n");
    let _ = writeln!(
        out,
        "jetsph_claim_busy_retries_total{{node=\"{}\"}} {}",
        label(state.runs().owner()),
        state.store().busy_retries()
    );
    state.metrics().render(&mut out);
    Ok((
        StatusCode::OK,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        )],
        out,
    )
        .into_response())
}
