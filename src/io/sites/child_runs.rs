//! Child `clearsight` processes that a batch runs, one per site. They start under a
//! registry so that an interrupt of the batch stops them gracefully: each gets SIGTERM
//! (so it removes its own partial files, as any interrupted run does) and the batch waits
//! for them before it exits, with no new one started after the interrupt.

use std::process::{Child, Command};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Whether the batch is stopping, and the children running.
struct State {
    stopping: bool,
    pids: Vec<u32>,
}

static STATE: Mutex<State> = Mutex::new(State {
    stopping: false,
    pids: Vec::new(),
});

/// Children started and not yet waited for.
static RUNNING: AtomicUsize = AtomicUsize::new(0);

fn state() -> MutexGuard<'static, State> {
    STATE.lock().unwrap_or_else(|e| e.into_inner())
}

/// Starts `cmd` as a registered child; `None` once the batch is stopping. Call
/// [`finished`] after waiting for it.
///
/// # Errors
/// When it cannot be started.
pub fn spawn(cmd: &mut Command) -> std::io::Result<Option<Child>> {
    let mut s = state();
    if s.stopping {
        return Ok(None);
    }
    let child = cmd.spawn()?;
    s.pids.push(child.id());
    RUNNING.fetch_add(1, Ordering::SeqCst);
    Ok(Some(child))
}

/// Records that the child `pid` has been waited for.
pub fn finished(pid: u32) {
    let mut s = state();
    if let Some(i) = s.pids.iter().position(|&p| p == pid) {
        s.pids.swap_remove(i);
        RUNNING.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Whether an interrupt has stopped the batch.
pub fn stopping() -> bool {
    state().stopping
}

/// Stops the batch: no child starts after this, every running child gets SIGTERM, and
/// this waits (up to `timeout`) until they have all been waited for.
pub fn stop_all(timeout: Duration) {
    {
        let mut s = state();
        s.stopping = true;
        for &pid in &s.pids {
            if let Some(p) = rustix::process::Pid::from_raw(pid as i32) {
                let _ = rustix::process::kill_process(p, rustix::process::Signal::TERM);
            }
        }
    }
    let start = Instant::now();
    while RUNNING.load(Ordering::SeqCst) > 0 && start.elapsed() < timeout {
        std::thread::sleep(Duration::from_millis(20));
    }
}
