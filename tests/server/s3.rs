//! Results in S3-compatible storage (`--store s3://bucket/prefix`), against a real S3 server
//! (moto's, started by `scripts/test-s3.sh`): the worker uploads frames, the summary and the
//! series; the API streams frames and draws pictures from the bucket; the node keeps no copy;
//! deleting the job deletes its objects. A resolution study on PostgreSQL and S3 (the cluster's
//! set-up) tabulates and plots its levels, and its deletion removes every level's objects.

use crate::server_support;

use std::time::{Duration, Instant};

use futures_util::TryStreamExt;
use object_store::path::Path as Key;
use object_store::ObjectStore;
use serde_json::json;
use server_support::*;

async fn keys_under(prefix: &str) -> Vec<String> {
    let bucket = s3::bucket();
    let prefix = Key::from(prefix);
    let metas: Vec<_> = bucket
        .list(Some(&prefix))
        .try_collect()
        .await
        .expect("the bucket lists");
    let mut keys: Vec<String> = metas.into_iter().map(|m| m.location.to_string()).collect();
    keys.sort();
    keys
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_stores_its_files_in_s3_and_its_deletion_removes_them() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let prefix = format!("run-{}", uuid::Uuid::new_v4().simple());
    let store = format!("s3://{}/{prefix}", s3::BUCKET);
    let server = Server::start_role_env(
        "serve",
        dir.path(),
        &[
            "--workers",
            "1",
            "--threads-per-job",
            "1",
            "--lease-seconds",
            "2",
            "--store",
            &store,
        ],
        &s3::env(),
    );
    let client = client();
    let job = submit(&client, &server, &json!({ "case": smoke_case() })).await;
    let id = job["id"].as_str().expect("id").to_string();
    let done = wait_for(&client, &server, &id, Duration::from_secs(90), |j| {
        status(j) == "succeeded" || status(j) == "failed"
    })
    .await;
    assert_eq!(status(&done), "succeeded", "{done}\n{}", server.log());

    let keys = keys_under(&format!("{prefix}/jobs/{id}")).await;
    let job_prefix = format!("{prefix}/jobs/{id}/");
    let relative: Vec<&str> = keys
        .iter()
        .filter_map(|k| k.strip_prefix(&job_prefix))
        .collect();
    assert!(relative.contains(&"summary.json"), "{relative:?}");
    assert!(relative.contains(&"gauges.csv"), "{relative:?}");
    let frames = get_json(&client, &server, &format!("/v1/jobs/{id}/frames")).await;
    let listed = frames["frames"].as_array().expect("frames");
    assert!(!listed.is_empty(), "{frames}");
    for frame in listed {
        let index = frame["index"].as_i64().expect("index");
        for ext in ["vtu", "csv"] {
            let name = format!("frames/frame_{index:04}.{ext}");
            assert!(
                relative.contains(&name.as_str()),
                "{name} not in {relative:?}"
            );
        }
    }
    // The node kept no copy: everything is in the bucket.
    assert!(
        !dir.path().join("jobs").join(&id).exists()
            && !dir.path().join("scratch").join(&id).exists(),
        "the run's files stayed on the node"
    );

    // The API streams a frame and draws a picture from the bucket.
    let response = client
        .get(server.url(&format!("/v1/jobs/{id}/frames/0?format=vtu")))
        .send()
        .await
        .expect("GET frame");
    assert_eq!(response.status().as_u16(), 200);
    let length = response.content_length();
    let body = response.text().await.expect("VTU");
    assert!(
        body.contains("<VTKFile"),
        "{}",
        &body[..body.len().min(200)]
    );
    assert_eq!(length, Some(body.len() as u64));
    let png = client
        .get(server.url(&format!("/v1/jobs/{id}/frames/0.png")))
        .send()
        .await
        .expect("GET png");
    assert_eq!(png.status().as_u16(), 200);
    assert!(png.bytes().await.expect("PNG").starts_with(b"\x89PNG"));

    // Deleting the job deletes its objects.
    let deleted = client
        .delete(server.url(&format!("/v1/jobs/{id}")))
        .send()
        .await
        .expect("DELETE");
    assert_eq!(deleted.status().as_u16(), 204, "{}", server.log());
    assert_eq!(
        keys_under(&format!("{prefix}/jobs/{id}")).await,
        Vec::<String>::new()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_study_on_postgres_and_s3_plots_its_levels_and_its_deletion_removes_their_objects() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let prefix = format!("study-{}", uuid::Uuid::new_v4().simple());
    let store = format!("s3://{}/{prefix}", s3::BUCKET);
    let db = tokio::task::spawn_blocking(Db::postgres)
        .await
        .expect("a PostgreSQL database");
    let mut args: Vec<String> = db.flags();
    args.extend(
        [
            "--workers",
            "2",
            "--threads-per-job",
            "1",
            "--store",
            &store,
        ]
        .map(String::from),
    );
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let server = Server::start_role_env("serve", dir.path(), &args, &s3::env());
    let client = client();

    let mut case = smoke_case();
    case["time"] = json!({"end": 0.1, "output_interval": 0.05, "sample_interval": 0.0025});
    let request = json!({
        "case": case,
        "refine": {"parameter": "particles_across", "values": [3, 4, 5]},
        "metrics": ["fountain.max"],
    });
    let response = post(&client, &server, "/v1/studies", &request).await;
    assert_eq!(response.status().as_u16(), 201, "{}", server.log());
    let study: serde_json::Value = response.json().await.expect("JSON");
    let id = study["id"].as_str().expect("an id").to_string();
    let path = format!("/v1/studies/{id}");
    let deadline = Instant::now() + Duration::from_secs(180);
    let study = loop {
        let body = get_json(&client, &server, &path).await;
        if !matches!(body["status"].as_str(), Some("queued" | "running")) {
            break body;
        }
        assert!(Instant::now() < deadline, "{body}\n{}", server.log());
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert_eq!(study["status"], "succeeded", "{study}\n{}", server.log());
    let rows = study["metrics"][0]["levels"].as_array().expect("rows");
    assert_eq!(rows.len(), 3, "{study}");
    assert!(rows.iter().all(|r| r["value"].is_number()), "{study}");
    let jobs: Vec<String> = study["levels"]
        .as_array()
        .expect("levels")
        .iter()
        .map(|l| l["job_id"].as_str().expect("a job").to_string())
        .collect();
    for job in &jobs {
        let keys = keys_under(&format!("{prefix}/jobs/{job}")).await;
        assert!(
            keys.iter().any(|k| k.ends_with("/summary.json")),
            "level {job}: {keys:?}"
        );
    }
    let plot = client
        .get(server.url(&format!("{path}/plot.png?metric=fountain.max")))
        .send()
        .await
        .expect("GET plot");
    assert_eq!(plot.status().as_u16(), 200);
    assert!(plot.bytes().await.expect("PNG").starts_with(b"\x89PNG"));

    let deleted = client
        .delete(server.url(&path))
        .send()
        .await
        .expect("DELETE");
    assert_eq!(deleted.status().as_u16(), 204, "{}", server.log());
    assert_eq!(keys_under(&prefix).await, Vec::<String>::new());
    let gone = client.get(server.url(&path)).send().await.expect("GET");
    assert_eq!(gone.status().as_u16(), 404);
}
