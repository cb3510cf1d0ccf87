-- jetsph server schema, version 3: resolution studies, refined sweeps, and the statistical
-- uncertainty of each gauge's mean.
--
-- A study is one configuration run at three or more particle spacings (its levels), each level
-- an ordinary job in `jobs`, queued in the same transaction as the study and tagged
-- `study:<id>`. The study keeps its checked, normalised request (`StudyPlan::request`), from
-- which its levels and metrics are planned again when its table is read, and its own list of
-- (level, job) so that the table survives a job's deletion (that level then reads as failed).
--
-- A sweep with a refinement is one study per swept value: `sweeps.study_json` holds the
-- refinement (refine, metrics, window), and each of its studies names the sweep and its place in
-- it. Such a sweep has no `sweep_jobs` rows; its jobs are its studies'.

CREATE TABLE studies (
    seq                 INTEGER PRIMARY KEY AUTOINCREMENT,
    id                  TEXT    NOT NULL UNIQUE,
    -- The template or preset name, or the case's name; with the swept value for a sweep's study.
    name                TEXT    NOT NULL,
    -- The template or preset; NULL for a study of a case.
    template            TEXT,
    dimensions          INTEGER NOT NULL,
    -- `particles_across` or `particle_spacing`.
    refine_parameter    TEXT    NOT NULL,
    -- The checked, normalised request (template and parameters or case, refine, metrics,
    -- window), as JSON text.
    request_json        TEXT    NOT NULL,
    -- The refined sweep this study is one value of, its place there and the swept value (JSON
    -- text); all NULL for a study on its own.
    sweep_id            TEXT    REFERENCES sweeps (id) ON DELETE CASCADE,
    sweep_index         INTEGER,
    sweep_value_json    TEXT,
    created_at          INTEGER NOT NULL
);
CREATE INDEX studies_by_sweep ON studies (sweep_id, sweep_index);

CREATE TABLE study_jobs (
    study_id    TEXT    NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    -- 0 = the coarsest level: the order the plan runs them in.
    level       INTEGER NOT NULL,
    -- The refined parameter's value and the level's particle spacing dx, m.
    value       REAL    NOT NULL,
    spacing     REAL    NOT NULL,
    -- Not a foreign key: a deleted job leaves its row, which then has no job to join.
    job_id      TEXT    NOT NULL,
    PRIMARY KEY (study_id, level)
) WITHOUT ROWID;
CREATE INDEX study_jobs_by_job ON study_jobs (job_id);

-- A refined sweep's refinement: {"refine": ..., "metrics": [...], "window": ...}; NULL for a
-- plain sweep.
ALTER TABLE sweeps ADD COLUMN study_json TEXT;

-- The mean's standard error by batch means and the half-width of its 95% interval (Student's
-- t), over the same second half of the run as `mean`; NULL for fewer than two samples and for
-- runs recorded before this version.
ALTER TABLE metrics ADD COLUMN mean_standard_error REAL;
ALTER TABLE metrics ADD COLUMN mean_ci95 REAL;
