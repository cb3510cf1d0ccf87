//! The store: every query and every state transition of the server's data, and nothing else.
//!
//! [`Store`] is the one handle the layers above hold. Its methods are the transitions (the
//! queue's claim, heartbeat, finish and requeue in [`queue`] and [`attempts`]) and the reads
//! (jobs, cases, sweeps, studies), each one statement or one transaction; no SQL lives outside this
//! folder, and nothing here knows about HTTP or the progress hub. Callers pass the clock
//! (`now`, milliseconds) and the limits (queue size, lease, attempts) in, so the store decides
//! nothing on its own.
//!
//! Two backends speak the same SQL: SQLite (the embedded default) and PostgreSQL (a shared queue
//! for several nodes). Statements are written once, with numbered parameters (`$1`), which both
//! drivers take; [`on_pool!`] and [`on_tx!`] compile one statement text for each backend. Where
//! the databases differ (row locks, `BEGIN IMMEDIATE`, `NOTIFY`), the difference sits in one
//! helper of [`tx`].
//!
//! Queries are built at run time (`sqlx::query`), so building the server needs no database.

mod attempts;
mod cases;
mod jobs;
mod listen;
mod migrations;
mod queue;
mod quotas;
mod rows;
mod studies;
mod sweeps;
mod tokens;
mod tx;

use std::str::FromStr;
use std::time::Duration;

use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{PgPool, SqlitePool};

pub use attempts::{Attempt, Finish, HandBack, ProgressUpdate, ProgressWrite};
pub use cases::NewCase;
pub use listen::{Listener, Notice};
pub use queue::{CancelOutcome, ClaimedJob, InsertOutcome, NewJob, Settled};
pub use quotas::OverQuota;
pub use rows::{
    parse_stored_case, CaseRow, FrameRow, JobDocuments, JobEvent, JobRow, JobStatus, MetricRow,
    Sample,
};
pub use studies::{NewStudy, StudyInsert, StudyLevelEntry, StudyLevelJob, StudyRow, SweepPlace};
pub use sweeps::{NewSweep, SweepEntry, SweepOutcome, SweepRow, SweepValue, METRIC_STATS};
pub use tokens::{CredentialKind, CredentialRow, NewCredential, NewToken, Quotas, TokenRow};

/// The store's error: the database driver's, the same for every backend sqlx speaks.
pub type Error = sqlx::Error;

/// Where the database is.
#[derive(Clone, Debug)]
pub enum Database {
    /// A `sqlite:` or `postgres:` URL from `--database-url` / `JETSPH_DATABASE_URL`.
    Url(String),
    /// The default, `DATA_DIR/jetsph.db`: opened by file name, so that a data directory whose
    /// path has characters a URL would need escaped (`%`, `?`, `#`) still works.
    File(std::path::PathBuf),
}

impl Database {
    /// A PostgreSQL URL (`postgres://` or `postgresql://`).
    pub fn is_postgres(&self) -> bool {
        matches!(self, Database::Url(url)
            if url.starts_with("postgres://") || url.starts_with("postgresql://"))
    }
}

impl std::fmt::Display for Database {
    /// The URL without its password, for logs.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Database::Url(url) => write!(f, "{}", redact_password(url)),
            Database::File(path) => write!(f, "sqlite://{}", path.display()),
        }
    }
}

/// `postgres://user:secret@host/db` -> `postgres://user:***@host/db`.
fn redact_password(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let Some((credentials, host)) = rest.split_once('@') else {
        return url.to_string();
    };
    match credentials.split_once(':') {
        Some((user, _)) => format!("{scheme}://{user}:***@{host}"),
        None => url.to_string(),
    }
}

/// How the store connects: the lease sets how long a writer may wait for a lock.
#[derive(Clone, Debug)]
pub struct StoreOptions {
    /// How long a statement waits for SQLite's write lock before failing. Kept well below the
    /// lease, so that a worker stuck behind a long write retries its heartbeat in time rather
    /// than losing the job.
    pub busy_timeout: Duration,
    /// Connections in the pool.
    pub max_connections: u32,
}

impl StoreOptions {
    /// Options for workers holding leases of `lease`: a quarter of it to wait for a lock.
    pub fn for_lease(lease: Duration) -> Self {
        Self {
            busy_timeout: (lease / 4).clamp(Duration::from_millis(250), Duration::from_secs(5)),
            max_connections: 8,
        }
    }
}

impl Default for StoreOptions {
    fn default() -> Self {
        Self::for_lease(Duration::from_secs(10))
    }
}

/// The database connections the store runs its queries on.
#[derive(Clone, Debug)]
enum Backend {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

/// `on_pool!(store, pool => body)`: `body` with `pool` bound to the store's pool, compiled once
/// for each backend (so one statement text serves both).
macro_rules! on_pool {
    ($store:expr, $pool:ident => $body:expr) => {
        match &$store.backend {
            $crate::server::store::Backend::Sqlite($pool) => $body,
            $crate::server::store::Backend::Postgres($pool) => $body,
        }
    };
}
pub(crate) use on_pool;

/// `on_tx!(tx, conn => body)`: `body` with `conn` bound to the transaction of either backend.
macro_rules! on_tx {
    ($tx:expr, $conn:ident => $body:expr) => {
        match $tx {
            $crate::server::store::tx::Tx::Sqlite($conn) => $body,
            $crate::server::store::tx::Tx::Postgres($conn) => $body,
        }
    };
}
pub(crate) use on_tx;

/// The handle to the server's data; cheap to clone (a pool of connections).
#[derive(Clone, Debug)]
pub struct Store {
    backend: Backend,
    /// Claims refused with SQLite's busy error and tried again, since the store opened.
    busy_retries: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl Store {
    /// Opens the database with the default options (see [`Store::open_with`]).
    pub async fn open(database: &Database) -> Result<Self, Error> {
        Self::open_with(database, &StoreOptions::default()).await
    }

    /// Opens the database and applies the migrations it does not have yet.
    ///
    /// SQLite is created if missing and opened in WAL mode, which lets the API read while a
    /// worker writes; `synchronous = FULL` syncs the log at every commit, so that a state
    /// change a client was answered for (a 202, a cancel, a delete) survives power loss too,
    /// not only a crashed process (`NORMAL` would lose the last commits before a checkpoint).
    /// A commit costs one fsync more; the workers' progress writes are a couple a second per
    /// job. PostgreSQL must exist; its
    /// migrations run under sqlx's advisory lock, so several nodes may start at once.
    pub async fn open_with(database: &Database, options: &StoreOptions) -> Result<Self, Error> {
        if database.is_postgres() {
            let Database::Url(url) = database else {
                unreachable!("a PostgreSQL database is a URL")
            };
            let connect = PgConnectOptions::from_str(url)?.application_name("jetsph");
            let pool = PgPoolOptions::new()
                .max_connections(options.max_connections)
                .min_connections(1)
                .acquire_timeout(Duration::from_secs(10))
                .connect_with(connect)
                .await?;
            migrations::run_postgres(&pool).await?;
            return Ok(Self::on(Backend::Postgres(pool)));
        }
        let connect = match database {
            Database::Url(url) => SqliteConnectOptions::from_str(url)?,
            Database::File(path) => SqliteConnectOptions::new().filename(path),
        };
        let connect = connect
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .busy_timeout(options.busy_timeout)
            .foreign_keys(true);
        if let Some(parent) = connect.get_filename().parent() {
            if !parent.as_os_str().is_empty() {
                std::fs::create_dir_all(parent)?;
            }
        }
        let pool = SqlitePoolOptions::new()
            .max_connections(options.max_connections)
            .min_connections(1)
            .connect_with(connect)
            .await?;
        migrations::run_sqlite(&pool).await?;
        Ok(Self::on(Backend::Sqlite(pool)))
    }

    fn on(backend: Backend) -> Self {
        Self {
            backend,
            busy_retries: Default::default(),
        }
    }

    /// How many times a claim was refused with SQLite's busy error (the write lock stayed
    /// taken past the busy timeout) and tried again, since the store opened; 0 on PostgreSQL.
    pub fn busy_retries(&self) -> u64 {
        self.busy_retries.load(std::sync::atomic::Ordering::Relaxed)
    }

    fn count_busy_retry(&self) {
        self.busy_retries
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }

    /// `sqlite` or `postgres`.
    pub fn backend_name(&self) -> &'static str {
        match self.backend {
            Backend::Sqlite(_) => "sqlite",
            Backend::Postgres(_) => "postgres",
        }
    }

    /// Closes every connection, waiting for those in use to be returned.
    pub async fn close(&self) {
        on_pool!(self, pool => pool.close().await)
    }
}

fn decode_error(column: &str, message: String) -> Error {
    sqlx::Error::ColumnDecode {
        index: column.to_string(),
        source: message.into(),
    }
}

fn encode_error(e: serde_json::Error) -> Error {
    sqlx::Error::Encode(e.into())
}

/// `usize`/`u64` counts as the integer columns hold them.
fn as_i64<T: TryInto<i64>>(n: T) -> i64 {
    n.try_into().unwrap_or(i64::MAX)
}

#[cfg(test)]
mod claim_tests;
#[cfg(test)]
mod tests;

#[cfg(test)]
mod url_tests {
    #[test]
    fn logs_show_no_password() {
        assert_eq!(
            super::redact_password("postgres://jetsph:s3cret@db:5432/jetsph"),
            "postgres://jetsph:***@db:5432/jetsph"
        );
        assert_eq!(super::redact_password("sqlite://x.db"), "sqlite://x.db");
    }
}
