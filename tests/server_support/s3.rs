//! A real S3-compatible server for the tests: moto's standalone server, installed from PyPI and
//! started by `scripts/test-s3.sh` (one per test process, stopped by the script's watchdog when
//! the process exits). A test that asks for it fails when it cannot be had.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::OnceLock;

/// The bucket the tests use.
pub const BUCKET: &str = "jetsph-test";

/// The endpoint URL of the test server (`http://127.0.0.1:PORT`).
pub fn endpoint() -> &'static str {
    static URL: OnceLock<String> = OnceLock::new();
    URL.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("jetsph-test-s3-{}", uuid::Uuid::new_v4()));
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/test-s3.sh");
        let output = Command::new("bash")
            .arg(&script)
            .arg("start")
            .arg(&dir)
            .arg(BUCKET)
            .arg(std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", script.display()));
        assert!(
            output.status.success(),
            "the S3 test server did not start ({}): {}",
            script.display(),
            String::from_utf8_lossy(&output.stderr)
        );
        String::from_utf8(output.stdout)
            .expect("the URL is text")
            .trim()
            .to_string()
    })
}

/// The `AWS_*` variables that point a process at the test server.
pub fn env() -> Vec<(String, String)> {
    [
        ("AWS_ENDPOINT", endpoint()),
        ("AWS_ALLOW_HTTP", "true"),
        ("AWS_ACCESS_KEY_ID", "testing"),
        ("AWS_SECRET_ACCESS_KEY", "testing"),
        ("AWS_DEFAULT_REGION", "us-east-1"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect()
}

/// A client of the test bucket, through the same crate the server uses.
pub fn bucket() -> object_store::aws::AmazonS3 {
    let mut builder = object_store::aws::AmazonS3Builder::new().with_bucket_name(BUCKET);
    for (key, value) in env() {
        if let Ok(key) = key
            .to_ascii_lowercase()
            .parse::<object_store::aws::AmazonS3ConfigKey>()
        {
            builder = builder.with_config(key, value);
        }
    }
    builder.build().expect("the test bucket's client")
}
