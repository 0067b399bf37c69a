//! What every FMI version's instance holds and does the same way ([`Core`]): the model
//! and its freshly instantiated copy, the logger, the strings handed out by the string
//! getter; the lifecycle with rollback on a model error, the step rules, the
//! debug-logging settings. A version's instance adds its state machine's state and its
//! value-reference table, and turns the results here into its status codes.

use std::ffi::{CString, c_char};

use crate::logger::{Logger, c_string};
use crate::model::Model;

/// A step that did not happen, or failed.
#[derive(Debug)]
pub(crate) enum StepError {
    /// Refused before the model ran (bad arguments); the instance is unchanged.
    Refused(String),
    /// The model failed (its own message, with the step's interval); the version puts the
    /// instance in its state `Error`.
    Failed(String),
}

/// The part of an instance both versions share.
pub(crate) struct Core<M: Model> {
    /// Unique in the process; tags the FMU states the instance creates.
    pub(crate) id: u64,
    /// The model.
    pub(crate) model: M,
    /// The freshly instantiated model, for `fmi*Reset`.
    pub(crate) fresh: M,
    /// The instance's logger.
    pub(crate) log: Logger,
    /// Backing store of the strings last returned by the string getter.
    strings_out: Vec<CString>,
}

fn next_id() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// The checks of the experiment's start and stop times (`fmi2SetupExperiment`,
/// `fmi3EnterInitializationMode`).
pub(crate) fn check_experiment(start_time: f64, stop_time: Option<f64>) -> Result<(), String> {
    if !start_time.is_finite() {
        return Err(format!("startTime = {start_time} is not finite"));
    }
    if let Some(stop) = stop_time
        && !(stop.is_finite() && stop >= start_time)
    {
        return Err(format!(
            "stopTime = {stop} must be finite and >= startTime = {start_time}"
        ));
    }
    Ok(())
}

#[cold]
#[inline(never)]
fn bad_step(t: f64, h: f64) -> StepError {
    StepError::Refused(format!(
        "currentCommunicationPoint = {t} must be finite and communicationStepSize = {h} finite and > 0"
    ))
}

/// The model's message is moved here and dropped here, out of line: the step's path
/// keeps no cleanup code (and fewer saved registers).
#[cold]
#[inline(never)]
fn step_failed(t: f64, h: f64, e: String) -> StepError {
    StepError::Failed(format!("step [{t}, {t} + {h}) failed: {e}"))
}

impl<M: Model> Core<M> {
    /// The core of a freshly instantiated `model`.
    pub(crate) fn new(model: M, log: Logger) -> Self {
        Core {
            id: next_id(),
            fresh: model.clone(),
            model,
            log,
            strings_out: Vec::new(),
        }
    }

    /// Run `change` on the model; on `Err` the model is restored to what it was.
    fn or_rollback(
        &mut self,
        change: impl FnOnce(&mut M, &Logger) -> Result<(), String>,
    ) -> Result<(), String> {
        let backup = self.model.clone();
        let r = change(&mut self.model, &self.log);
        if r.is_err() {
            self.model = backup;
        }
        r
    }

    /// The model's part of `fmi*EnterInitializationMode`; on `Err` nothing changed.
    pub(crate) fn enter_initialization(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), String> {
        self.or_rollback(|m, _| m.enter_initialization(start_time, stop_time))
    }

    /// The model's part of `fmi*ExitInitializationMode` (the design checks); on `Err`
    /// nothing changed.
    pub(crate) fn exit_initialization(&mut self) -> Result<(), String> {
        self.or_rollback(|m, log| m.exit_initialization(log))
    }

    /// One communication step `[t, t + h)`: `t` finite, `h` finite and > 0, then the
    /// model's step (whose own rules, such as divergence and non-finite outputs, come
    /// back as its error message).
    #[inline]
    pub(crate) fn step(&mut self, t: f64, h: f64) -> Result<(), StepError> {
        if !(t.is_finite() && h.is_finite() && h > 0.0) {
            return Err(bad_step(t, h));
        }
        match self.model.do_step(t, h, &self.log) {
            Ok(()) => Ok(()),
            Err(e) => Err(step_failed(t, h, e)),
        }
    }

    /// The model as freshly instantiated (logging settings are kept).
    pub(crate) fn reset(&mut self) {
        self.model = self.fresh.clone();
        self.strings_out.clear();
    }

    /// `fmi*SetDebugLogging`: `categories` is `None` for a NULL array (allowed with n = 0,
    /// which sets every category); an element `None` is a NULL or non-UTF-8 string.
    pub(crate) fn set_debug_logging(
        &mut self,
        on: bool,
        n: usize,
        categories: Option<&[Option<&str>]>,
    ) -> Result<(), String> {
        if n == 0 {
            self.log.set_all(on);
            return Ok(());
        }
        let Some(cats) = categories else {
            return Err(format!("categories[] (nCategories = {n}) is NULL"));
        };
        self.log.set_listed(cats, on)
    }

    /// Hand out the strings of the model's String variables `vrs` through `out`: they stay
    /// valid until the next call, `fmi*Reset` or `fmi*FreeInstance` of this instance.
    pub(crate) fn hand_out_strings(
        &mut self,
        vrs: impl Iterator<Item = u32>,
        out: &mut [*const c_char],
    ) {
        self.strings_out = vrs.map(|r| c_string(self.model.get_string(r))).collect();
        for (o, s) in out.iter_mut().zip(&self.strings_out) {
            *o = s.as_ptr();
        }
    }

    /// Log that a panic was caught in `func`.
    #[cold]
    pub(crate) fn log_panic(&self, func: &dyn std::fmt::Display, what: &str) {
        self.log.fatal(&format!(
            "{func}: internal error (panic: {what}); the instance is in state Fatal and can only be freed"
        ));
    }

    /// Log an error of `func`.
    #[cold]
    pub(crate) fn log_error(&self, func: &dyn std::fmt::Display, message: &str) {
        self.log.error(&format!("{func}: {message}"));
    }
}
