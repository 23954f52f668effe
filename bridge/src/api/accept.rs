//! The API's accept loop and its connection limit.
//!
//! At most `max_connections` connections are open. When one more arrives, the oldest
//! connection that has not sent a request yet is closed to make room for it; only when every
//! open connection has sent one is the newcomer closed instead. Refusing newcomers outright
//! would let anyone who holds `max_connections` idle sockets lock every real client out for as
//! long as they keep reconnecting; evicting the oldest silent one means such a flood only
//! ever displaces itself, since a real client sends its request within milliseconds of
//! connecting and is then no longer a candidate. Silent connections also end on their own
//! after the header read time-out.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use axum::Router;
use hyper::server::conn::http1;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use tokio::net::TcpListener;
use tokio::sync::Notify;

/// One open connection, as the limit sees it.
struct Open {
    /// Set at its first request.
    requested: Arc<AtomicBool>,
    /// Closes it.
    close: Arc<Notify>,
}

/// The open connections, in the order they were accepted.
#[derive(Default)]
struct Table {
    next: u64,
    open: BTreeMap<u64, Open>,
}

impl Table {
    /// Makes room for one more connection within `limit`: true when there is room (an
    /// older connection that never sent a request closed if needed).
    fn make_room(&mut self, limit: usize) -> bool {
        if self.open.len() < limit {
            return true;
        }
        let silent = self
            .open
            .iter()
            .find(|(_, c)| !c.requested.load(Ordering::Relaxed))
            .map(|(&id, _)| id);
        match silent.and_then(|id| self.open.remove(&id)) {
            Some(c) => {
                c.close.notify_one();
                true
            }
            None => false,
        }
    }

    fn insert(&mut self, open: Open) -> u64 {
        let id = self.next;
        self.next += 1;
        self.open.insert(id, open);
        id
    }
}

/// The hyper service of one connection: the router, marking the connection as requested.
#[derive(Clone)]
struct Marked {
    inner: TowerToHyperService<Router>,
    requested: Arc<AtomicBool>,
}

impl<R> hyper::service::Service<R> for Marked
where
    TowerToHyperService<Router>: hyper::service::Service<R>,
{
    type Response = <TowerToHyperService<Router> as hyper::service::Service<R>>::Response;
    type Error = <TowerToHyperService<Router> as hyper::service::Service<R>>::Error;
    type Future = <TowerToHyperService<Router> as hyper::service::Service<R>>::Future;

    fn call(&self, req: R) -> Self::Future {
        self.requested.store(true, Ordering::Relaxed);
        self.inner.call(req)
    }
}

/// Accepts connections until the listener fails for good, each served by a task of its own.
pub(super) async fn run(
    listener: TcpListener,
    app: Router,
    header_timeout: Duration,
    max_connections: usize,
) -> std::io::Result<()> {
    let table = Arc::new(Mutex::new(Table::default()));
    let limit = max_connections.max(1);
    loop {
        let stream = match listener.accept().await {
            Ok((stream, _)) => stream,
            // Out of file descriptors or a connection reset before accept: keep serving the
            // connections there are; retrying at once would spin.
            Err(e) => {
                tracing::warn!("api: accept failed: {e}");
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let requested = Arc::new(AtomicBool::new(false));
        let close = Arc::new(Notify::new());
        let id = {
            // The table is only touched by these short sections, none of which can panic
            // half-way; a poisoned lock still holds a consistent table.
            let mut t = table.lock().unwrap_or_else(PoisonError::into_inner);
            if !t.make_room(limit) {
                drop(stream);
                continue;
            }
            t.insert(Open {
                requested: requested.clone(),
                close: close.clone(),
            })
        };
        let _ = stream.set_nodelay(true);
        let service = Marked {
            inner: TowerToHyperService::new(app.clone()),
            requested,
        };
        let table = table.clone();
        tokio::spawn(async move {
            let mut builder = http1::Builder::new();
            builder
                .timer(TokioTimer::new())
                .header_read_timeout(header_timeout);
            let conn = builder
                .serve_connection(TokioIo::new(stream), service)
                .with_upgrades();
            tokio::select! {
                r = conn => {
                    if let Err(e) = r {
                        tracing::debug!("api: connection ended: {e}");
                    }
                }
                _ = close.notified() => tracing::debug!("api: silent connection closed for a new one"),
            }
            table
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .open
                .remove(&id);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open(requested: bool) -> (Open, Arc<Notify>) {
        let close = Arc::new(Notify::new());
        (
            Open {
                requested: Arc::new(AtomicBool::new(requested)),
                close: close.clone(),
            },
            close,
        )
    }

    #[tokio::test]
    async fn the_oldest_silent_connection_makes_room_and_busy_ones_stay() {
        let mut t = Table::default();
        let (a, _) = open(true);
        let (b, b_close) = open(false);
        let (c, _) = open(false);
        let a = t.insert(a);
        let b = t.insert(b);
        let c = t.insert(c);
        assert!(t.make_room(4), "below the limit");
        assert_eq!(t.open.len(), 3);
        assert!(t.make_room(3));
        assert!(!t.open.contains_key(&b), "the oldest silent one goes");
        let closed = tokio::time::timeout(Duration::from_millis(500), b_close.notified()).await;
        assert!(closed.is_ok(), "and is told to close");
        assert!(t.open.contains_key(&a) && t.open.contains_key(&c));
        if let Some(o) = t.open.get(&c) {
            o.requested.store(true, Ordering::Relaxed);
        }
        assert!(!t.make_room(2), "every open connection has sent a request");
        assert_eq!(t.open.len(), 2);
    }
}
