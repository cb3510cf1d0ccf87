//! A write transaction on either backend, and the few statements whose text differs between
//! them.
//!
//! SQLite has one writer at a time: a transaction that reads before it writes starts with
//! `BEGIN IMMEDIATE`, which takes the write lock up front (a deferred one that upgrades from
//! read to write can fail with `SQLITE_BUSY` instead of waiting). PostgreSQL runs writers side
//! by side under `READ COMMITTED`: a transaction that decides from what it read locks those
//! rows (`FOR UPDATE`, or `FOR UPDATE SKIP LOCKED` where another worker may take the next row
//! instead), and the queue's size check takes a transaction-scoped advisory lock.

use sqlx::{Postgres, Sqlite, Transaction};

use super::{Backend, Error, Store};

/// A transaction on the store's backend.
pub(super) enum Tx {
    Sqlite(Transaction<'static, Sqlite>),
    Postgres(Transaction<'static, Postgres>),
}

/// The `NOTIFY` channel that wakes idle workers: a job was queued.
pub(super) const QUEUED_CHANNEL: &str = "jetsph_queued";
/// The `NOTIFY` channel that carries a job's progress events between nodes (JSON payloads).
pub(super) const PROGRESS_CHANNEL: &str = "jetsph_progress";

/// The advisory lock key that serialises the queue-size check with the insert that follows it.
const QUEUE_LOCK: i64 = 0x6a65_7473_7068; // "jetsph"

impl Store {
    /// Begins a transaction that will write after it reads (see the module's notes).
    pub(super) async fn begin_write(&self) -> Result<Tx, Error> {
        match &self.backend {
            Backend::Sqlite(pool) => Ok(Tx::Sqlite(pool.begin_with("BEGIN IMMEDIATE").await?)),
            Backend::Postgres(pool) => Ok(Tx::Postgres(pool.begin().await?)),
        }
    }

    /// Whether the backend has row locks (`FOR UPDATE`).
    pub(super) fn is_postgres(&self) -> bool {
        matches!(self.backend, Backend::Postgres(_))
    }
}

impl Tx {
    pub(super) async fn commit(self) -> Result<(), Error> {
        match self {
            Tx::Sqlite(tx) => tx.commit().await,
            Tx::Postgres(tx) => tx.commit().await,
        }
    }

    pub(super) async fn rollback(self) -> Result<(), Error> {
        match self {
            Tx::Sqlite(tx) => tx.rollback().await,
            Tx::Postgres(tx) => tx.rollback().await,
        }
    }

    /// The clause that locks the rows a `SELECT` read until the transaction ends: `FOR UPDATE`
    /// (with `SKIP LOCKED` when `skip_locked`) on PostgreSQL; nothing on SQLite, whose
    /// `BEGIN IMMEDIATE` already holds the only write lock.
    pub(super) fn lock_clause(&self, skip_locked: bool) -> &'static str {
        match (self, skip_locked) {
            (Tx::Sqlite(_), _) => "",
            (Tx::Postgres(_), false) => " FOR UPDATE",
            (Tx::Postgres(_), true) => " FOR UPDATE SKIP LOCKED",
        }
    }

    /// Serialises queue-size checks: concurrent submissions on PostgreSQL would each count
    /// the queue before the other's insert is visible.
    pub(super) async fn lock_queue(&mut self) -> Result<(), Error> {
        if let Tx::Postgres(tx) = self {
            sqlx::query("SELECT pg_advisory_xact_lock($1)")
                .bind(QUEUE_LOCK)
                .execute(&mut **tx)
                .await?;
        }
        Ok(())
    }

    /// `NOTIFY channel, payload` on PostgreSQL, delivered when the transaction commits;
    /// nothing on SQLite (its nodes poll).
    pub(super) async fn notify(&mut self, channel: &str, payload: &str) -> Result<(), Error> {
        if let Tx::Postgres(tx) = self {
            sqlx::query("SELECT pg_notify($1, $2)")
                .bind(channel)
                .bind(payload)
                .execute(&mut **tx)
                .await?;
        }
        Ok(())
    }
}
