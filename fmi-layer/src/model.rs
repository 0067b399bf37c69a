//! The contract between the generic FMI layer and one model core.
//!
//! A model core only computes and gets/sets values. Everything FMI-specific
//! (the state machine and its allowed-state mask, argument and pointer checks,
//! causality/variability rules for `fmi2Set*`, the refusal of non-finite reals,
//! logging, the FMU-state envelope with version and checksum, reset) lives in
//! the layer, once, for every FMU of the project.

use std::path::Path;

use crate::description::ModelDescription;

/// Where a model sends diagnostic messages. Implemented by the layer's logger,
/// which forwards to the host's `fmi2CallbackLogger` when the category is enabled.
pub trait Log {
    /// Log an informational message in a model-defined category
    /// (one of the categories the model's description declares).
    fn info(&self, category: &str, message: &str);
    /// Log a warning (category `logStatusWarning`).
    fn warning(&self, message: &str);
    /// Whether [`Log::info`] of `category` would reach the host (the category is enabled
    /// and the host gave a logger), so that a model can skip formatting a costly message
    /// nobody reads. `true` unless the implementation knows better.
    fn enabled(&self, category: &str) -> bool {
        let _ = category;
        true
    }
}

/// A periodic, time-based input clock of a model: it ticks at `t_start + k T`, `k = 0, 1, ...`,
/// where `T` is the value of the Real parameter named [`ClockSpec::interval_parameter`]
/// (a `fixed` parameter: the interval is known at the end of initialization and constant
/// afterwards). One tick is one activation of the model's discrete partition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockSpec {
    /// The clock's variable name (FMI 3.0: the `<Clock>`'s `name`).
    pub name: &'static str,
    /// Human-readable meaning.
    pub description: &'static str,
    /// Name of the Real parameter (in [`Model::description`]) whose value is the interval `T`.
    pub interval_parameter: &'static str,
}

/// One FMU's model core.
///
/// The layer guarantees, before calling any method:
/// - the call is allowed in the current FMI state;
/// - every value reference exists in [`Model::description`] with the right base type;
/// - for setters: the variable's causality and variability allow setting it now,
///   and every real in the call is finite;
/// - setters are two-phase: [`Model::check_real`] (and friends) is called for every
///   element of an `fmi2Set*` array first, then [`Model::check_reals`] once for the
///   whole `fmi2SetReal` call (the FMI 2 layer: when the call sets a variable marked by
///   [`Model::real_in_check_reals`]), and only if all pass are the values applied with
///   [`Model::set_real`]; so a refused call leaves the instance untouched. (The FMI 2
///   layer calls the `_at` forms, [`Model::check_real_at`] and friends, with the key of
///   [`Model::real_key`]; by default they forward to the plain forms.)
///
/// Errors are returned as `Err(message)`; the layer logs the message and returns
/// `fmi2Error`. A model never panics on purpose; if it does, the layer catches the
/// panic at the C boundary and reports `fmi2Fatal`.
pub trait Model: Sized + Clone + Send + 'static {
    /// The `modelIdentifier`, also the base name of the shared library.
    const MODEL_IDENTIFIER: &'static str;

    /// The model's periodic input clocks, for FMI versions that have clocks (FMI 3.0:
    /// a `<Clock>` variable each, activated in Scheduled Execution by
    /// `fmi3ActivateModelPartition`, see [`Model::activate_clock`]). Index `i` of this
    /// list is the clock id passed to [`Model::activate_clock`]. None by default.
    const CLOCKS: &'static [ClockSpec] = &[];

    /// Create a fresh instance. `resources` is the FMU's unpacked `resources/`
    /// folder when the host gave a usable `fmuResourceLocation`.
    fn instantiate(resources: Option<&Path>, log: &dyn Log) -> Result<Self, String>;

    /// The variable table this instance serves (its GUID is checked against the host's).
    fn description(&self) -> &ModelDescription;

    /// Read a Real variable.
    fn get_real(&self, vr: u32) -> f64;
    /// Validate a Real value before it is applied (beyond finiteness, which the layer checks).
    fn check_real(&self, vr: u32, value: f64) -> Result<(), String> {
        let _ = (vr, value);
        Ok(())
    }
    /// Validate a whole `fmi2SetReal` call, after every element passed
    /// [`Model::check_real`] and before any is applied: for constraints between values
    /// (say `u_min < u_max`, both set in one call, or a value the current design must
    /// accept). `vr` and `values` have the same length. The FMI 2 layer calls it only for
    /// a call that sets a variable marked by [`Model::real_in_check_reals`]; the FMI 3
    /// layer for every call, the hot path's too (inputs every step): keep it cheap when
    /// nothing in the call needs it.
    fn check_reals(&self, vr: &[u32], values: &[f64]) -> Result<(), String> {
        let _ = (vr, values);
        Ok(())
    }
    /// Apply a Real value that passed [`Model::check_real`] and [`Model::check_reals`].
    fn set_real(&mut self, vr: u32, value: f64);

    /// The model's own code for the Real variable `vr` (a *key*): the FMI 2 layer calls
    /// this once per Real value reference when it builds its value-reference table at
    /// `fmi2Instantiate`, stores the key next to its own entry, and passes it to
    /// [`Model::get_real_at`], [`Model::check_real_at`] and [`Model::set_real_at`], so that
    /// one `fmi2GetReal`/`fmi2SetReal` resolves each value reference once (in the layer's
    /// table) instead of once in the layer and again in every model method. A key must
    /// depend only on the variable table, never on the instance's state (it is computed
    /// once and kept across `fmi2Reset` and FMU-state restores). Default: `vr` itself.
    fn real_key(&self, vr: u32) -> u32 {
        vr
    }
    /// Whether an `fmi2SetReal` call that sets `vr` needs [`Model::check_reals`]: the FMI 2
    /// layer asks once per Real value reference at `fmi2Instantiate` and calls
    /// [`Model::check_reals`] only for calls that set at least one variable marked so
    /// (a model's whole-call constraints concern a few parameters, not the inputs set
    /// every step). Default: `true` (every call is checked).
    fn real_in_check_reals(&self, vr: u32) -> bool {
        let _ = vr;
        true
    }
    /// [`Model::get_real`] of `vr`, whose key ([`Model::real_key`]) is `key`.
    #[inline]
    fn get_real_at(&self, key: u32, vr: u32) -> f64 {
        let _ = key;
        self.get_real(vr)
    }
    /// [`Model::check_real`] of `vr`, whose key ([`Model::real_key`]) is `key`.
    #[inline]
    fn check_real_at(&self, key: u32, vr: u32, value: f64) -> Result<(), String> {
        let _ = key;
        self.check_real(vr, value)
    }
    /// [`Model::set_real`] of `vr`, whose key ([`Model::real_key`]) is `key`.
    #[inline]
    fn set_real_at(&mut self, key: u32, vr: u32, value: f64) {
        let _ = key;
        self.set_real(vr, value)
    }

    /// Read an Integer variable.
    fn get_integer(&self, vr: u32) -> i32 {
        let _ = vr;
        0
    }
    /// Validate an Integer value.
    fn check_integer(&self, vr: u32, value: i32) -> Result<(), String> {
        let _ = (vr, value);
        Ok(())
    }
    /// Apply an Integer value that passed [`Model::check_integer`].
    fn set_integer(&mut self, vr: u32, value: i32) {
        let _ = (vr, value);
    }

    /// Read a Boolean variable.
    fn get_boolean(&self, vr: u32) -> bool {
        let _ = vr;
        false
    }
    /// Validate a Boolean value.
    fn check_boolean(&self, vr: u32, value: bool) -> Result<(), String> {
        let _ = (vr, value);
        Ok(())
    }
    /// Apply a Boolean value that passed [`Model::check_boolean`].
    fn set_boolean(&mut self, vr: u32, value: bool) {
        let _ = (vr, value);
    }

    /// Read a String variable.
    fn get_string(&self, vr: u32) -> &str {
        let _ = vr;
        ""
    }
    /// Validate a String value.
    fn check_string(&self, vr: u32, value: &str) -> Result<(), String> {
        let _ = (vr, value);
        Ok(())
    }
    /// Apply a String value that passed [`Model::check_string`].
    fn set_string(&mut self, vr: u32, value: &str) {
        let _ = (vr, value);
    }

    /// `fmi2SetupExperiment` + `fmi2EnterInitializationMode`.
    fn enter_initialization(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<(), String> {
        let _ = (start_time, stop_time);
        Ok(())
    }
    /// `fmi2ExitInitializationMode`: validate parameters, run design checks, set initial state.
    /// On `Err` the layer restores the instance to what it was before the call.
    fn exit_initialization(&mut self, log: &dyn Log) -> Result<(), String>;
    /// `fmi2DoStep` over `[t, t + h)`; `h > 0` and finite is checked by the layer.
    /// On `Err` the layer leaves the instance in the error state.
    fn do_step(&mut self, t: f64, h: f64, log: &dyn Log) -> Result<(), String>;

    /// One tick of clock `clock` (an index into [`Model::CLOCKS`]) at `time`: run the
    /// clock's discrete partition exactly once with the current inputs. Used by FMI 3.0
    /// (`fmi3ActivateModelPartition` in Scheduled Execution, `fmi3SetClock` +
    /// `fmi3UpdateDiscreteStates` in Co-Simulation event mode). `time` is finite (checked by
    /// the layer); the model checks it is the clock's next tick. On `Err` the model is as
    /// before the call; the layer puts the instance in its error state.
    fn activate_clock(&mut self, clock: u32, time: f64, log: &dyn Log) -> Result<(), String> {
        let _ = (time, log);
        Err(format!("the model has no clock #{clock}"))
    }

    /// The time of the next tick of clock `clock` not yet run, once the model is
    /// initialized (`None` before, or for a model without that clock).
    fn next_clock_tick(&self, clock: u32) -> Option<f64> {
        let _ = clock;
        None
    }

    /// The current simulation time (for `fmi2GetRealStatus(fmi2LastSuccessfulTime)`).
    fn time(&self) -> f64;

    /// Serialize the complete instance state (design included) for `fmi2SerializeFMUstate`.
    /// The layer wraps it in an envelope with format version, GUID and checksum.
    fn serialize(&self, out: &mut Vec<u8>);
    /// Rebuild an instance from [`Model::serialize`] output; `self` is the receiving
    /// instance (same GUID). Must not modify `self` on error.
    fn deserialize(&self, bytes: &[u8]) -> Result<Self, String>;
}
