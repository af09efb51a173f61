//! Long calls with the GIL released: the work runs on a worker thread (inside a rayon pool of
//! the requested size), while the calling thread waits for it, hands progress reports to the
//! Python callback and checks for signals every 50 ms.
//!
//! Python runs signal handlers only on the main thread, so the check must happen on the
//! thread that called in (the main one, for Ctrl-C) and not on the worker. When a handler
//! raises (KeyboardInterrupt) or the callback does, the stop flag is set; the run ends at the
//! end of its current step with `status: "interrupted"`, its files are complete up to there,
//! and the exception is raised once the worker has returned.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use slidewave::sim::Progress;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, RecvTimeoutError, Sender};
use std::sync::Arc;
use std::time::Duration;

/// How often the waiting thread checks for signals.
const POLL: Duration = Duration::from_millis(50);

/// What the worker tells the waiting thread.
enum Msg {
    Progress(Progress),
    Done,
}

struct DoneOnDrop<'a>(&'a Sender<Msg>);

impl Drop for DoneOnDrop<'_> {
    fn drop(&mut self) {
        let _ = self.0.send(Msg::Done);
    }
}

/// Handed to the work: where to send progress, and the flag that asks it to stop.
pub struct Seam {
    tx: Sender<Msg>,
    pub stop: Arc<AtomicBool>,
}

impl Seam {
    /// The stop flag, as the sweep functions take it.
    pub fn stop(&self) -> slidewave::sweep::run::Stop {
        Some(self.stop.clone())
    }

    /// A [`slidewave::sim::ProgressFn`] that forwards to the waiting thread.
    pub fn progress_fn(&self) -> slidewave::sim::ProgressFn {
        let tx = self.tx.clone();
        Arc::new(move |p: &Progress| {
            let _ = tx.send(Msg::Progress(*p));
        })
    }
}

/// A rayon pool of `threads` workers (default: `RAYON_NUM_THREADS`, else the number of CPUs),
/// as the CLI runs in.
pub fn pool(threads: Option<usize>) -> PyResult<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        b = b.num_threads(n.max(1));
    }
    b.build().map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("cannot start the thread pool: {e}")))
}

fn progress_dict<'py>(py: Python<'py>, p: &Progress) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", p.t)?;
    d.set_item("end_time", p.end_time)?;
    d.set_item("steps", p.steps)?;
    d.set_item("particles", p.particles)?;
    d.set_item("wall_s", p.wall_s)?;
    d.set_item("dt", p.dt)?;
    Ok(d)
}

/// Runs `work` (inside `pool` when given) on a worker thread with the GIL released, calling
/// `callback` (if any) with a progress dict for each report, and returns its result, or the
/// first exception raised by a signal handler or the callback (after `work` has returned). A
/// panic in `work` is resumed here (PyO3 raises it as PanicException).
pub fn supervise<T: Send>(
    py: Python<'_>,
    pool: Option<&rayon::ThreadPool>,
    callback: Option<&Py<PyAny>>,
    work: impl FnOnce(&Seam) -> T + Send,
) -> PyResult<T> {
    let (tx, rx) = channel::<Msg>();
    let seam = Seam { tx, stop: Arc::new(AtomicBool::new(false)) };
    let stop = seam.stop.clone();
    let (out, pending) = py.detach(move || {
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                // Sent on return and on a panic alike, so the wait below always ends.
                let _done = DoneOnDrop(&seam.tx);
                match pool {
                    Some(p) => p.install(|| work(&seam)),
                    None => work(&seam),
                }
            });
            let mut pending: Option<PyErr> = None;
            // The first exception is kept; any exception asks the work to stop.
            let fail = |pending: &mut Option<PyErr>, e: PyErr| {
                pending.get_or_insert(e);
                stop.store(true, Ordering::Relaxed);
            };
            loop {
                match rx.recv_timeout(POLL) {
                    Ok(Msg::Progress(p)) => {
                        // After an exception the callback is not called again.
                        if let (Some(cb), None) = (callback, &pending) {
                            let r = Python::attach(|py| -> PyResult<()> {
                                cb.bind(py).call1((progress_dict(py, &p)?,))?;
                                Ok(())
                            });
                            if let Err(e) = r {
                                fail(&mut pending, e);
                            }
                        }
                    }
                    Ok(Msg::Done) | Err(RecvTimeoutError::Disconnected) => break,
                    Err(RecvTimeoutError::Timeout) => {}
                }
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    fail(&mut pending, e);
                }
            }
            let out = worker.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
            (out, pending)
        })
    });
    match pending {
        Some(e) => Err(e),
        None => Ok(out),
    }
}
