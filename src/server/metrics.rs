//! What a node counts for Prometheus: HTTP latency, claim latency, job durations, fluid
//! particle updates. Gauges that the database knows (queue depth by status, running jobs by
//! node) are read from it at each scrape by the route that renders this, so every node
//! reports the same cluster-wide queue and its own counters.
//!
//! The text format is Prometheus' exposition format 0.0.4; histograms have fixed buckets.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

/// Upper bounds of the HTTP latency buckets, seconds.
const HTTP_BUCKETS: &[f64] = &[
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0,
];
/// Upper bounds of the claim latency buckets, seconds.
const CLAIM_BUCKETS: &[f64] = &[
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0,
];
/// Upper bounds of the job duration buckets, seconds.
const JOB_BUCKETS: &[f64] = &[1.0, 5.0, 15.0, 60.0, 300.0, 900.0, 3600.0, 14400.0];

#[derive(Clone, Debug)]
struct Histogram {
    bounds: &'static [f64],
    counts: Vec<u64>,
    sum: f64,
    count: u64,
}

impl Histogram {
    fn new(bounds: &'static [f64]) -> Self {
        Self {
            bounds,
            counts: vec![0; bounds.len()],
            sum: 0.0,
            count: 0,
        }
    }

    fn observe(&mut self, value: f64) {
        for (bound, count) in self.bounds.iter().zip(&mut self.counts) {
            if value <= *bound {
                *count += 1;
            }
        }
        self.sum += value;
        self.count += 1;
    }

    fn render(&self, out: &mut String, name: &str, labels: &str) {
        let sep = if labels.is_empty() { "" } else { "," };
        for (bound, count) in self.bounds.iter().zip(&self.counts) {
            let _ = writeln!(out, "{name}_bucket{{{labels}{sep}le=\"{bound}\"}} {count}");
        }
        let _ = writeln!(
            out,
            "{name}_bucket{{{labels}{sep}le=\"+Inf\"}} {}",
            self.count
        );
        let braces = if labels.is_empty() {
            String::new()
        } else {
            format!("{{{labels}}}")
        };
        let _ = writeln!(out, "{name}_sum{braces} {}", self.sum);
        let _ = writeln!(out, "{name}_count{braces} {}", self.count);
    }
}

#[derive(Debug, Default)]
struct Counters {
    /// (method, route, status) -> latency.
    http: BTreeMap<(String, String, u16), Histogram>,
    claims: Option<Histogram>,
    claimed: u64,
    /// Final status -> wall duration of the run.
    jobs: BTreeMap<String, Histogram>,
    fluid_particle_updates: u64,
    stepping_seconds: f64,
    last_updates_per_second: Option<f64>,
}

/// A node's counters; shared by the API and the workers.
#[derive(Debug, Default)]
pub struct Metrics {
    counters: Mutex<Counters>,
}

/// A label value with `\`, `"` and newlines escaped.
pub fn label(value: &str) -> String {
    value
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

impl Metrics {
    fn lock(&self) -> MutexGuard<'_, Counters> {
        // Plain counters: a panic mid-update leaves at worst one sample missing.
        self.counters
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// One HTTP request: `route` is the matched route's template (`/v1/jobs/{id}`), so that
    /// job ids do not become labels.
    pub fn http_request(&self, method: &str, route: &str, status: u16, took: Duration) {
        self.lock()
            .http
            .entry((method.to_string(), route.to_string(), status))
            .or_insert_with(|| Histogram::new(HTTP_BUCKETS))
            .observe(took.as_secs_f64());
    }

    /// One claim attempt of a worker (whether or not it found a job).
    pub fn claim(&self, took: Duration, found: bool) {
        let mut counters = self.lock();
        counters
            .claims
            .get_or_insert_with(|| Histogram::new(CLAIM_BUCKETS))
            .observe(took.as_secs_f64());
        if found {
            counters.claimed += 1;
        }
    }

    /// A run that ended here: its status, wall time, and the fluid particle updates it made
    /// (fluid particles times rate evaluations) over its stepping seconds.
    pub fn job_finished(
        &self,
        status: &str,
        took: Duration,
        fluid_particle_updates: u64,
        stepping_seconds: f64,
    ) {
        let mut counters = self.lock();
        counters
            .jobs
            .entry(status.to_string())
            .or_insert_with(|| Histogram::new(JOB_BUCKETS))
            .observe(took.as_secs_f64());
        counters.fluid_particle_updates += fluid_particle_updates;
        if stepping_seconds > 0.0 {
            counters.stepping_seconds += stepping_seconds;
            counters.last_updates_per_second =
                Some(fluid_particle_updates as f64 / stepping_seconds);
        }
    }

    /// The counters in Prometheus' text format.
    pub fn render(&self, out: &mut String) {
        let counters = self.lock();
        out.push_str(
            "# HELP jetsph_http_request_duration_seconds HTTP request latency, by route.\n",
        );
        out.push_str("# TYPE jetsph_http_request_duration_seconds histogram\n");
        for ((method, route, status), histogram) in &counters.http {
            let labels = format!(
                "method=\"{}\",route=\"{}\",status=\"{status}\"",
                label(method),
                label(route)
            );
            histogram.render(out, "jetsph_http_request_duration_seconds", &labels);
        }
        out.push_str(
            "# HELP jetsph_claim_duration_seconds Time a worker's claim on the queue took.\n",
        );
        out.push_str("# TYPE jetsph_claim_duration_seconds histogram\n");
        if let Some(claims) = &counters.claims {
            claims.render(out, "jetsph_claim_duration_seconds", "");
        }
        out.push_str("# HELP jetsph_jobs_claimed_total Jobs this node's workers claimed.\n");
        out.push_str("# TYPE jetsph_jobs_claimed_total counter\n");
        let _ = writeln!(out, "jetsph_jobs_claimed_total {}", counters.claimed);
        out.push_str("# HELP jetsph_job_duration_seconds Wall time of the runs that ended on this node, by status.\n");
        out.push_str("# TYPE jetsph_job_duration_seconds histogram\n");
        for (status, histogram) in &counters.jobs {
            let labels = format!("status=\"{}\"", label(status));
            histogram.render(out, "jetsph_job_duration_seconds", &labels);
        }
        out.push_str("# HELP jetsph_fluid_particle_updates_total Fluid particles times rate evaluations, summed over the runs that ended on this node.\n");
        out.push_str("# TYPE jetsph_fluid_particle_updates_total counter\n");
        let _ = writeln!(
            out,
            "jetsph_fluid_particle_updates_total {}",
            counters.fluid_particle_updates
        );
        out.push_str(
            "# HELP jetsph_stepping_seconds_total Wall seconds of stepping of those runs.\n",
        );
        out.push_str("# TYPE jetsph_stepping_seconds_total counter\n");
        let _ = writeln!(
            out,
            "jetsph_stepping_seconds_total {}",
            counters.stepping_seconds
        );
        out.push_str("# HELP jetsph_fluid_particle_updates_per_second Of the last run that ended on this node (updates over stepping seconds).\n");
        out.push_str("# TYPE jetsph_fluid_particle_updates_per_second gauge\n");
        if let Some(rate) = counters.last_updates_per_second {
            let _ = writeln!(out, "jetsph_fluid_particle_updates_per_second {rate}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histograms_are_cumulative_and_labels_escaped() {
        let metrics = Metrics::default();
        metrics.http_request("GET", "/v1/jobs/{id}", 200, Duration::from_millis(3));
        metrics.http_request("GET", "/v1/jobs/{id}", 200, Duration::from_millis(30));
        metrics.claim(Duration::from_micros(800), true);
        metrics.job_finished("succeeded", Duration::from_secs(2), 6_000_000, 2.0);
        let mut text = String::new();
        metrics.render(&mut text);
        let line = |prefix: &str| {
            text.lines()
                .find(|l| l.starts_with(prefix))
                .unwrap_or_else(|| panic!("no line {prefix} in\n{text}"))
                .to_string()
        };
        let route = "method=\"GET\",route=\"/v1/jobs/{id}\",status=\"200\"";
        assert!(line(&format!(
            "jetsph_http_request_duration_seconds_bucket{{{route},le=\"0.005\"}}"
        ))
        .ends_with(" 1"));
        assert!(line(&format!(
            "jetsph_http_request_duration_seconds_bucket{{{route},le=\"0.05\"}}"
        ))
        .ends_with(" 2"));
        assert!(line(&format!(
            "jetsph_http_request_duration_seconds_count{{{route}}}"
        ))
        .ends_with(" 2"));
        assert!(line("jetsph_claim_duration_seconds_bucket{le=\"0.001\"}").ends_with(" 1"));
        assert_eq!(
            line("jetsph_jobs_claimed_total"),
            "jetsph_jobs_claimed_total 1"
        );
        assert_eq!(
            line("jetsph_fluid_particle_updates_per_second"),
            "jetsph_fluid_particle_updates_per_second 3000000"
        );
        assert_eq!(label("a\"b\\c\nd"), "a\\\"b\\\\c\\nd");
    }
}
