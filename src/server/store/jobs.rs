//! Reading jobs and what their runs recorded; deleting a finished job.

use std::collections::HashMap;

use super::rows::{ReadRow, JOB_COLUMNS};
use super::{
    decode_error, on_pool, Error, FrameRow, JobDocuments, JobEvent, JobRow, JobStatus, MetricRow,
    Sample, Store,
};

impl Store {
    pub async fn get_job(&self, id: &str) -> Result<Option<JobRow>, Error> {
        let sql = format!("SELECT {JOB_COLUMNS} FROM jobs j WHERE j.id = $1");
        on_pool!(self, pool => sqlx::query(&sql)
            .bind(id)
            .fetch_optional(pool)
            .await?
            .as_ref()
            .map(JobRow::from_row)
            .transpose())
    }

    pub async fn get_job_by_idempotency_key(&self, key: &str) -> Result<Option<JobRow>, Error> {
        let sql = format!("SELECT {JOB_COLUMNS} FROM jobs j WHERE j.idempotency_key = $1");
        on_pool!(self, pool => sqlx::query(&sql)
            .bind(key)
            .fetch_optional(pool)
            .await?
            .as_ref()
            .map(JobRow::from_row)
            .transpose())
    }

    pub async fn get_job_documents(&self, id: &str) -> Result<Option<JobDocuments>, Error> {
        fn read(row: &impl ReadRow) -> Result<JobDocuments, Error> {
            let columns = row.text("gauge_columns")?;
            Ok(JobDocuments {
                case_json: row.text("case_json")?,
                gauge_columns: serde_json::from_str(&columns)
                    .map_err(|e| decode_error("gauge_columns", e.to_string()))?,
                summary_json: row.opt_text("summary_json")?,
            })
        }
        on_pool!(self, pool => sqlx::query(
            "SELECT case_json, gauge_columns, summary_json FROM jobs WHERE id = $1",
        )
        .bind(id)
        .fetch_optional(pool)
        .await?
        .as_ref()
        .map(read)
        .transpose())
    }

    /// A page of jobs, newest first: those with `seq < before` (the cursor), filtered by status
    /// (any of `statuses`; all when empty) and tag.
    pub async fn list_jobs(
        &self,
        statuses: &[JobStatus],
        tag: Option<&str>,
        before: Option<i64>,
        limit: i64,
    ) -> Result<Vec<JobRow>, Error> {
        let mut sql = format!("SELECT {JOB_COLUMNS} FROM jobs j");
        let mut next = 0;
        let mut mark = || {
            next += 1;
            format!("${next}")
        };
        if tag.is_some() {
            sql.push_str(&format!(
                " JOIN job_tags t ON t.job_seq = j.seq AND t.tag = {}",
                mark()
            ));
        }
        let mut conditions = Vec::new();
        if !statuses.is_empty() {
            let marks: Vec<String> = statuses.iter().map(|_| mark()).collect();
            conditions.push(format!("j.status IN ({})", marks.join(", ")));
        }
        if before.is_some() {
            conditions.push(format!("j.seq < {}", mark()));
        }
        if !conditions.is_empty() {
            sql.push_str(" WHERE ");
            sql.push_str(&conditions.join(" AND "));
        }
        sql.push_str(&format!(" ORDER BY j.seq DESC LIMIT {}", mark()));
        on_pool!(self, pool => {
            let mut query = sqlx::query(&sql);
            if let Some(tag) = tag {
                query = query.bind(tag);
            }
            for status in statuses {
                query = query.bind(status.as_str());
            }
            if let Some(before) = before {
                query = query.bind(before);
            }
            query
                .bind(limit)
                .fetch_all(pool)
                .await?
                .iter()
                .map(JobRow::from_row)
                .collect()
        })
    }

    /// 1-based queue positions of every queued job, by `seq`, in claim order. The queue holds
    /// at most `max_queued_jobs` rows, read from the claim index.
    pub async fn queue_positions(&self) -> Result<HashMap<i64, i64>, Error> {
        let seqs: Vec<i64> = on_pool!(self, pool => sqlx::query_scalar(
            "SELECT seq FROM jobs WHERE status = 'queued' ORDER BY priority DESC, seq ASC",
        )
        .fetch_all(pool)
        .await?);
        Ok(seqs
            .into_iter()
            .enumerate()
            .map(|(i, seq)| (seq, i as i64 + 1))
            .collect())
    }

    /// The 1-based queue position of one queued job.
    pub async fn queue_position(&self, priority: i64, seq: i64) -> Result<i64, Error> {
        let ahead: i64 = on_pool!(self, pool => sqlx::query_scalar(
            "SELECT COUNT(*) FROM jobs WHERE status = 'queued' AND (priority > $1 OR (priority = $1 AND seq < $2))",
        )
        .bind(priority)
        .bind(seq)
        .fetch_one(pool)
        .await?);
        Ok(ahead + 1)
    }

    /// How many jobs are queued, and how many run (or are being cancelled).
    pub async fn queue_counts(&self) -> Result<(i64, i64), Error> {
        on_pool!(self, pool => sqlx::query_as::<_, (i64, i64)>(
            "SELECT (SELECT COUNT(*) FROM jobs WHERE status = 'queued'), \
                    (SELECT COUNT(*) FROM jobs WHERE status IN ('running', 'cancelling'))",
        )
        .fetch_one(pool)
        .await)
    }

    /// How many jobs are in each status (statuses with none are left out).
    pub async fn count_by_status(&self) -> Result<Vec<(JobStatus, i64)>, Error> {
        let rows: Vec<(String, i64)> = on_pool!(self, pool => sqlx::query_as(
            "SELECT status, COUNT(*) FROM jobs GROUP BY status",
        )
        .fetch_all(pool)
        .await?);
        Ok(rows
            .into_iter()
            .filter_map(|(status, n)| JobStatus::parse(&status).map(|s| (s, n)))
            .collect())
    }

    /// Running (and cancelling) jobs by the node that holds their lease.
    pub async fn running_by_owner(&self) -> Result<Vec<(String, i64)>, Error> {
        on_pool!(self, pool => sqlx::query_as(
            "SELECT lease_owner, COUNT(*) FROM jobs \
             WHERE status IN ('running', 'cancelling') AND lease_owner IS NOT NULL \
             GROUP BY lease_owner ORDER BY lease_owner",
        )
        .fetch_all(pool)
        .await)
    }

    /// Every state the job has been in, oldest first.
    pub async fn job_events(&self, id: &str) -> Result<Vec<JobEvent>, Error> {
        fn read(row: &impl ReadRow) -> Result<JobEvent, Error> {
            Ok(JobEvent {
                at_ms: row.int("at")?,
                status: row.text("status")?,
                attempt: row.int("attempt")?,
                message: row.opt_text("message")?,
            })
        }
        on_pool!(self, pool => sqlx::query(
            "SELECT at, status, attempt, message FROM job_events WHERE job_id = $1 ORDER BY seq",
        )
        .bind(id)
        .fetch_all(pool)
        .await?
        .iter()
        .map(read)
        .collect())
    }

    /// The gauge samples of the job's current attempt, in time order.
    pub async fn samples(&self, job_id: &str) -> Result<Vec<Sample>, Error> {
        on_pool!(self, pool => sqlx::query(
            "SELECT time, vals FROM gauge_samples WHERE job_id = $1 ORDER BY idx",
        )
        .bind(job_id)
        .fetch_all(pool)
        .await?
        .iter()
        .map(Sample::from_row)
        .collect())
    }

    pub async fn last_sample(&self, job_id: &str) -> Result<Option<Sample>, Error> {
        on_pool!(self, pool => sqlx::query(
            "SELECT time, vals FROM gauge_samples WHERE job_id = $1 ORDER BY idx DESC LIMIT 1",
        )
        .bind(job_id)
        .fetch_optional(pool)
        .await?
        .as_ref()
        .map(Sample::from_row)
        .transpose())
    }

    /// The summary metrics of a finished run, by gauge column.
    pub async fn metrics(&self, job_id: &str) -> Result<Vec<MetricRow>, Error> {
        fn read(row: &impl ReadRow) -> Result<MetricRow, Error> {
            Ok(MetricRow {
                name: row.text("name")?,
                last: row.opt_real("last")?,
                max: row.opt_real("max")?,
                mean: row.opt_real("mean")?,
                mean_standard_error: row.opt_real("mean_standard_error")?,
                mean_ci95: row.opt_real("mean_ci95")?,
            })
        }
        on_pool!(self, pool => sqlx::query(
            "SELECT name, last, max, mean, mean_standard_error, mean_ci95 FROM metrics \
             WHERE job_id = $1 ORDER BY name",
        )
        .bind(job_id)
        .fetch_all(pool)
        .await?
        .iter()
        .map(read)
        .collect())
    }

    pub async fn frames(&self, job_id: &str) -> Result<Vec<FrameRow>, Error> {
        on_pool!(self, pool => sqlx::query(
            "SELECT idx, time, particles, vtu_path, csv_path FROM frames WHERE job_id = $1 ORDER BY idx",
        )
        .bind(job_id)
        .fetch_all(pool)
        .await?
        .iter()
        .map(FrameRow::from_row)
        .collect())
    }

    pub async fn frame(&self, job_id: &str, index: i64) -> Result<Option<FrameRow>, Error> {
        on_pool!(self, pool => sqlx::query(
            "SELECT idx, time, particles, vtu_path, csv_path FROM frames WHERE job_id = $1 AND idx = $2",
        )
        .bind(job_id)
        .bind(index)
        .fetch_optional(pool)
        .await?
        .as_ref()
        .map(FrameRow::from_row)
        .transpose())
    }

    /// Deletes a finished job and everything recorded about it (the foreign keys cascade).
    /// Returns false when there was no finished job with that id (it is queued, running, or
    /// gone).
    pub async fn delete_finished_job(&self, id: &str) -> Result<bool, Error> {
        let deleted = on_pool!(self, pool => sqlx::query(
            "DELETE FROM jobs WHERE id = $1 AND status IN ('succeeded', 'failed', 'cancelled')",
        )
        .bind(id)
        .execute(pool)
        .await?
        .rows_affected());
        Ok(deleted > 0)
    }
}
