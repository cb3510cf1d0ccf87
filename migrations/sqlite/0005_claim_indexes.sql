-- jetsph server schema, version 5: indexes for the fair-share claim (issue 12).
--
-- The claim ranks the tenants that have queued jobs (how many jobs each runs, when each last had a
-- job started) and then takes the best queued job of the winner (see `PICK` in
-- src/server/store/queue.rs). This index gives, without reading a table row, the tenants with
-- queued jobs, each tenant's queued jobs in claim order (priority, then age), and each tenant's
-- running jobs for the count.
CREATE INDEX jobs_by_status_tenant_order ON jobs (status, tenant, priority DESC, seq ASC);
-- When each tenant last had a job started: the maximum is the last entry of the tenant's range.
-- Only started jobs are indexed, so that PostgreSQL's backward scan for the maximum does not first
-- walk past every never-started (queued) job's NULL; it replaces the full index of version 4.
DROP INDEX jobs_by_tenant_started;
CREATE INDEX jobs_by_tenant_last_start ON jobs (tenant, started_at) WHERE started_at IS NOT NULL;
