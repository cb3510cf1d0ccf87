//! What this node hears from the others through the store (PostgreSQL's `LISTEN`): a queued
//! job wakes an idle worker at once, and a running job's progress reaches this node's
//! watchers as if it ran here. On SQLite there is nothing to hear; workers poll the queue and
//! watchers poll the row.

use std::time::Duration;

use super::hub::ProgressEvent;
use super::Runs;
use crate::server::store::Notice;

/// Listens until the shutdown, reconnecting after a lost connection.
pub(super) async fn listen_loop(runs: Runs) {
    let mut shutdown = runs.shutdown_signal();
    while !runs.is_shutting_down() {
        let mut listener = match runs.store().listen().await {
            Ok(Some(listener)) => listener,
            Ok(None) => return,
            Err(e) => {
                tracing::warn!(error = %e, "cannot listen to the database; polling only");
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs(2)) => continue,
                    _ = shutdown.changed() => return,
                }
            }
        };
        // A notice may have been missed while (re)connecting: look at the queue once.
        runs.notify_jobs_queued();
        loop {
            let notice = tokio::select! {
                notice = listener.next() => notice,
                _ = shutdown.changed() => return,
            };
            match notice {
                Ok(Notice::Queued(_)) => runs.notify_job_queued(),
                Ok(Notice::Progress(payload)) => relay(&runs, &payload),
                Err(e) => {
                    tracing::warn!(error = %e, "lost the database listener; reconnecting");
                    break;
                }
            }
        }
    }
}

/// Hands another node's event to this node's watchers of that job, if it has any. A job that
/// runs here already publishes straight to them, fresher than its echo.
fn relay(runs: &Runs, payload: &str) {
    let event: ProgressEvent = match serde_json::from_str(payload) {
        Ok(event) => event,
        Err(e) => {
            tracing::debug!(error = %e, "ignored a progress notice that does not parse");
            return;
        }
    };
    if runs.runs_here(&event.job_id) {
        return;
    }
    let id = event.job_id.clone();
    runs.hub().publish(&id, event);
}
