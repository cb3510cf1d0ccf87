-- jetsph server schema, version 2: parameter sweeps.
--
-- A sweep is one base (a template with parameters, or a case) and one swept parameter with a
-- list of values; each value is one ordinary job in `jobs`, queued in the same transaction as
-- the sweep and tagged `sweep:<id>`. The sweep keeps its own list of (value, job) so that its
-- table survives a job's deletion (the row then reads as deleted).

CREATE TABLE sweeps (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT    NOT NULL UNIQUE,
    -- The template or preset name; NULL for a sweep over a case.
    template    TEXT,
    -- The template parameters (JSON object) or the defaults-filled base case (JSON object).
    base_json   TEXT    NOT NULL,
    -- A template parameter name, or a JSON path into the case (`inlets[0].speed`).
    parameter   TEXT    NOT NULL,
    -- The template name, or the base case's name, for listings.
    name        TEXT    NOT NULL,
    dimensions  INTEGER NOT NULL,
    created_at  INTEGER NOT NULL
);

CREATE TABLE sweep_jobs (
    sweep_id    TEXT    NOT NULL REFERENCES sweeps (id) ON DELETE CASCADE,
    idx         INTEGER NOT NULL,
    -- The swept value, as JSON text.
    value_json  TEXT    NOT NULL,
    -- Not a foreign key: a deleted job leaves its row, which then has no job to join.
    job_id      TEXT    NOT NULL,
    PRIMARY KEY (sweep_id, idx)
) WITHOUT ROWID;
CREATE INDEX sweep_jobs_by_job ON sweep_jobs (job_id);
