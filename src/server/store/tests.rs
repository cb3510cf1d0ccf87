//! The store's transitions on a real SQLite file and on a real PostgreSQL (started by
//! `scripts/test-postgres.sh`): opening, claims, the queue's limit, leases fenced by the
//! attempt. Every test below `on_both_databases!` runs once on each.

use std::time::Duration;

use super::*;
use crate::server::time::now_ms;

#[path = "../../../tests/server_support/postgres.rs"]
pub(super) mod postgres;

/// `mod name { sqlite, postgres }` for each `async fn name(store: Store)`: the same test on a
/// fresh SQLite file and on a fresh PostgreSQL database. The store's other test modules use it
/// too (`use crate::server::store::tests::on_both_databases`).
macro_rules! on_both_databases {
    ($($name:ident),* $(,)?) => {$(
        mod $name {
            use $crate::server::store::{Database, Store};

            #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
            async fn sqlite() {
                let dir = tempfile::tempdir().expect("a temp dir");
                let store = Store::open(&Database::File(dir.path().join("jetsph.db")))
                    .await
                    .expect("the database opens");
                super::$name(store).await;
            }

            #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
            async fn postgres() {
                let url = $crate::server::store::tests::postgres::fresh_database().await;
                let store = Store::open(&Database::Url(url))
                    .await
                    .expect("the database opens");
                assert_eq!(store.backend_name(), "postgres");
                super::$name(store).await;
            }
        }
    )*};
}
pub(super) use on_both_databases;

on_both_databases!(
    claims_take_the_highest_priority_then_the_oldest,
    a_full_queue_refuses_new_jobs,
    expired_leases_are_requeued_then_failed_and_cancelling_ends_cancelled,
    writes_are_fenced_by_the_attempt,
    the_reaper_leaves_the_jobs_this_process_runs,
    a_hand_back_requeues_a_running_job_and_cancels_a_cancelling_one,
    concurrent_claims_take_each_job_once,
    queued_jobs_notify_listeners,
);

fn no_write() -> ProgressWrite<'static> {
    ProgressWrite {
        update: None,
        samples: &[],
        frames: &[],
        broadcast: None,
    }
}

async fn enqueue(store: &Store, name: &str, priority: i64) -> String {
    enqueue_as(store, name, "default", priority).await
}

/// Queues a small job named `name` for `tenant`; its id.
pub(super) async fn enqueue_as(store: &Store, name: &str, tenant: &str, priority: i64) -> String {
    let id = uuid::Uuid::new_v4().to_string();
    let job = NewJob {
        id: &id,
        case_id: None,
        name,
        dimensions: 2,
        estimated_particles: 100,
        priority,
        idempotency_key: None,
        request_digest: None,
        tags: &[],
        threads: Some(1),
        max_wall_seconds: 60.0,
        case_json: "{}",
        gauge_columns: &["h".to_string()],
        end_time: 1.0,
        tenant,
        output_bytes: 0,
    };
    match store
        .insert_job(&job, 1000, now_ms())
        .await
        .expect("insert")
    {
        InsertOutcome::Inserted(row) => row.id,
        _ => panic!("the job was not queued"),
    }
}

async fn status_of(store: &Store, id: &str) -> JobStatus {
    store
        .get_job(id)
        .await
        .expect("read")
        .expect("the job exists")
        .status
}

#[tokio::test]
async fn the_default_file_may_have_url_characters_in_its_path() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let file = Database::File(dir.path().join("100% #1?").join("jetsph.db"));
    let store = Store::open(&file).await.expect("the database opens");
    store.close().await;
    assert!(dir.path().join("100% #1?/jetsph.db").exists());
}

#[tokio::test]
async fn opens_in_wal_mode_and_migrates_twice() {
    let dir = tempfile::tempdir().expect("a temp dir");
    // A URL, as JETSPH_DATABASE_URL gives it, to a folder that does not exist yet.
    let url = Database::Url(format!(
        "sqlite://{}",
        dir.path().join("sub/jetsph.db").display()
    ));
    let store = Store::open(&url).await.expect("the database opens");
    let Backend::Sqlite(pool) = &store.backend else {
        unreachable!("a sqlite URL")
    };
    let mode: String = sqlx::query_scalar("PRAGMA journal_mode")
        .fetch_one(pool)
        .await
        .expect("pragma");
    assert_eq!(mode, "wal");
    store.close().await;
    // A second start applies nothing and checks the checksums.
    let store = Store::open(&url).await.expect("the database opens again");
    let applied: i64 = on_pool!(store, pool => sqlx::query_scalar("SELECT COUNT(*) FROM _sqlx_migrations")
        .fetch_one(pool)
        .await
        .expect("migrations table"));
    assert_eq!(applied, migrations::COUNT as i64);
}

#[tokio::test]
async fn postgres_migrates_twice_and_nodes_may_start_together() {
    let url = Database::Url(postgres::fresh_database().await);
    // Three nodes start at once: sqlx's advisory lock lets one migrate, the others wait.
    let opened = futures_util::future::join_all((0..3).map(|_| Store::open(&url))).await;
    for store in &opened {
        assert!(store.is_ok(), "{:?}", store.as_ref().err());
    }
    let store = Store::open(&url).await.expect("the database opens again");
    let applied: i64 = on_pool!(store, pool => sqlx::query_scalar("SELECT COUNT(*) FROM _sqlx_migrations")
        .fetch_one(pool)
        .await
        .expect("migrations table"));
    assert_eq!(applied, migrations::COUNT as i64);
}

async fn claims_take_the_highest_priority_then_the_oldest(store: Store) {
    let a = enqueue(&store, "a", 0).await;
    let b = enqueue(&store, "b", 5).await;
    let c = enqueue(&store, "c", 0).await;
    let lease = Duration::from_secs(10);
    let mut order = Vec::new();
    while let Some(job) = store
        .claim_next("me", lease, now_ms())
        .await
        .expect("claim")
    {
        assert_eq!(job.row.status, JobStatus::Running);
        assert_eq!(job.row.attempts, 1);
        order.push(job.row.id);
    }
    assert_eq!(order, [b, a, c]);
}

async fn a_full_queue_refuses_new_jobs(store: Store) {
    let columns = ["h".to_string()];
    for i in 0..3 {
        let id = format!("job-{i}");
        let job = NewJob {
            id: &id,
            case_id: None,
            name: "x",
            dimensions: 2,
            estimated_particles: 1,
            priority: 0,
            idempotency_key: Some("same-key").filter(|_| i > 0),
            request_digest: None,
            tags: &[],
            threads: None,
            max_wall_seconds: 1.0,
            case_json: "{}",
            gauge_columns: &columns,
            end_time: 1.0,
            tenant: "default",
            output_bytes: 0,
        };
        // The third insert has room (limit 10) but reuses the second's key.
        let limit = if i == 2 { 10 } else { 2 };
        let outcome = store
            .insert_job(&job, limit, now_ms())
            .await
            .expect("insert");
        match (i, outcome) {
            (0 | 1, InsertOutcome::Inserted(_)) => {}
            (2, InsertOutcome::DuplicateKey) => {}
            (i, _) => panic!("unexpected outcome for job {i}"),
        }
    }
    let id = "job-3";
    let job = NewJob {
        id,
        case_id: None,
        name: "x",
        dimensions: 2,
        estimated_particles: 1,
        priority: 0,
        idempotency_key: None,
        request_digest: None,
        tags: &[],
        threads: None,
        max_wall_seconds: 1.0,
        case_json: "{}",
        gauge_columns: &columns,
        end_time: 1.0,
        tenant: "default",
        output_bytes: 0,
    };
    assert!(matches!(
        store.insert_job(&job, 2, now_ms()).await.expect("insert"),
        InsertOutcome::QueueFull
    ));
}

async fn expired_leases_are_requeued_then_failed_and_cancelling_ends_cancelled(store: Store) {
    let crashy = enqueue(&store, "crashy", 1).await;
    let cancelled = enqueue(&store, "cancelled", 0).await;
    let past = now_ms() - 60_000;
    // Two claims by a server that "died" (its leases ended a minute ago).
    store
        .claim_next("dead", Duration::from_secs(1), past)
        .await
        .expect("claim");
    store
        .claim_next("dead", Duration::from_secs(1), past)
        .await
        .expect("claim");
    store
        .request_cancel(&cancelled, past)
        .await
        .expect("cancel");
    assert_eq!(status_of(&store, &cancelled).await, JobStatus::Cancelling);

    assert_eq!(
        store
            .recover_expired(2, None, now_ms())
            .await
            .expect("recover")
            .len(),
        2
    );
    assert_eq!(status_of(&store, &crashy).await, JobStatus::Queued);
    assert_eq!(status_of(&store, &cancelled).await, JobStatus::Cancelled);
    // A live lease is left alone.
    let live = store
        .claim_next("alive", Duration::from_secs(60), now_ms())
        .await
        .expect("claim")
        .expect("the requeued job");
    assert_eq!(live.row.id, crashy);
    assert_eq!(live.row.attempts, 2);
    assert_eq!(
        store
            .recover_expired(2, None, now_ms())
            .await
            .expect("recover")
            .len(),
        0
    );
    // Once it has been started max_attempts (2) times, a crash fails it.
    assert_eq!(
        store
            .recover_expired(2, None, now_ms() + 120_000)
            .await
            .expect("recover")
            .len(),
        1
    );
    let row = store.get_job(&crashy).await.expect("read").expect("exists");
    assert_eq!(row.status, JobStatus::Failed);
    assert!(row.error.unwrap_or_default().contains("2 times"));
    // The lost owner can no longer write.
    let lease = Duration::from_secs(1);
    let attempt = Attempt {
        job_id: &crashy,
        owner: "alive",
        attempt: 2,
    };
    assert_eq!(
        store
            .write_progress(attempt, &no_write(), lease, now_ms())
            .await
            .expect("write"),
        None
    );
}

/// A worker of this very process whose job was requeued and claimed again (by a sibling
/// worker: the same owner) can no longer write about it: the attempt number fences it.
async fn writes_are_fenced_by_the_attempt(store: Store) {
    let id = enqueue(&store, "fenced", 0).await;
    let lease = Duration::from_secs(1);
    let past = now_ms() - 60_000;
    let first = store
        .claim_next("node", lease, past)
        .await
        .expect("claim")
        .expect("a job");
    assert_eq!(first.row.attempts, 1);
    // Its heartbeat stalled: the lease expired, the job went back and the same node took it.
    assert_eq!(
        store
            .recover_expired(3, None, now_ms())
            .await
            .expect("recover")
            .len(),
        1
    );
    let second = store
        .claim_next("node", Duration::from_secs(60), now_ms())
        .await
        .expect("claim")
        .expect("the requeued job");
    assert_eq!(second.row.attempts, 2);
    let stale = Attempt {
        job_id: &id,
        owner: "node",
        attempt: 1,
    };
    let live = Attempt {
        attempt: 2,
        ..stale
    };
    let samples = [(
        0,
        Sample {
            time: 0.5,
            values: vec![Some(1.0)],
        },
    )];
    let stale_write = ProgressWrite {
        samples: &samples,
        ..no_write()
    };
    assert_eq!(
        store
            .write_progress(stale, &stale_write, lease, now_ms())
            .await
            .expect("write"),
        None,
        "the first attempt's heartbeat is refused"
    );
    assert!(store.samples(&id).await.expect("samples").is_empty());
    let end = Finish {
        status: JobStatus::Failed,
        summary: None,
        error: Some("late"),
        message: "late",
    };
    assert!(!store.finish(stale, &end, now_ms()).await.expect("finish"));
    assert_eq!(
        store
            .hand_back(stale, "late", now_ms())
            .await
            .expect("hand back"),
        HandBack::NotOwned
    );
    assert_eq!(status_of(&store, &id).await, JobStatus::Running);
    // The live attempt writes and finishes.
    assert_eq!(
        store
            .write_progress(live, &no_write(), lease, now_ms())
            .await
            .expect("write"),
        Some(JobStatus::Running)
    );
    let done = Finish {
        status: JobStatus::Succeeded,
        summary: None,
        error: None,
        message: "done",
    };
    assert!(store.finish(live, &done, now_ms()).await.expect("finish"));
    assert_eq!(status_of(&store, &id).await, JobStatus::Succeeded);
}

/// However late its heartbeat, a job this process still runs is not requeued by its own
/// reaper; another process's expired job is.
async fn the_reaper_leaves_the_jobs_this_process_runs(store: Store) {
    let mine = enqueue(&store, "mine", 1).await;
    let theirs = enqueue(&store, "theirs", 0).await;
    let past = now_ms() - 60_000;
    let lease = Duration::from_secs(1);
    store.claim_next("me", lease, past).await.expect("claim");
    store.claim_next("them", lease, past).await.expect("claim");
    let live = vec![mine.clone()];
    let settled = store
        .recover_expired(3, Some(("me", &live)), now_ms())
        .await
        .expect("recover");
    let ids: Vec<&str> = settled.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, [theirs.as_str()]);
    assert_eq!(status_of(&store, &mine).await, JobStatus::Running);
    assert_eq!(status_of(&store, &theirs).await, JobStatus::Queued);
}

/// At shutdown a running job goes back to the queue without counting the attempt; one whose
/// user asked to cancel it ends cancelled.
async fn a_hand_back_requeues_a_running_job_and_cancels_a_cancelling_one(store: Store) {
    let running = enqueue(&store, "running", 1).await;
    let cancelling = enqueue(&store, "cancelling", 0).await;
    let lease = Duration::from_secs(60);
    store
        .claim_next("me", lease, now_ms())
        .await
        .expect("claim");
    store
        .claim_next("me", lease, now_ms())
        .await
        .expect("claim");
    store
        .request_cancel(&cancelling, now_ms())
        .await
        .expect("cancel");
    fn attempt(job_id: &str) -> Attempt<'_> {
        Attempt {
            job_id,
            owner: "me",
            attempt: 1,
        }
    }
    assert_eq!(
        store
            .hand_back(attempt(&running), "shutdown", now_ms())
            .await
            .expect("hand back"),
        HandBack::Requeued
    );
    assert_eq!(
        store
            .hand_back(attempt(&cancelling), "shutdown", now_ms())
            .await
            .expect("hand back"),
        HandBack::Cancelled
    );
    let row = store
        .get_job(&running)
        .await
        .expect("read")
        .expect("exists");
    assert_eq!((row.status, row.attempts), (JobStatus::Queued, 0));
    let row = store
        .get_job(&cancelling)
        .await
        .expect("read")
        .expect("exists");
    assert_eq!(row.status, JobStatus::Cancelled);
    assert!(row.finished_at.is_some());
}

/// Eight workers claiming at once take every job exactly once.
async fn concurrent_claims_take_each_job_once(store: Store) {
    let mut queued = Vec::new();
    for i in 0..40 {
        queued.push(enqueue(&store, &format!("job-{i}"), i % 3).await);
    }
    let workers = (0..8).map(|w| {
        let store = store.clone();
        tokio::spawn(async move {
            let owner = format!("worker-{w}");
            let mut got = Vec::new();
            while let Some(job) = store
                .claim_next(&owner, Duration::from_secs(60), now_ms())
                .await
                .expect("claim")
            {
                got.push(job.row.id);
            }
            got
        })
    });
    let mut claimed: Vec<String> = Vec::new();
    for worker in workers {
        claimed.extend(worker.await.expect("a worker"));
    }
    claimed.sort();
    queued.sort();
    assert_eq!(claimed, queued);
}

/// On PostgreSQL a queued job wakes listeners at once; SQLite has no listener (it polls).
async fn queued_jobs_notify_listeners(store: Store) {
    let Some(mut listener) = store.listen().await.expect("listen") else {
        assert_eq!(store.backend_name(), "sqlite");
        return;
    };
    let id = enqueue(&store, "wakes", 0).await;
    let notice = tokio::time::timeout(Duration::from_secs(5), listener.next())
        .await
        .expect("a notice within 5 s")
        .expect("the listener works");
    assert_eq!(notice, Notice::Queued(id));
    store
        .broadcast_progress("{\"job_id\":\"x\"}")
        .await
        .expect("broadcast");
    let notice = tokio::time::timeout(Duration::from_secs(5), listener.next())
        .await
        .expect("a notice within 5 s")
        .expect("the listener works");
    assert_eq!(notice, Notice::Progress("{\"job_id\":\"x\"}".into()));
}
