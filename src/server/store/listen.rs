//! What other nodes say through the database: PostgreSQL's `LISTEN`. A job was queued (wake an
//! idle worker), or a running job reported progress (tell this node's watchers). SQLite has no
//! such channel; its nodes poll.

use sqlx::postgres::PgListener;

use super::tx::{PROGRESS_CHANNEL, QUEUED_CHANNEL};
use super::{Backend, Error, Store};

/// One message from another node (or this one).
#[derive(Clone, Debug, PartialEq)]
pub enum Notice {
    /// A job was queued or requeued (its id).
    Queued(String),
    /// A running job's progress event, as JSON.
    Progress(String),
}

/// A connection that listens to the store's channels.
pub struct Listener {
    inner: PgListener,
}

impl Store {
    /// Listens to the queue and progress channels; `None` on SQLite.
    pub async fn listen(&self) -> Result<Option<Listener>, Error> {
        let Backend::Postgres(pool) = &self.backend else {
            return Ok(None);
        };
        let mut inner = PgListener::connect_with(pool).await?;
        inner.listen_all([QUEUED_CHANNEL, PROGRESS_CHANNEL]).await?;
        Ok(Some(Listener { inner }))
    }
}

impl Listener {
    /// The next message. After a lost connection it reconnects and listens again (messages
    /// sent in between are lost: the pollers cover them).
    pub async fn next(&mut self) -> Result<Notice, Error> {
        loop {
            let message = self.inner.recv().await?;
            let payload = message.payload().to_string();
            match message.channel() {
                QUEUED_CHANNEL => return Ok(Notice::Queued(payload)),
                PROGRESS_CHANNEL => return Ok(Notice::Progress(payload)),
                _ => continue,
            }
        }
    }
}
