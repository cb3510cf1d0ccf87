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

    /// A page of jobs, newest first: those with `seq < before` (the cursor), of `tenant` (all
    /// when `None`), filtered by status (any of `statuses`; all when empty) and tag.
    pub async fn list_jobs(
        &self,
        tenant: Option<&str>,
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
        if tenant.is_some() {
            conditions.push(format!("j.tenant = {}", mark()));
        }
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
            if let Some(tenant) = tenant {
                query = query.bind(tenant);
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

    /// 1-based queue positions of every queued job, by `seq`: the order in which the claim
    /// would start them if nothing finished meanwhile (fair share between tenants, then
    /// priority, then age; see [`claim_order`]). The queue holds at most `max_queued_jobs` rows.
    pub async fn queue_positions(&self) -> Result<HashMap<i64, i64>, Error> {
        let (queued, running) = on_pool!(self, pool => {
            let queued = sqlx::query_as::<_, (i64, String, i64)>(
                "SELECT seq, tenant, priority FROM jobs WHERE status = 'queued' \
                 ORDER BY priority DESC, seq ASC",
            )
            .fetch_all(pool)
            .await?;
            let running = sqlx::query_as::<_, (String, i64, Option<i64>, i64)>(
                "SELECT t.id, (SELECT COUNT(*) FROM jobs r WHERE r.tenant = t.id \
                     AND r.status IN ('running', 'cancelling')), t.max_running_jobs, \
                     COALESCE((SELECT MAX(l.started_at) FROM jobs l WHERE l.tenant = t.id \
                         AND l.started_at IS NOT NULL), 0) \
                 FROM tenants t",
            )
            .fetch_all(pool)
            .await?;
            (queued, running)
        });
        let order = claim_order(&queued, &running);
        Ok(order
            .into_iter()
            .enumerate()
            .map(|(i, seq)| (seq, i as i64 + 1))
            .collect())
    }

    /// The 1-based queue position of one queued job (1 when it is no longer queued).
    pub async fn queue_position(&self, seq: i64) -> Result<i64, Error> {
        Ok(self
            .queue_positions()
            .await?
            .get(&seq)
            .copied()
            .unwrap_or(1))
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
        let page = self
            .samples_page(job_id, f64::NEG_INFINITY, f64::INFINITY, None, i64::MAX)
            .await?;
        Ok(page.into_iter().map(|(_, sample)| sample).collect())
    }

    /// At most `limit` gauge samples with `from <= time <= to` and an index after `after`,
    /// in time order, each with its index: one range scan of the primary key, so that a page
    /// costs what it holds however long the run.
    pub async fn samples_page(
        &self,
        job_id: &str,
        from: f64,
        to: f64,
        after: Option<i64>,
        limit: i64,
    ) -> Result<Vec<(i64, Sample)>, Error> {
        on_pool!(self, pool => sqlx::query(
            "SELECT idx, time, vals FROM gauge_samples \
             WHERE job_id = $1 AND idx > $2 AND time >= $3 AND time <= $4 ORDER BY idx LIMIT $5",
        )
        .bind(job_id)
        .bind(after.unwrap_or(-1))
        .bind(from)
        .bind(to)
        .bind(limit)
        .fetch_all(pool)
        .await?
        .iter()
        .map(|row| Ok((row.int("idx")?, Sample::from_row(row)?)))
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

    /// Finished jobs whose run ended before `before` (milliseconds), oldest first: what
    /// retention deletes.
    pub async fn finished_jobs_before(
        &self,
        before: i64,
        limit: i64,
    ) -> Result<Vec<String>, Error> {
        on_pool!(self, pool => sqlx::query_scalar(
            "SELECT id FROM jobs WHERE finished_at < $1 \
                 AND status IN ('succeeded', 'failed', 'cancelled') \
             ORDER BY finished_at LIMIT $2",
        )
        .bind(before)
        .bind(limit)
        .fetch_all(pool)
        .await)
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

/// The order in which the claim would start the `queued` jobs (`(seq, tenant, priority)`, in
/// priority then age order) if none finished meanwhile, given each tenant's running jobs,
/// running-jobs quota and last start (`running`): each time the next job of the tenant with
/// the fewest running, then the one served longest ago, then the highest priority, then the
/// oldest; a tenant at its quota waits until all others have gone.
pub(super) fn claim_order(
    queued: &[(i64, String, i64)],
    running: &[(String, i64, Option<i64>, i64)],
) -> Vec<i64> {
    use std::collections::VecDeque;
    struct Tenant {
        running: i64,
        quota: i64,
        last_start: i64,
        jobs: VecDeque<(i64, i64)>,
    }
    // Within a tenant the order is fixed (priority, then age): one queue per tenant.
    let mut tenants: Vec<Tenant> = Vec::new();
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (seq, tenant, priority) in queued {
        let at = *index.entry(tenant.as_str()).or_insert_with(|| {
            let known = running.iter().find(|(t, ..)| t == tenant);
            tenants.push(Tenant {
                running: known.map_or(0, |k| k.1),
                quota: known.and_then(|k| k.2).unwrap_or(i64::MAX),
                last_start: known.map_or(0, |k| k.3),
                jobs: VecDeque::new(),
            });
            tenants.len() - 1
        });
        tenants[at].jobs.push_back((*seq, *priority));
    }
    let mut order = Vec::with_capacity(queued.len());
    // Simulated starts come after every real one.
    let mut clock = i64::MAX - queued.len() as i64;
    loop {
        let next = tenants
            .iter()
            .enumerate()
            .filter_map(|(i, t)| {
                t.jobs.front().map(|(seq, priority)| {
                    (
                        (
                            t.running >= t.quota,
                            t.running,
                            t.last_start,
                            -*priority,
                            *seq,
                        ),
                        i,
                    )
                })
            })
            .min();
        let Some((_, i)) = next else { break };
        let tenant = &mut tenants[i];
        if let Some((seq, _)) = tenant.jobs.pop_front() {
            order.push(seq);
            tenant.running += 1;
            tenant.last_start = clock;
            clock += 1;
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::claim_order;

    #[test]
    fn the_claim_order_shares_fairly_then_follows_priority_and_age() {
        let queued: Vec<(i64, String, i64)> = vec![
            (1, "a".into(), 0),
            (2, "a".into(), 0),
            (3, "a".into(), 0),
            (4, "b".into(), 0),
            (5, "c".into(), 5),
        ];
        // a runs one job already; c has a high priority but is at its quota of 1.
        let running = vec![("a".into(), 1, None, 100), ("c".into(), 1, Some(1), 50)];
        assert_eq!(claim_order(&queued, &running), [4, 1, 2, 3, 5]);
        // Nothing runs: c's priority first, then a and b alternate, each served in turn.
        assert_eq!(claim_order(&queued, &[]), [5, 1, 4, 2, 3]);
        // One worker, nothing running: b, served longest ago, goes before a's backlog.
        let running = vec![("a".into(), 0, None, 100), ("b".into(), 0, None, 10)];
        assert_eq!(claim_order(&queued[..4], &running), [4, 1, 2, 3]);
    }
}
