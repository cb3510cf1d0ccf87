//! A real PostgreSQL for the tests: the server named by `JETSPH_TEST_POSTGRES_URL` (`.ci/run`
//! starts one for the whole run), or else one this test process starts itself with
//! `scripts/test-postgres.sh` in a temporary folder, stopped by the script's watchdog when the
//! process exits. Each test gets a database of its own. A test that asks for PostgreSQL fails
//! (it never skips) when no server can be had.
//!
//! Shared by the library's store tests and the integration tests (`#[path]`), so it uses only
//! the standard library, sqlx and uuid.
#![allow(dead_code)]

use std::path::Path;
use std::process::Command;
use std::sync::OnceLock;

use sqlx::Connection;

/// The URL of the test server (its `postgres` database).
pub fn server_url() -> &'static str {
    static URL: OnceLock<String> = OnceLock::new();
    URL.get_or_init(|| {
        if let Ok(url) = std::env::var("JETSPH_TEST_POSTGRES_URL") {
            if !url.is_empty() {
                return url;
            }
        }
        let dir = std::env::temp_dir().join(format!("jetsph-test-pg-{}", uuid::Uuid::new_v4()));
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/test-postgres.sh");
        let output = Command::new("bash")
            .arg(&script)
            .arg("start")
            .arg(&dir)
            .arg(std::process::id().to_string())
            .stdin(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", script.display()));
        assert!(
            output.status.success(),
            "PostgreSQL did not start ({}): {}",
            script.display(),
            String::from_utf8_lossy(&output.stderr)
        );
        String::from_utf8(output.stdout)
            .expect("the URL is text")
            .trim()
            .to_string()
    })
}

/// `url` with its database name replaced by `name`.
fn with_database(url: &str, name: &str) -> String {
    let (head, query) = match url.split_once('?') {
        Some((head, query)) => (head, format!("?{query}")),
        None => (url, String::new()),
    };
    let scheme_end = head.find("://").map_or(0, |i| i + 3);
    let base = match head[scheme_end..].find('/') {
        Some(slash) => &head[..scheme_end + slash],
        None => head,
    };
    format!("{base}/{name}{query}")
}

/// A new, empty database on the test server; returns its URL.
pub async fn fresh_database() -> String {
    let server = server_url();
    let name = format!("jetsph_test_{}", uuid::Uuid::new_v4().simple());
    let mut admin = sqlx::PgConnection::connect(server)
        .await
        .unwrap_or_else(|e| panic!("cannot connect to the test PostgreSQL at {server}: {e}"));
    sqlx::query(&format!("CREATE DATABASE {name}"))
        .execute(&mut admin)
        .await
        .expect("CREATE DATABASE");
    let _ = admin.close().await;
    with_database(server, &name)
}

/// [`fresh_database`] from synchronous code (a test that has no runtime yet).
pub fn fresh_database_blocking() -> String {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("a runtime");
    runtime.block_on(fresh_database())
}

#[test]
fn database_names_replace_the_path_and_keep_the_query() {
    assert_eq!(
        with_database("postgres://u@localhost/postgres?host=/tmp/x", "t1"),
        "postgres://u@localhost/t1?host=/tmp/x"
    );
    assert_eq!(
        with_database("postgres://u:p@db:5432/jetsph", "t2"),
        "postgres://u:p@db:5432/t2"
    );
    assert_eq!(with_database("postgres://db", "t3"), "postgres://db/t3");
}
