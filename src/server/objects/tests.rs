//! The local store: today's layout under the data directory, shared by two handles on one
//! folder (two processes), and a job's objects deleted with it.

use super::*;

#[test]
fn store_urls_parse() {
    assert_eq!(StoreUrl::parse(None), Ok(StoreUrl::Local));
    assert_eq!(StoreUrl::parse(Some("file")), Ok(StoreUrl::Local));
    assert_eq!(
        StoreUrl::parse(Some("s3://results/jetsph/prod/")),
        Ok(StoreUrl::S3 {
            bucket: "results".into(),
            prefix: "jetsph/prod".into()
        })
    );
    assert_eq!(
        StoreUrl::parse(Some("s3://results")),
        Ok(StoreUrl::S3 {
            bucket: "results".into(),
            prefix: String::new()
        })
    );
    assert!(StoreUrl::parse(Some("s3:///x")).is_err());
    assert!(StoreUrl::parse(Some("gs://x")).is_err());
}

#[tokio::test]
async fn the_local_store_keeps_todays_layout_and_is_shared_by_handles_on_one_folder() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let writer = Objects::open(&StoreUrl::Local, dir.path()).expect("the store opens");
    let reader = Objects::open(&StoreUrl::Local, dir.path()).expect("the store opens");
    // The solver writes straight into the store's folder.
    let run_dir = writer.run_dir("job-1");
    assert_eq!(run_dir, dir.path().join("jobs/job-1"));
    std::fs::create_dir_all(run_dir.join("frames")).expect("mkdir");
    std::fs::write(run_dir.join("frames/frame_0000.csv"), "x,y\n1,2\n").expect("write");
    writer
        .upload("job-1", "frames/frame_0000.csv")
        .await
        .expect("nothing to upload locally");
    writer.finish_run("job-1").await.expect("finish");
    let bytes = reader
        .read("job-1", "frames/frame_0000.csv")
        .await
        .expect("read")
        .expect("the object exists");
    assert_eq!(&bytes[..], b"x,y\n1,2\n");
    assert_eq!(
        reader.list_job("job-1").await.expect("list"),
        ["frames/frame_0000.csv"]
    );
    assert!(reader
        .read("job-1", "frames/none.csv")
        .await
        .expect("read")
        .is_none());
    assert!(reader.key("job-1", "../job-2/x").is_none());
    assert!(reader.key("job-1", "/etc/passwd").is_none());
    assert_eq!(reader.delete_job("job-1").await.expect("delete"), 1);
    assert!(!dir.path().join("jobs/job-1").exists());
    assert_eq!(reader.delete_job("job-1").await.expect("delete again"), 0);
}
