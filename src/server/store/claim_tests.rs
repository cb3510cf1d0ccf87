//! The fair-share claim (`PICK` in [`super::queue`]) on both databases: the order it starts
//! tenants' jobs in, the edges of ranking tenants before picking a job (tenants without a row,
//! ties between tenants, tenants at their quota, a locked job on PostgreSQL), and SQLite's busy
//! error retried inside the store.

use std::time::Duration;

use super::tests::{enqueue_as, on_both_databases};
use super::*;
use crate::server::time::now_ms;

on_both_databases!(
    claims_start_tenants_in_the_order_queue_positions_predict,
    a_tenant_at_its_quota_waits_until_one_of_its_jobs_ends,
    the_tenant_served_longest_ago_goes_first_even_after_its_jobs_ended,
    a_locked_queued_job_is_skipped_not_waited_for,
);

async fn enqueue_for(store: &Store, tenant: &str, priority: i64) -> String {
    enqueue_as(store, tenant, tenant, priority).await
}

fn quota(running_jobs: i64) -> Quotas {
    Quotas {
        running_jobs: Some(running_jobs),
        ..Quotas::default()
    }
}

const LEASE: Duration = Duration::from_secs(60);

async fn claim(store: &Store, now: i64) -> Option<ClaimedJob> {
    store.claim_next("me", LEASE, now).await.expect("claim")
}

async fn finish(store: &Store, job: &ClaimedJob, now: i64) {
    let attempt = Attempt {
        job_id: &job.row.id,
        owner: "me",
        attempt: job.row.attempts,
    };
    let done = Finish {
        status: JobStatus::Succeeded,
        summary: None,
        error: None,
        message: "done",
    };
    assert!(store.finish(attempt, &done, now).await.expect("finish"));
}

/// Nothing finishes: the claims start every job in exactly the order `queue_positions` (the
/// model in `jobs::claim_order`) announces, across tenants tied on running jobs and last start
/// (decided by priority, then age), a tenant with no row in `tenants` (no quota), one with a
/// row but no running-jobs quota, and one at its quota (last, never started here).
async fn claims_start_tenants_in_the_order_queue_positions_predict(store: Store) {
    let t0 = now_ms();
    store
        .ensure_tenant("listed", None, t0)
        .await
        .expect("tenant");
    store
        .ensure_tenant("capped", Some(&quota(1)), t0)
        .await
        .expect("tenant");
    // The capped tenant runs one job already, so its other jobs wait for the whole run.
    let running = enqueue_for(&store, "capped", 9).await;
    let started = claim(&store, t0).await.expect("a job");
    assert_eq!(started.row.id, running);
    let mut queued = Vec::new();
    for (tenant, priority) in [
        ("unlisted", 0),
        ("listed", 0),
        ("unlisted", 2),
        ("capped", 9),
        ("listed", 2),
        ("unlisted", 0),
        ("listed", 1),
        ("capped", 0),
    ] {
        queued.push(enqueue_for(&store, tenant, priority).await);
    }
    let positions = store.queue_positions().await.expect("positions");
    let mut predicted: Vec<(i64, String)> = Vec::new();
    for id in &queued {
        let row = store.get_job(id).await.expect("read").expect("the job");
        predicted.push((positions[&row.seq], id.clone()));
    }
    predicted.sort();
    let predicted: Vec<String> = predicted.into_iter().map(|(_, id)| id).collect();
    let mut claimed = Vec::new();
    for i in 1.. {
        match claim(&store, t0 + i).await {
            Some(job) => claimed.push(job.row.id),
            None => break,
        }
    }
    // The capped tenant's two jobs are never started while its first one runs.
    assert_eq!(claimed.len(), queued.len() - 2);
    assert_eq!(claimed, predicted[..claimed.len()]);
    let name = |id: &String| queued.iter().position(|q| q == id).expect("one of ours");
    // Both never-started tenants tie on (0 running, never started): the higher priority wins
    // (unlisted's 2 over listed's 2, by age), then they alternate, each best job first.
    let order: Vec<usize> = claimed.iter().map(name).collect();
    assert_eq!(order, [2, 4, 0, 6, 5, 1]);
}

/// A tenant at its running-jobs quota is passed over however high its jobs' priority, and is
/// first again (fewest running) once its job ends.
async fn a_tenant_at_its_quota_waits_until_one_of_its_jobs_ends(store: Store) {
    let t0 = now_ms();
    store
        .ensure_tenant("capped", Some(&quota(1)), t0)
        .await
        .expect("tenant");
    let first = enqueue_for(&store, "capped", 5).await;
    let second = enqueue_for(&store, "capped", 5).await;
    let other = enqueue_for(&store, "other", 0).await;
    let other_second = enqueue_for(&store, "other", 0).await;
    let a = claim(&store, t0 + 1).await.expect("a job");
    assert_eq!(a.row.id, first);
    // Capped runs 1 of 1: the other tenant's jobs go, both of them.
    let b = claim(&store, t0 + 2).await.expect("a job");
    assert_eq!(b.row.id, other);
    let c = claim(&store, t0 + 3).await.expect("a job");
    assert_eq!(c.row.id, other_second);
    assert!(
        claim(&store, t0 + 4).await.is_none(),
        "capped is at its quota"
    );
    finish(&store, &a, t0 + 5).await;
    let d = claim(&store, t0 + 6).await.expect("a job");
    assert_eq!(d.row.id, second);
    // A quota of 0 keeps a tenant's jobs queued.
    store
        .ensure_tenant("paused", Some(&quota(0)), t0)
        .await
        .expect("tenant");
    enqueue_for(&store, "paused", 0).await;
    assert!(claim(&store, t0 + 7).await.is_none());
}

/// The last start counts jobs that have ended too: of two tenants running nothing, the one
/// whose last job started longest ago goes first, whatever the priorities and ages.
async fn the_tenant_served_longest_ago_goes_first_even_after_its_jobs_ended(store: Store) {
    let t0 = now_ms();
    let old = enqueue_for(&store, "early", 0).await;
    let recent = enqueue_for(&store, "late", 0).await;
    let a = claim(&store, t0 + 1).await.expect("a job");
    assert_eq!(a.row.id, old);
    let b = claim(&store, t0 + 2).await.expect("a job");
    assert_eq!(b.row.id, recent);
    finish(&store, &a, t0 + 3).await;
    finish(&store, &b, t0 + 4).await;
    // Late's job has the higher priority and is older, but early was served longer ago.
    let late = enqueue_for(&store, "late", 9).await;
    let early = enqueue_for(&store, "early", 0).await;
    assert_eq!(claim(&store, t0 + 5).await.expect("a job").row.id, early);
    assert_eq!(claim(&store, t0 + 6).await.expect("a job").row.id, late);
}

/// On PostgreSQL a queued job whose row another transaction holds (a cancel in flight) is
/// passed over for the next job in claim order, as if it were not queued: the claim neither
/// waits for the lock nor hides the locked job's tenant. SQLite has no row locks (a writer
/// holds the whole database), so there the test has nothing to lock.
async fn a_locked_queued_job_is_skipped_not_waited_for(store: Store) {
    let t0 = now_ms();
    let locked = enqueue_for(&store, "first", 5).await;
    let first_next = enqueue_for(&store, "first", 1).await;
    let theirs = enqueue_for(&store, "second", 3).await;
    let Backend::Postgres(pool) = &store.backend else {
        assert_eq!(store.backend_name(), "sqlite");
        return;
    };
    let mut holder = pool.begin().await.expect("a transaction");
    sqlx::query("SELECT seq FROM jobs WHERE id = $1 FOR UPDATE")
        .bind(&locked)
        .fetch_one(&mut *holder)
        .await
        .expect("lock the row");
    // Both tenants run nothing and were never served: the best unlocked job goes first,
    // second's priority 3 before first's 1 (first's 5 is locked)...
    assert_eq!(claim_within(&store, t0 + 1).await, theirs);
    // ...then first runs fewer: its next job, past the locked one.
    assert_eq!(claim_within(&store, t0 + 2).await, first_next);
    holder.rollback().await.expect("rollback");
    assert_eq!(claim(&store, t0 + 3).await.expect("a job").row.id, locked);
}

/// The id of the job a claim takes, which must come within 10 s.
async fn claim_within(store: &Store, now: i64) -> String {
    tokio::time::timeout(Duration::from_secs(10), claim(store, now))
        .await
        .expect("the claim does not wait for the locked row")
        .expect("a job")
        .row
        .id
}

/// SQLite: a claim that waits past the busy timeout for the write lock is retried inside the
/// store, counted, and succeeds once the lock is free; the worker never sees the busy error.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sqlite_busy_claims_are_retried_inside_the_store() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let options = StoreOptions {
        busy_timeout: Duration::from_millis(50),
        max_connections: 4,
    };
    let store = Store::open_with(&Database::File(dir.path().join("jetsph.db")), &options)
        .await
        .expect("the database opens");
    let id = enqueue_for(&store, "default", 0).await;
    let Backend::Sqlite(pool) = &store.backend else {
        unreachable!("a file is SQLite")
    };
    let holder = pool
        .begin_with("BEGIN IMMEDIATE")
        .await
        .expect("the write lock");
    let release = tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(400)).await;
        holder.commit().await.expect("commit");
    });
    let claimed = store
        .claim_next("me", LEASE, now_ms())
        .await
        .expect("no busy error reaches the caller")
        .expect("the job");
    assert_eq!(claimed.row.id, id);
    assert!(store.busy_retries() >= 1, "the retries are counted");
    release.await.expect("the holder");
}
