//! A worker's writes about the attempt it runs: heartbeats with progress, samples and frames;
//! the outcome; the hand-back at shutdown. Each is fenced by the attempt: it writes only while
//! the job's row still names this worker's process (`lease_owner`) and this attempt
//! (`attempts`), so a worker whose job was requeued and claimed again, by another node or a
//! sibling worker of its own, writes nothing.

use std::time::Duration;

use jetsph_core::{FrameRecord, Summary};

use super::queue::{add_event, clear_attempt_records, ms};
use super::rows::ReadRow;
use super::tx::{Tx, PROGRESS_CHANNEL, QUEUED_CHANNEL};
use super::{as_i64, encode_error, on_tx, Error, JobStatus, Sample, Store};

/// The attempt a worker runs: the job, the process that claimed it and the claim's number.
#[derive(Clone, Copy, Debug)]
pub struct Attempt<'a> {
    pub job_id: &'a str,
    pub owner: &'a str,
    pub attempt: i64,
}

/// A running job's latest progress, as stored in its row.
#[derive(Clone, Debug, PartialEq)]
pub struct ProgressUpdate {
    pub progress: f64,
    pub step: i64,
    pub sim_time: f64,
    pub dt: f64,
    pub particles: i64,
    pub eta_seconds: Option<f64>,
    pub wall_seconds: f64,
}

/// What a worker has to write about its running job since its last write.
pub struct ProgressWrite<'a> {
    pub update: Option<&'a ProgressUpdate>,
    /// `(index, sample)`: indexes count from 0 within the attempt.
    pub samples: &'a [(i64, Sample)],
    pub frames: &'a [FrameRecord],
    /// The latest progress event as JSON, for watchers on other nodes (PostgreSQL's `NOTIFY`,
    /// sent when the write commits; SQLite's nodes read the row instead).
    pub broadcast: Option<&'a str>,
}

/// How a run ended, as the worker saw it.
pub struct Finish<'a> {
    pub status: JobStatus,
    pub summary: Option<&'a Summary>,
    pub error: Option<&'a str>,
    pub message: &'a str,
}

/// What became of a job handed back at shutdown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HandBack {
    /// Back in the queue, to run again from the start.
    Requeued,
    /// Its user had asked to cancel it: it ends cancelled rather than running again.
    Cancelled,
    /// The attempt no longer held the job.
    NotOwned,
}

/// The most bytes of a `NOTIFY` payload (PostgreSQL refuses 8000 and more).
const MAX_NOTIFY_BYTES: usize = 7_900;

async fn insert_samples_and_frames(
    tx: &mut Tx,
    job_id: &str,
    samples: &[(i64, Sample)],
    frames: &[FrameRecord],
) -> Result<(), Error> {
    for (index, sample) in samples {
        let values = serde_json::to_string(&sample.values).map_err(encode_error)?;
        on_tx!(tx, tx => sqlx::query(
            "INSERT INTO gauge_samples (job_id, idx, time, vals) VALUES ($1, $2, $3, $4) \
             ON CONFLICT (job_id, idx) DO UPDATE SET time = excluded.time, vals = excluded.vals",
        )
        .bind(job_id)
        .bind(index)
        .bind(sample.time)
        .bind(&values)
        .execute(&mut **tx)
        .await
        .map(|done| done.rows_affected()))?;
    }
    for frame in frames {
        on_tx!(tx, tx => sqlx::query(
            "INSERT INTO frames (job_id, idx, time, particles, vtu_path, csv_path) \
             VALUES ($1, $2, $3, $4, $5, $6) \
             ON CONFLICT (job_id, idx) DO UPDATE SET time = excluded.time, \
                 particles = excluded.particles, vtu_path = excluded.vtu_path, \
                 csv_path = excluded.csv_path",
        )
        .bind(job_id)
        .bind(as_i64(frame.index))
        .bind(frame.time)
        .bind(as_i64(frame.particles))
        .bind(frame.vtu.as_deref())
        .bind(frame.csv.as_deref())
        .execute(&mut **tx)
        .await
        .map(|done| done.rows_affected()))?;
    }
    Ok(())
}

impl Store {
    /// Renews the lease and records progress, samples and frames, in one transaction. Returns
    /// the job's status (`cancelling` tells the worker to stop), or `None` when this attempt
    /// no longer holds the job (it was requeued after a presumed crash, or deleted).
    pub async fn write_progress(
        &self,
        attempt: Attempt<'_>,
        write: &ProgressWrite<'_>,
        lease: Duration,
        now: i64,
    ) -> Result<Option<JobStatus>, Error> {
        let mut tx = self.begin_write().await?;
        let status: Option<String> = match write.update {
            Some(u) => on_tx!(&mut tx, tx => sqlx::query_scalar(
                "UPDATE jobs SET lease_expires_at = $1, heartbeat_at = $2, updated_at = $2, \
                     progress = $3, step = $4, sim_time = $5, dt = $6, particles = $7, \
                     eta_seconds = $8, wall_seconds = $9 \
                 WHERE id = $10 AND lease_owner = $11 AND attempts = $12 \
                     AND status IN ('running', 'cancelling') \
                 RETURNING status",
            )
            .bind(now + ms(lease))
            .bind(now)
            .bind(u.progress)
            .bind(u.step)
            .bind(u.sim_time)
            .bind(u.dt)
            .bind(u.particles)
            .bind(u.eta_seconds)
            .bind(u.wall_seconds)
            .bind(attempt.job_id)
            .bind(attempt.owner)
            .bind(attempt.attempt)
            .fetch_optional(&mut **tx)
            .await)?,
            None => on_tx!(&mut tx, tx => sqlx::query_scalar(
                "UPDATE jobs SET lease_expires_at = $1, heartbeat_at = $2 \
                 WHERE id = $3 AND lease_owner = $4 AND attempts = $5 \
                     AND status IN ('running', 'cancelling') \
                 RETURNING status",
            )
            .bind(now + ms(lease))
            .bind(now)
            .bind(attempt.job_id)
            .bind(attempt.owner)
            .bind(attempt.attempt)
            .fetch_optional(&mut **tx)
            .await)?,
        };
        let Some(status) = status.as_deref().and_then(JobStatus::parse) else {
            tx.rollback().await?;
            return Ok(None);
        };
        insert_samples_and_frames(&mut tx, attempt.job_id, write.samples, write.frames).await?;
        if let Some(event) = write.broadcast.filter(|e| e.len() <= MAX_NOTIFY_BYTES) {
            tx.notify(PROGRESS_CHANNEL, event).await?;
        }
        tx.commit().await?;
        Ok(Some(status))
    }

    /// Records the end of a run (status, summary, metrics, frames) and releases the lease.
    /// Returns false when this attempt no longer held the job.
    pub async fn finish(
        &self,
        attempt: Attempt<'_>,
        end: &Finish<'_>,
        now: i64,
    ) -> Result<bool, Error> {
        let job_id = attempt.job_id;
        let summary_json = end
            .summary
            .map(serde_json::to_string)
            .transpose()
            .map_err(encode_error)?;
        let columns_json = end
            .summary
            .map(|s| serde_json::to_string(&s.gauge_columns))
            .transpose()
            .map_err(encode_error)?;
        let mut tx = self.begin_write().await?;
        let updated: Option<i64> = on_tx!(&mut tx, tx => sqlx::query_scalar(
            "UPDATE jobs SET status = $1, summary_json = $2, error = $3, finished_at = $4, \
                 updated_at = $4, lease_owner = NULL, lease_expires_at = NULL, \
                 gauge_columns = COALESCE($5, gauge_columns), \
                 progress = CASE WHEN $1 = 'succeeded' THEN 1.0 ELSE progress END, \
                 step = COALESCE($6, step), sim_time = COALESCE($7, sim_time), \
                 particles = COALESCE($8, particles), wall_seconds = COALESCE($9, wall_seconds), \
                 eta_seconds = NULL \
             WHERE id = $10 AND lease_owner = $11 AND attempts = $12 \
                 AND status IN ('running', 'cancelling') \
             RETURNING attempts",
        )
        .bind(end.status.as_str())
        .bind(summary_json.as_deref())
        .bind(end.error)
        .bind(now)
        .bind(columns_json.as_deref())
        .bind(end.summary.map(|s| as_i64(s.steps)))
        .bind(end.summary.map(|s| s.simulated_time))
        .bind(end.summary.map(|s| as_i64(s.particles_final)))
        .bind(end.summary.map(|s| s.wall_seconds))
        .bind(job_id)
        .bind(attempt.owner)
        .bind(attempt.attempt)
        .fetch_optional(&mut **tx)
        .await)?;
        if updated.is_none() {
            tx.rollback().await?;
            return Ok(false);
        }
        if let Some(summary) = end.summary {
            for (name, stats) in &summary.gauges {
                on_tx!(&mut tx, tx => sqlx::query(
                    "INSERT INTO metrics \
                         (job_id, name, last, max, mean, mean_standard_error, mean_ci95) \
                     VALUES ($1, $2, $3, $4, $5, $6, $7) \
                     ON CONFLICT (job_id, name) DO UPDATE SET last = excluded.last, \
                         max = excluded.max, mean = excluded.mean, \
                         mean_standard_error = excluded.mean_standard_error, \
                         mean_ci95 = excluded.mean_ci95",
                )
                .bind(job_id)
                .bind(name)
                .bind(stats.last)
                .bind(stats.max)
                .bind(stats.mean)
                .bind(stats.mean_standard_error)
                .bind(stats.mean_ci95)
                .execute(&mut **tx)
                .await
                .map(|done| done.rows_affected()))?;
            }
            insert_samples_and_frames(&mut tx, job_id, &[], &summary.frames).await?;
        }
        add_event(
            &mut tx,
            job_id,
            now,
            end.status,
            attempt.attempt,
            Some(end.message),
        )
        .await?;
        tx.commit().await?;
        Ok(true)
    }

    /// Hands a running job back at shutdown: it runs again from the start at the next claim,
    /// and the interrupted attempt does not count. A job its user asked to cancel
    /// (`cancelling`) ends `cancelled` instead: the user's request wins over the shutdown.
    pub async fn hand_back(
        &self,
        attempt: Attempt<'_>,
        message: &str,
        now: i64,
    ) -> Result<HandBack, Error> {
        let job_id = attempt.job_id;
        let mut tx = self.begin_write().await?;
        let sql = format!(
            "SELECT status FROM jobs WHERE id = $1 AND lease_owner = $2 AND attempts = $3{}",
            tx.lock_clause(false)
        );
        fn read(row: &impl ReadRow) -> Result<String, Error> {
            row.text("status")
        }
        let status = on_tx!(&mut tx, tx => sqlx::query(&sql)
            .bind(job_id)
            .bind(attempt.owner)
            .bind(attempt.attempt)
            .fetch_optional(&mut **tx)
            .await?
            .as_ref()
            .map(read)
            .transpose())?;
        let outcome = match status.as_deref() {
            Some("running") => {
                on_tx!(&mut tx, tx => sqlx::query(
                    "UPDATE jobs SET status = 'queued', \
                         attempts = CASE WHEN attempts > 0 THEN attempts - 1 ELSE 0 END, \
                         lease_owner = NULL, lease_expires_at = NULL, started_at = NULL, \
                         updated_at = $1, progress = 0, step = 0, sim_time = 0, dt = NULL, \
                         particles = NULL, eta_seconds = NULL, wall_seconds = NULL \
                     WHERE id = $2",
                )
                .bind(now)
                .bind(job_id)
                .execute(&mut **tx)
                .await
                .map(|done| done.rows_affected()))?;
                clear_attempt_records(&mut tx, job_id).await?;
                let next = (attempt.attempt - 1).max(0);
                add_event(&mut tx, job_id, now, JobStatus::Queued, next, Some(message)).await?;
                tx.notify(QUEUED_CHANNEL, job_id).await?;
                HandBack::Requeued
            }
            Some("cancelling") => {
                on_tx!(&mut tx, tx => sqlx::query(
                    "UPDATE jobs SET status = 'cancelled', lease_owner = NULL, \
                         lease_expires_at = NULL, finished_at = $1, updated_at = $1, \
                         eta_seconds = NULL \
                     WHERE id = $2",
                )
                .bind(now)
                .bind(job_id)
                .execute(&mut **tx)
                .await
                .map(|done| done.rows_affected()))?;
                add_event(
                    &mut tx,
                    job_id,
                    now,
                    JobStatus::Cancelled,
                    attempt.attempt,
                    Some("cancelled: the server shut down while the job was being cancelled"),
                )
                .await?;
                HandBack::Cancelled
            }
            _ => {
                tx.rollback().await?;
                return Ok(HandBack::NotOwned);
            }
        };
        tx.commit().await?;
        Ok(outcome)
    }

    /// Sends a job's progress event (JSON) to watchers on other nodes: PostgreSQL's `NOTIFY`;
    /// nothing on SQLite, whose watchers read the row.
    pub async fn broadcast_progress(&self, event: &str) -> Result<(), Error> {
        if !self.is_postgres() || event.len() > MAX_NOTIFY_BYTES {
            return Ok(());
        }
        let mut tx = self.begin_write().await?;
        tx.notify(PROGRESS_CHANNEL, event).await?;
        tx.commit().await
    }
}
