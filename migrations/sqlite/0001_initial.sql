-- jetsph server schema, version 1.
--
-- Times are integer milliseconds since the Unix epoch (UTC). Every table that a list endpoint
-- pages through has an integer `seq` primary key: "newest first" is `ORDER BY seq DESC`, and a
-- page cursor is the last `seq` served, so paging is an index range scan however long the table.

-- Saved, validated case definitions, for reuse by `POST /v1/jobs {"case_id": ...}`.
CREATE TABLE cases (
    seq                 INTEGER PRIMARY KEY AUTOINCREMENT,
    id                  TEXT    NOT NULL UNIQUE,
    name                TEXT    NOT NULL,
    description         TEXT    NOT NULL,
    dimensions          INTEGER NOT NULL,
    -- The defaults-filled case (Case::to_value), as JSON text.
    case_json           TEXT    NOT NULL,
    estimated_particles INTEGER NOT NULL,
    created_at          INTEGER NOT NULL
);

-- The jobs table is the queue. A worker claims the oldest highest-priority `queued` row with
-- one UPDATE ... RETURNING, holds a lease on it that its heartbeats extend, and writes the
-- outcome. A `running`/`cancelling` row whose lease has expired belonged to a server that died.
CREATE TABLE jobs (
    seq                 INTEGER PRIMARY KEY AUTOINCREMENT,
    id                  TEXT    NOT NULL UNIQUE,
    case_id             TEXT,
    name                TEXT    NOT NULL,
    dimensions          INTEGER NOT NULL,
    estimated_particles INTEGER NOT NULL,
    status              TEXT    NOT NULL CHECK (status IN
                            ('queued', 'running', 'cancelling', 'succeeded', 'failed', 'cancelled')),
    priority            INTEGER NOT NULL DEFAULT 0,
    -- How many times a worker has started this job.
    attempts            INTEGER NOT NULL DEFAULT 0,
    idempotency_key     TEXT    UNIQUE,
    -- A digest of the submitted request, to refuse a reused key with a different request.
    request_digest      TEXT,
    -- JSON array of strings; `job_tags` indexes them.
    tags                TEXT    NOT NULL DEFAULT '[]',
    threads             INTEGER,
    max_wall_seconds    REAL    NOT NULL,
    -- The frozen, defaults-filled case the job runs (JSON text).
    case_json           TEXT    NOT NULL,
    -- Column names of the gauge samples, in sample order (JSON array).
    gauge_columns       TEXT    NOT NULL DEFAULT '[]',
    lease_owner         TEXT,
    lease_expires_at    INTEGER,
    heartbeat_at        INTEGER,
    -- Progress of the current attempt, written a couple of times a second while it runs.
    progress            REAL    NOT NULL DEFAULT 0,
    step                INTEGER NOT NULL DEFAULT 0,
    sim_time            REAL    NOT NULL DEFAULT 0,
    end_time            REAL    NOT NULL,
    dt                  REAL,
    particles           INTEGER,
    eta_seconds         REAL,
    wall_seconds        REAL,
    -- summary.json of the finished run (JSON text).
    summary_json        TEXT,
    error               TEXT,
    created_at          INTEGER NOT NULL,
    started_at          INTEGER,
    finished_at         INTEGER,
    updated_at          INTEGER NOT NULL
);

-- The claim: WHERE status = 'queued' ORDER BY priority DESC, seq ASC LIMIT 1 (and queue positions).
CREATE INDEX jobs_by_queue_order ON jobs (status, priority DESC, seq ASC);
-- The dashboard's status filter, newest first.
CREATE INDEX jobs_by_status_seq ON jobs (status, seq DESC);
-- The lease reaper: running/cancelling rows by lease expiry.
CREATE INDEX jobs_by_lease ON jobs (status, lease_expires_at);

CREATE TABLE job_tags (
    tag     TEXT    NOT NULL,
    job_seq INTEGER NOT NULL REFERENCES jobs (seq) ON DELETE CASCADE,
    PRIMARY KEY (tag, job_seq)
) WITHOUT ROWID;
CREATE INDEX job_tags_by_job ON job_tags (job_seq);

-- Every state a job has been in, with the attempt and why.
CREATE TABLE job_events (
    seq     INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id  TEXT    NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    at      INTEGER NOT NULL,
    status  TEXT    NOT NULL,
    attempt INTEGER NOT NULL,
    message TEXT
);
CREATE INDEX job_events_by_job ON job_events (job_id, seq);

-- One row per gauge sample: the values of every column as a JSON array in `jobs.gauge_columns`
-- order. `GET /metrics` reads a job's rows in one index range scan and transposes them, which
-- is far cheaper than one row per (sample, column).
CREATE TABLE gauge_samples (
    job_id  TEXT    NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    idx     INTEGER NOT NULL,
    time    REAL    NOT NULL,
    vals    TEXT    NOT NULL,
    PRIMARY KEY (job_id, idx)
) WITHOUT ROWID;

-- Summary metrics of a finished run, one row per gauge column (fountain height, spread width,
-- wall force components, ...): `last` over the run, `max` and `mean` over its second half.
CREATE TABLE metrics (
    job_id  TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    name    TEXT NOT NULL,
    last    REAL,
    max     REAL,
    mean    REAL,
    PRIMARY KEY (job_id, name)
) WITHOUT ROWID;
CREATE INDEX metrics_by_name ON metrics (name, max);

-- The particle frames a run wrote; the files live under DATA_DIR/jobs/{job_id}/.
CREATE TABLE frames (
    job_id    TEXT    NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    idx       INTEGER NOT NULL,
    time      REAL    NOT NULL,
    particles INTEGER NOT NULL,
    vtu_path  TEXT,
    csv_path  TEXT,
    PRIMARY KEY (job_id, idx)
) WITHOUT ROWID;
