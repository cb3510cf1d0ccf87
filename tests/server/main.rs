//! The server through real HTTP and WebSocket clients against the real `jetsph serve` binary,
//! one module per concern, in one test binary: the support module and the test code are
//! compiled and linked once instead of once per file (CI's build time). The tests that must be
//! alone in their process stay binaries of their own: `server_estimate` (it times the solver),
//! `server_latency` (a measurement), `server_failpoints` and `cluster` (they kill processes
//! and start node sets), and `dashboard` (a browser).

// `#[macro_use]`: the support module's `on_both_databases!` serves every module below.
#[macro_use]
#[path = "../server_support/mod.rs"]
mod server_support;

mod api;
mod auth;
mod jobs;
mod limits;
mod newcomer;
mod openapi;
mod quotas;
mod recovery;
mod refined_sweeps;
mod resolution;
mod s3;
mod studies;
