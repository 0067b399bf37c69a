//! The check instance: a second instance of the run's controller FMU, configured as the
//! live one and kept at the same tunable values, on a thread of its own. Every value the
//! page asks for is set on it first; only a value it accepts is queued to the real-time
//! thread. So the FMU's checks of a refused value (its `u_min < u_max` rule, the whole
//! design again for a new `k`) and the text of its reason run here, never in the loop,
//! and the page is told the FMU's own reason (`u_min[1] = 0.4 must be below u_max[1] =
//! 0.3 ...`) instead of a status code.
//!
//! The two instances agree because they start from the same configuration and see the
//! same accepted values in the same order (the loop applies the queue in order). If the
//! live instance refuses a value this one accepted, or the queue is full, the caller puts
//! the value in force back here with [`Shadow::restore`].

use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

use crate::controller::ControllerFmu;

/// How long a check may take before the page is told so (a `k` check designs the
/// controller again: milliseconds).
const CHECK_TIMEOUT: Duration = Duration::from_secs(5);

enum Job {
    Check {
        name: String,
        vr: u32,
        value: f64,
        reply: mpsc::SyncSender<Result<f64, String>>,
    },
    Restore {
        vr: u32,
        value: f64,
    },
}

/// The check instance's thread (ends when this is dropped).
pub struct Shadow {
    jobs: Option<mpsc::Sender<Job>>,
    handle: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Shadow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shadow").finish_non_exhaustive()
    }
}

impl Shadow {
    /// Start the thread; `make` opens, configures and initializes the instance there
    /// (the same steps as the live instance's). Its error is returned here.
    pub fn start<F>(make: F) -> Result<Self, String>
    where
        F: FnOnce() -> Result<ControllerFmu, String> + Send + 'static,
    {
        let (ready_tx, ready_rx) = mpsc::sync_channel::<Result<(), String>>(1);
        let (jobs, rx) = mpsc::channel::<Job>();
        let handle = std::thread::Builder::new()
            .name("flexjoint-tune-check".into())
            .spawn(move || {
                let mut fmu = match make() {
                    Ok(f) => {
                        let _ = ready_tx.send(Ok(()));
                        f
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                serve(&mut fmu, &rx);
            })
            .map_err(|e| format!("cannot start the tuning check thread: {e}"))?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self {
                jobs: Some(jobs),
                handle: Some(handle),
            }),
            Ok(Err(e)) => {
                let _ = handle.join();
                Err(format!("the tuning check instance of the FMU: {e}"))
            }
            Err(_) => {
                let _ = handle.join();
                Err("the tuning check instance of the FMU did not start".into())
            }
        }
    }

    /// Set `name` (value reference `vr`) to `value` on the check instance: `Ok(previous)`
    /// with the value it had (the new one is now in force there), or `Err` with the
    /// FMU's reason (nothing changed).
    pub fn check(&self, name: &str, vr: u32, value: f64) -> Result<f64, String> {
        let (reply, answer) = mpsc::sync_channel(1);
        let job = Job::Check {
            name: name.to_string(),
            vr,
            value,
            reply,
        };
        let sent = self.jobs.as_ref().is_some_and(|j| j.send(job).is_ok());
        if !sent {
            return Err("the tuning check instance has stopped".into());
        }
        match answer.recv_timeout(CHECK_TIMEOUT) {
            Ok(r) => r,
            Err(_) => Err(format!(
                "the FMU's check of the value took longer than {} s",
                CHECK_TIMEOUT.as_secs()
            )),
        }
    }

    /// Put `value` back in force on the check instance (a value it accepted did not
    /// reach, or was refused by, the live instance).
    pub fn restore(&self, vr: u32, value: f64) {
        if let Some(j) = &self.jobs {
            let _ = j.send(Job::Restore { vr, value });
        }
    }
}

impl Drop for Shadow {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn serve(fmu: &mut ControllerFmu, rx: &mpsc::Receiver<Job>) {
    while let Ok(job) = rx.recv() {
        match job {
            Job::Check {
                name,
                vr,
                value,
                reply,
            } => {
                let _ = reply.send(check_one(fmu, &name, vr, value));
            }
            Job::Restore { vr, value } => {
                let _ = crate::import::capture_messages(|| fmu.set_tunable(vr, value));
            }
        }
    }
}

fn check_one(fmu: &mut ControllerFmu, name: &str, vr: u32, value: f64) -> Result<f64, String> {
    let previous = fmu.get_real_by_name(name)?;
    let (r, messages) = crate::import::capture_messages(|| fmu.set_tunable(vr, value));
    match r {
        Ok(()) => Ok(previous),
        // the FMU's own words if it logged any, else the call's status
        Err(status) if messages.is_empty() => Err(status.to_string()),
        Err(_) => Err(messages.join("; ")),
    }
}
