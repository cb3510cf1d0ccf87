-- jetsph server schema, version 5, for PostgreSQL: the fair-share claim's indexes, the same as
-- migrations/sqlite/0005_claim_indexes.sql (which explains each).
CREATE INDEX jobs_by_status_tenant_order ON jobs (status, tenant, priority DESC, seq ASC);
DROP INDEX jobs_by_tenant_started;
CREATE INDEX jobs_by_tenant_last_start ON jobs (tenant, started_at) WHERE started_at IS NOT NULL;
