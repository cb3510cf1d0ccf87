//! The queue's transitions that are not a worker's own writes: enqueue, claim, cancel, and the
//! recovery of jobs whose server died. Each is one write transaction (see [`super::tx`] for how
//! each backend serialises them).
//!
//! A running job belongs to one attempt: `lease_owner` names the worker's process and
//! `attempts` counts the claims, and every write a worker makes about its job is conditional
//! on both (see [`super::attempts`]), so a worker whose lease was lost (its node was presumed
//! dead, the job was requeued and claimed again, even by a sibling in the same process) can
//! never overwrite the newer attempt.

use std::time::Duration;

use super::quotas::{self, OverQuota};
use super::rows::ReadRow;
use super::tx::{Tx, QUEUED_CHANNEL};
use super::{encode_error, on_tx, Error, JobRow, JobStatus, Store};

/// The claim's choice: ranks the tenants first, then picks, in one statement whose cost grows
/// with the number of tenants that have queued jobs, not with the queue (each step below is an
/// index seek, see migration 5; issue 12 measured the per-queued-row subqueries this replaces).
///
/// 1. `queued_tenants`: the distinct tenants with queued jobs, one index seek each (a loose
///    index scan written as a recursive CTE; its last row is NULL).
/// 2. `running_of`: every tenant's running (and cancelling) jobs, counted once (GROUP BY).
/// 3. `eligible`: the tenants under their running-jobs quota (no row in `tenants`, or no quota,
///    is no limit), each with its fair-share key: how many jobs it runs, then when it last had a
///    job started (0 for never), so that among tenants running as many, the one served longest
///    ago goes first and one worker alternates between tenants instead of draining the oldest
///    backlog. `started_at IS NOT NULL` changes no maximum; it lets both databases read it off
///    the partial index `jobs_by_tenant_last_start`.
/// 4. `best`: each eligible tenant's best queued job (highest priority, then oldest). On
///    PostgreSQL `lock` (`FOR UPDATE SKIP LOCKED`) locks it, skipping a row another
///    transaction holds (a cancel in flight) for the tenant's next one, so a locked job never
///    blocks a claim nor hides its tenant's other jobs; this locks one row per eligible tenant
///    until the claim commits (a cancel of one of them waits that long). SQLite has no row locks
///    (`lock` is empty): its `BEGIN IMMEDIATE` holds the only write lock.
/// 5. The winner: fewest running, then served longest ago, then the best job's priority and
///    age, which is exactly the first unlocked row of the old per-job order (fair-share key,
///    then priority DESC, then seq), since every job of a tenant shares its tenant's key.
///
/// The non-recursive CTEs are `MATERIALIZED` so that neither planner folds the per-tenant
/// steps back into per-row subqueries.
fn pick_sql(lock: &str) -> String {
    format!(
        "WITH RECURSIVE queued_tenants (tenant) AS ( \
             SELECT MIN(tenant) FROM jobs WHERE status = 'queued' \
             UNION ALL \
             SELECT (SELECT MIN(j.tenant) FROM jobs j \
                     WHERE j.status = 'queued' AND j.tenant > qt.tenant) \
             FROM queued_tenants qt WHERE qt.tenant IS NOT NULL), \
         running_of AS MATERIALIZED ( \
             SELECT tenant, COUNT(*) AS n FROM jobs WHERE status IN ('running', 'cancelling') \
             GROUP BY tenant), \
         eligible AS MATERIALIZED ( \
             SELECT qt.tenant, COALESCE(r.n, 0) AS running, \
                 COALESCE((SELECT MAX(l.started_at) FROM jobs l \
                           WHERE l.tenant = qt.tenant AND l.started_at IS NOT NULL), 0) \
                     AS last_start \
             FROM queued_tenants qt \
                 LEFT JOIN running_of r ON r.tenant = qt.tenant \
                 LEFT JOIN tenants t ON t.id = qt.tenant \
             WHERE qt.tenant IS NOT NULL \
                 AND COALESCE(r.n, 0) < COALESCE(t.max_running_jobs, 9223372036854775807)), \
         best AS MATERIALIZED ( \
             SELECT e.running, e.last_start, \
                 (SELECT b.seq FROM jobs b WHERE b.status = 'queued' AND b.tenant = e.tenant \
                  ORDER BY b.priority DESC, b.seq ASC LIMIT 1{lock}) AS seq \
             FROM eligible e) \
         SELECT best.seq FROM best WHERE best.seq IS NOT NULL \
         ORDER BY best.running ASC, best.last_start ASC, \
             (SELECT p.priority FROM jobs p WHERE p.seq = best.seq) DESC, best.seq ASC \
         LIMIT 1"
    )
}

/// How many times a claim refused with SQLite's busy error is tried again.
const MAX_BUSY_RETRIES: u32 = 8;

/// The wait before busy retry `n` (from 0): 10 ms doubling to at most 320 ms, each with up to
/// half as much again of jitter, so that workers refused together do not retry together.
fn busy_backoff(n: u32) -> Duration {
    let base = Duration::from_millis(10) * 2_u32.pow(n.min(5));
    let jitter = base.mul_f64(0.5 * (uuid::Uuid::new_v4().as_u128() % 1000) as f64 / 1000.0);
    base + jitter
}

/// SQLite's "database is locked" (`SQLITE_BUSY` and its extended codes, primary code 5): a
/// statement gave up waiting for the write lock after the busy timeout. PostgreSQL never
/// answers a claim so (its waits have no timeout).
pub(super) fn is_busy(error: &Error) -> bool {
    let Some(error) = error.as_database_error() else {
        return false;
    };
    error
        .try_downcast_ref::<sqlx::sqlite::SqliteError>()
        .is_some()
        && error
            .code()
            .and_then(|code| code.parse::<i32>().ok())
            .is_some_and(|code| code & 0xff == 5)
}

pub(super) fn ms(duration: Duration) -> i64 {
    i64::try_from(duration.as_millis()).unwrap_or(i64::MAX)
}

pub(super) async fn add_event(
    tx: &mut Tx,
    job_id: &str,
    at: i64,
    status: JobStatus,
    attempt: i64,
    message: Option<&str>,
) -> Result<(), Error> {
    on_tx!(tx, tx => sqlx::query(
        "INSERT INTO job_events (job_id, at, status, attempt, message) VALUES ($1, $2, $3, $4, $5)",
    )
    .bind(job_id)
    .bind(at)
    .bind(status.as_str())
    .bind(attempt)
    .bind(message)
    .execute(&mut **tx)
    .await
    .map(|done| done.rows_affected()))?;
    Ok(())
}

/// Removes what an earlier attempt recorded, so that a rerun starts from a clean slate.
pub(super) async fn clear_attempt_records(tx: &mut Tx, job_id: &str) -> Result<(), Error> {
    for table in ["gauge_samples", "frames", "metrics"] {
        let sql = format!("DELETE FROM {table} WHERE job_id = $1");
        on_tx!(tx, tx => sqlx::query(&sql).bind(job_id).execute(&mut **tx).await.map(|done| done.rows_affected()))?;
    }
    Ok(())
}

/// A job to enqueue, already validated.
pub struct NewJob<'a> {
    pub id: &'a str,
    pub case_id: Option<&'a str>,
    pub name: &'a str,
    pub dimensions: i64,
    pub estimated_particles: i64,
    pub priority: i64,
    pub idempotency_key: Option<&'a str>,
    pub request_digest: Option<&'a str>,
    pub tags: &'a [String],
    pub threads: Option<i64>,
    pub max_wall_seconds: f64,
    pub case_json: &'a str,
    pub gauge_columns: &'a [String],
    pub end_time: f64,
    /// The tenant the job belongs to.
    pub tenant: &'a str,
    /// The most bytes of output the job may write.
    pub output_bytes: i64,
}

pub enum InsertOutcome {
    Inserted(Box<JobRow>),
    /// The queue already holds `max_queued_jobs`.
    QueueFull,
    /// The job would take its tenant over a quota.
    OverQuota(OverQuota),
    /// Another request with the same idempotency key got there first.
    DuplicateKey,
}

/// Writes one queued job, its tags and its first event inside `tx`: the one place a job row
/// is made, for single submissions and sweeps alike. With `queue_limit`, the row is written
/// only while fewer jobs than that are queued (`Ok(None)` otherwise; the caller holds the
/// queue lock, [`Tx::lock_queue`]); a duplicate idempotency key is the database's
/// unique-violation error, for the caller to answer. Idle workers are woken when the
/// transaction commits.
pub(super) async fn insert_job_row(
    tx: &mut Tx,
    job: &NewJob<'_>,
    queue_limit: Option<u32>,
    now: i64,
    message: &str,
) -> Result<Option<i64>, Error> {
    let tags_json = serde_json::to_string(job.tags).map_err(encode_error)?;
    let columns_json = serde_json::to_string(job.gauge_columns).map_err(encode_error)?;
    let limit = queue_limit.map_or(i64::MAX, i64::from);
    let seq: Option<i64> = on_tx!(tx, tx => sqlx::query_scalar(
        "INSERT INTO jobs (id, case_id, name, dimensions, estimated_particles, status, priority, \
             idempotency_key, request_digest, tags, threads, max_wall_seconds, case_json, \
             gauge_columns, end_time, created_at, updated_at, tenant, output_bytes) \
         SELECT $1, $2, $3, $4, $5, 'queued', $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $15, \
             $17, $18 \
         WHERE (SELECT COUNT(*) FROM jobs WHERE status = 'queued') < $16 \
         RETURNING seq",
    )
    .bind(job.id)
    .bind(job.case_id)
    .bind(job.name)
    .bind(job.dimensions)
    .bind(job.estimated_particles)
    .bind(job.priority)
    .bind(job.idempotency_key)
    .bind(job.request_digest)
    .bind(&tags_json)
    .bind(job.threads)
    .bind(job.max_wall_seconds)
    .bind(job.case_json)
    .bind(&columns_json)
    .bind(job.end_time)
    .bind(now)
    .bind(limit)
    .bind(job.tenant)
    .bind(job.output_bytes)
    .fetch_optional(&mut **tx)
    .await)?;
    let Some(seq) = seq else {
        return Ok(None);
    };
    for tag in job.tags {
        on_tx!(tx, tx => sqlx::query(
            "INSERT INTO job_tags (tag, job_seq) VALUES ($1, $2) ON CONFLICT DO NOTHING",
        )
        .bind(tag)
        .bind(seq)
        .execute(&mut **tx)
        .await
        .map(|done| done.rows_affected()))?;
    }
    add_event(tx, job.id, now, JobStatus::Queued, 0, Some(message)).await?;
    tx.notify(QUEUED_CHANNEL, job.id).await?;
    Ok(Some(seq))
}

/// A job a worker now owns.
pub struct ClaimedJob {
    pub row: JobRow,
    pub case_json: String,
    pub gauge_columns: Vec<String>,
}

/// The result of a cancel request.
pub struct CancelOutcome {
    pub before: JobStatus,
    pub after: JobStatus,
}

/// A job [`Store::recover_expired`] settled, and the status it settled in.
pub struct Settled {
    pub id: String,
    pub status: JobStatus,
}

fn parse_status(text: &str) -> Result<JobStatus, Error> {
    JobStatus::parse(text).ok_or_else(|| sqlx::Error::Decode(format!("job status {text:?}").into()))
}

impl Store {
    /// Enqueues a job unless the queue is full; the count and the insert are one statement
    /// under the queue lock, so concurrent submissions (from any node) cannot overfill it.
    pub async fn insert_job(
        &self,
        job: &NewJob<'_>,
        max_queued: u32,
        now: i64,
    ) -> Result<InsertOutcome, Error> {
        let mut tx = self.begin_write().await?;
        tx.lock_queue().await?;
        if let Some(over) = quotas::check(&mut tx, job.tenant, &[job], 0).await? {
            tx.rollback().await?;
            return Ok(InsertOutcome::OverQuota(over));
        }
        let inserted = insert_job_row(&mut tx, job, Some(max_queued), now, "submitted").await;
        match inserted {
            Ok(Some(_)) => {}
            Ok(None) => return Ok(InsertOutcome::QueueFull),
            Err(sqlx::Error::Database(e)) if e.is_unique_violation() => {
                return Ok(InsertOutcome::DuplicateKey)
            }
            Err(e) => return Err(e),
        }
        tx.commit().await?;
        match self.get_job(job.id).await? {
            Some(row) => Ok(InsertOutcome::Inserted(Box::new(row))),
            None => Err(sqlx::Error::RowNotFound),
        }
    }

    /// Claims the next job for `owner` and starts its next attempt: fair share first (the
    /// queued job of the tenant with the fewest jobs running, skipping tenants at their
    /// running-jobs quota; of those, the tenant served longest ago), then the highest priority,
    /// then the oldest (see [`pick_sql`]). On SQLite the `UPDATE ... WHERE seq = (SELECT ...)
    /// RETURNING` runs under the write lock; on PostgreSQL the inner `SELECT` takes the row with
    /// `FOR UPDATE SKIP LOCKED`, and the claim holds the queue lock so that two workers cannot
    /// both start a tenant's last job its running-jobs quota allows. Claims therefore never see
    /// each other's row locks (the one before committed when it let the queue lock go); `SKIP
    /// LOCKED` passes over rows that other writers hold, such as a cancel. No two workers ever
    /// claim the same attempt.
    ///
    /// On SQLite a claim that waited longer than the busy timeout for the write lock is tried
    /// again here, after a short backoff ([`busy_backoff`]), up to [`MAX_BUSY_RETRIES`] times and
    /// for no longer than half the lease, so that a worker under load never sees the database's
    /// busy error; each retry is counted ([`Store::busy_retries`]). The clock the caller passed is
    /// moved on by the time spent waiting, so the lease still runs from the claim.
    pub async fn claim_next(
        &self,
        owner: &str,
        lease: Duration,
        now: i64,
    ) -> Result<Option<ClaimedJob>, Error> {
        let asked = std::time::Instant::now();
        let mut retries = 0;
        // Only the transaction is retried: once it committed, the job is this worker's.
        let claimed = loop {
            let waited = asked.elapsed();
            match self.claim_once(owner, lease, now + ms(waited)).await {
                Err(error)
                    if is_busy(&error) && retries < MAX_BUSY_RETRIES && waited < lease / 2 =>
                {
                    self.count_busy_retry();
                    tokio::time::sleep(busy_backoff(retries)).await;
                    retries += 1;
                }
                outcome => break outcome?,
            }
        };
        let Some((id, case_json, columns)) = claimed else {
            return Ok(None);
        };
        let row = self.get_job(&id).await?.ok_or(sqlx::Error::RowNotFound)?;
        Ok(Some(ClaimedJob {
            row,
            case_json,
            gauge_columns: serde_json::from_str(&columns)
                .map_err(|e| sqlx::Error::Decode(e.into()))?,
        }))
    }

    /// One claim transaction: the claimed job's id, case and gauge columns once committed.
    async fn claim_once(
        &self,
        owner: &str,
        lease: Duration,
        now: i64,
    ) -> Result<Option<(String, String, String)>, Error> {
        let mut tx = self.begin_write().await?;
        tx.lock_queue().await?;
        let sql = format!(
            "UPDATE jobs SET status = 'running', attempts = attempts + 1, lease_owner = $1, \
                 lease_expires_at = $2, heartbeat_at = $3, started_at = $3, finished_at = NULL, \
                 updated_at = $3, progress = 0, step = 0, sim_time = 0, dt = NULL, particles = NULL, \
                 eta_seconds = NULL, wall_seconds = NULL, error = NULL, summary_json = NULL \
             WHERE seq = ({}) \
             RETURNING id, attempts, case_json, gauge_columns",
            pick_sql(tx.lock_clause(true))
        );
        fn read(row: &impl ReadRow) -> Result<(String, i64, String, String), Error> {
            Ok((
                row.text("id")?,
                row.int("attempts")?,
                row.text("case_json")?,
                row.text("gauge_columns")?,
            ))
        }
        let claimed = on_tx!(&mut tx, tx => sqlx::query(&sql)
            .bind(owner)
            .bind(now + ms(lease))
            .bind(now)
            .fetch_optional(&mut **tx)
            .await?
            .as_ref()
            .map(read)
            .transpose())?;
        let Some((id, attempt, case_json, columns)) = claimed else {
            tx.rollback().await?;
            return Ok(None);
        };
        clear_attempt_records(&mut tx, &id).await?;
        let message = format!("attempt {attempt} started by {owner}");
        add_event(
            &mut tx,
            &id,
            now,
            JobStatus::Running,
            attempt,
            Some(&message),
        )
        .await?;
        tx.commit().await?;
        Ok(Some((id, case_json, columns)))
    }

    /// Cancels a job: a queued one at once (`cancelled`), a running one by marking it
    /// `cancelling` for its worker to stop; a finished or cancelling one is left as it is.
    /// `None` when there is no such job.
    pub async fn request_cancel(
        &self,
        job_id: &str,
        now: i64,
    ) -> Result<Option<CancelOutcome>, Error> {
        let mut tx = self.begin_write().await?;
        let sql = format!(
            "SELECT status, attempts FROM jobs WHERE id = $1{}",
            tx.lock_clause(false)
        );
        fn read(row: &impl ReadRow) -> Result<(String, i64), Error> {
            Ok((row.text("status")?, row.int("attempts")?))
        }
        let row = on_tx!(&mut tx, tx => sqlx::query(&sql)
            .bind(job_id)
            .fetch_optional(&mut **tx)
            .await?
            .as_ref()
            .map(read)
            .transpose())?;
        let Some((status, attempt)) = row else {
            tx.rollback().await?;
            return Ok(None);
        };
        let before = parse_status(&status)?;
        let after = match before {
            JobStatus::Queued => JobStatus::Cancelled,
            JobStatus::Running => JobStatus::Cancelling,
            other => other,
        };
        if after != before {
            on_tx!(&mut tx, tx => sqlx::query(
                "UPDATE jobs SET status = $1, updated_at = $2, \
                     finished_at = CASE WHEN $1 = 'cancelled' THEN $2 ELSE finished_at END \
                 WHERE id = $3",
            )
            .bind(after.as_str())
            .bind(now)
            .bind(job_id)
            .execute(&mut **tx)
            .await
            .map(|done| done.rows_affected()))?;
            add_event(
                &mut tx,
                job_id,
                now,
                after,
                attempt,
                Some("cancel requested"),
            )
            .await?;
        }
        tx.commit().await?;
        Ok(Some(CancelOutcome { before, after }))
    }

    /// Finds jobs whose lease expired without a heartbeat (their node died) and settles them:
    /// a `running` job goes back to the queue to run again from the start, unless it has been
    /// started `max_attempts` times already (then it fails: it may be what kills the node); a
    /// `cancelling` job ends `cancelled`, since its owner asked for that.
    ///
    /// `own` names this process's lease owner and `live` the jobs it is running now: those are
    /// never settled, however late their heartbeat (a process that runs a job knows it is not
    /// dead). Returns the jobs it settled, for the caller to tell their watchers.
    pub async fn recover_expired(
        &self,
        max_attempts: u32,
        own: Option<(&str, &[String])>,
        now: i64,
    ) -> Result<Vec<Settled>, Error> {
        let max_attempts = i64::from(max_attempts);
        let mut tx = self.begin_write().await?;
        let sql = format!(
            "SELECT id, status, attempts, lease_owner FROM jobs \
             WHERE status IN ('running', 'cancelling') AND COALESCE(lease_expires_at, 0) < $1{}",
            tx.lock_clause(true)
        );
        fn read(row: &impl ReadRow) -> Result<(String, String, i64, Option<String>), Error> {
            Ok((
                row.text("id")?,
                row.text("status")?,
                row.int("attempts")?,
                row.opt_text("lease_owner")?,
            ))
        }
        let expired = on_tx!(&mut tx, tx => sqlx::query(&sql)
            .bind(now)
            .fetch_all(&mut **tx)
            .await?
            .iter()
            .map(read)
            .collect::<Result<Vec<_>, Error>>())?;
        let mut settled = Vec::with_capacity(expired.len());
        for (id, status, attempts, owner) in expired {
            let runs_here =
                own.is_some_and(|(me, live)| owner.as_deref() == Some(me) && live.contains(&id));
            if runs_here {
                continue;
            }
            let (next, message, error) = if status == "cancelling" {
                (
                    JobStatus::Cancelled,
                    "the server stopped while the job was being cancelled".to_string(),
                    None,
                )
            } else if attempts >= max_attempts {
                let error = format!(
                    "the server stopped during this job {attempts} times; it is not run again \
                     (JETSPH_MAX_ATTEMPTS = {max_attempts})"
                );
                (JobStatus::Failed, error.clone(), Some(error))
            } else {
                (
                    JobStatus::Queued,
                    "the server stopped during the run (its lease expired); queued to run again from the start".to_string(),
                    None,
                )
            };
            on_tx!(&mut tx, tx => sqlx::query(
                "UPDATE jobs SET status = $1, error = $2, lease_owner = NULL, lease_expires_at = NULL, \
                     updated_at = $3, eta_seconds = NULL, \
                     finished_at = CASE WHEN $1 = 'queued' THEN NULL ELSE $3 END \
                 WHERE id = $4 AND attempts = $5",
            )
            .bind(next.as_str())
            .bind(error.as_deref())
            .bind(now)
            .bind(&id)
            .bind(attempts)
            .execute(&mut **tx)
            .await
            .map(|done| done.rows_affected()))?;
            if next == JobStatus::Queued {
                clear_attempt_records(&mut tx, &id).await?;
                tx.notify(QUEUED_CHANNEL, &id).await?;
            }
            add_event(&mut tx, &id, now, next, attempts, Some(&message)).await?;
            settled.push(Settled { id, status: next });
        }
        tx.commit().await?;
        Ok(settled)
    }
}
