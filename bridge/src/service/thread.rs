//! The mission task's own thread: a current-thread tokio runtime that runs nothing else.
//!
//! On the service's shared runtime the mission task waits behind whatever the worker that
//! its tick wakes is running (the links' decoding, an in-process plant's physics, the
//! API), which showed as the p99 of the tick jitter (docs/performance.md). On a thread of
//! its own, the ticker's wake-up goes straight to it. The links, the recorder, the API and
//! the built-in plant stay on the shared runtime; they talk to the mission task through
//! channels and shared counters, which do not care which runtime polls them, and the
//! commands go out by the links' non-blocking writes (`crate::link::direct`). This runtime
//! has only a timer, so nothing on the mission task may open a socket; the `/sim`
//! requests it starts run on the shared runtime (`background`).

use std::future::Future;

use tokio::runtime::Handle;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// Runs `task` on a new thread named `mission`; the handle (on the calling runtime)
/// completes with its output, or with the default if the thread died.
pub fn spawn<F>(task: F) -> std::io::Result<JoinHandle<F::Output>>
where
    F: Future + Send + 'static,
    F::Output: Default + Send + 'static,
{
    let background = Handle::current();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()?;
    let (done, finished) = oneshot::channel();
    std::thread::Builder::new()
        .name("mission".into())
        .spawn(move || {
            let _ = done.send(runtime.block_on(task));
        })?;
    Ok(background.spawn(async move { finished.await.unwrap_or_default() }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn the_task_runs_on_its_own_thread_and_its_output_comes_back() {
        let caller = std::thread::current().id();
        let h = spawn(async move {
            tokio::time::sleep(std::time::Duration::from_millis(5)).await;
            (std::thread::current().id() != caller, 7u32)
        })
        .unwrap();
        let (elsewhere, out) = tokio::time::timeout(std::time::Duration::from_secs(5), h)
            .await
            .expect("done within 5 s")
            .unwrap();
        assert!(elsewhere);
        assert_eq!(out, 7);
    }
}
