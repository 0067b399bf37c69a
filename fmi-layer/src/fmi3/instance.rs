//! One FMI 3.0 instance: what FMI 3.0 adds to the version-neutral [`Core`] (its
//! interfaces, clocks, the variable list with arrays and types, the state of its state
//! machine and the status codes).
//!
//! The C shims in [`super::abi`] turn raw arguments into slices and options (`None` = a
//! NULL pointer where data was required); the shared boundary ([`crate::shared::abi`])
//! checks the allowed-state mask and calls one method here. Nothing in this module is
//! `unsafe`, and it does not import the ABI module (the logger's C callback is behind
//! `crate::logger::Sink`).
//!
//! Value references are FMI 3.0 ones ([`super::variables`]); each maps to the model's
//! FMI 2.0-style value references of its elements, which is how the version-neutral
//! [`Model`] is called.

use std::ffi::CStr;
use std::path::PathBuf;

use crate::FmiState;
use crate::bytes::{Reader, put_f64, put_u8, put_u32};
use crate::description::Variability;
use crate::envelope::{self, LayerState};
use crate::logger::{
    Errors, LOG_ALL, LOG_STATUS_ERROR, LOG_STATUS_FATAL, LOG_STATUS_WARNING, Logger, Sink,
};
use crate::model::{Log, Model};
use crate::shared::instance::{Core, StepError, check_experiment};
use crate::shared::settable_mask;
use crate::shared::values::{self, Element, Rules};

use super::state::{Func3, State3, Status3};
use super::variables::{Causality3, Fmi3Description, Type3, Variable};

/// The standard log categories of an FMI 3.0 instance, `(name, description)`; the model's
/// own follow. `modelDescription.xml` must declare them all (`<LogCategories>`).
pub const STANDARD_LOG_CATEGORIES_3: [(&str, &str); 4] = [
    (LOG_STATUS_WARNING, "Warnings (fmi3Warning)"),
    (
        LOG_STATUS_ERROR,
        "Errors (fmi3Error): why a call was refused or failed",
    ),
    (LOG_STATUS_FATAL, "Fatal errors (fmi3Fatal)"),
    (LOG_ALL, "All messages of every category"),
];

/// `fmi3IntervalQualifier`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum IntervalQualifier {
    /// `fmi3IntervalNotYetKnown` (0).
    NotYetKnown = 0,
    /// `fmi3IntervalUnchanged` (1).
    Unchanged = 1,
    /// `fmi3IntervalChanged` (2).
    Changed = 2,
}

/// Which interface an instance was created for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    /// `fmi3InstantiateCoSimulation`.
    CoSimulation {
        /// `eventModeUsed`.
        event_mode_used: bool,
    },
    /// `fmi3InstantiateScheduledExecution`.
    ScheduledExecution,
}

impl Kind {
    fn code(self) -> u8 {
        match self {
            Kind::CoSimulation {
                event_mode_used: false,
            } => 0,
            Kind::CoSimulation {
                event_mode_used: true,
            } => 1,
            Kind::ScheduledExecution => 2,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Kind::CoSimulation {
                event_mode_used: false,
            } => "Co-Simulation (eventModeUsed = false)",
            Kind::CoSimulation {
                event_mode_used: true,
            } => "Co-Simulation (eventModeUsed = true)",
            Kind::ScheduledExecution => "Scheduled Execution",
        }
    }

    /// The states an instance of this kind can be in.
    fn reaches(self, s: State3) -> bool {
        match s {
            State3::EventMode => self.code() == 1,
            State3::StepMode => self.code() <= 1,
            State3::ClockActivationMode => self.code() == 2,
            _ => true,
        }
    }
}

/// Run-time state of one clock.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ClockRt {
    /// Set active by `fmi3SetClock` in this event mode, not yet run.
    active: bool,
    /// Already run in this event mode (a periodic clock ticks at most once per event mode).
    ticked: bool,
    /// The interval last reported by `fmi3GetIntervalDecimal` (bits), for its qualifier.
    reported: Option<u64>,
}

/// The layer's part of an instance state.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Layer3 {
    state: State3,
    start_time: f64,
    stop_time: Option<f64>,
    clocks: Vec<ClockRt>,
}

/// A copy of an instance state (`fmi3GetFMUState`).
#[derive(Clone)]
pub(crate) struct Snapshot<M> {
    model: M,
    layer: Layer3,
}

/// Arguments of `fmi3InstantiateCoSimulation` / `fmi3InstantiateScheduledExecution`,
/// converted from C.
pub(crate) struct InstantiateArgs<'a> {
    /// `instanceName`; `None` for NULL or not UTF-8.
    pub instance_name: Option<&'a str>,
    /// `instantiationToken`; `None` for NULL or not UTF-8.
    pub token: Option<&'a str>,
    /// `resourcePath` (NULL is `None`).
    pub resource_path: Option<&'a CStr>,
    /// `loggingOn`.
    pub logging_on: bool,
    /// The interface.
    pub kind: Kind,
    /// `nRequiredIntermediateVariables` (Co-Simulation).
    pub n_required_intermediate: usize,
}

/// Outputs of `fmi3UpdateDiscreteStates`.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct DiscreteUpdate {
    pub next_event_time_defined: bool,
    pub next_event_time: f64,
}

/// What the setters know about one FMI 3.0 variable.
#[derive(Debug, Clone)]
struct Slot3 {
    /// The states ([`State3::bit`]) in which it may be set ([`set_refusal`]).
    settable: u16,
    /// Its elements, row-major: the model's value references and keys.
    elements: Box<[Element]>,
}

/// One instance.
pub(crate) struct Instance<M: Model> {
    core: Core<M>,
    layer: Layer3,
    vars: Fmi3Description,
    /// Per variable (by value reference), what the setters need.
    slots: Vec<Slot3>,
    kind: Kind,
    /// Scratch space for the elements of one setter call, and their value references.
    scratch: Vec<Element>,
    scratch_vrs: Vec<u32>,
}

/// The setters' table of `vars`: settable states and element keys.
fn slots<M: Model>(model: &M, vars: &Fmi3Description) -> Vec<Slot3> {
    vars.variables
        .iter()
        .map(|v| Slot3 {
            settable: settable_mask(|s| set_refusal(v, s)),
            elements: v
                .elements
                .iter()
                .map(|&vr| match v.ty {
                    Type3::Float64 => Element {
                        vr,
                        key: model.real_key(vr),
                        whole_call: model.real_in_check_reals(vr),
                    },
                    _ => Element {
                        vr,
                        key: vr,
                        whole_call: false,
                    },
                })
                .collect(),
        })
        .collect()
}

fn fresh_layer<M: Model>(m: &M, clocks: usize) -> Layer3 {
    Layer3 {
        state: State3::Instantiated,
        start_time: m
            .description()
            .default_experiment
            .map_or(0.0, |d| d.start_time),
        stop_time: None,
        clocks: vec![ClockRt::default(); clocks],
    }
}

/// Why a variable cannot be set in `state` (`None`: it can). FMI 3.0 sections 2.3.2-2.3.4,
/// 4.2.1, 5.2.1: before initialization ends, parameters (`fixed`/`tunable`) and inputs;
/// afterwards (event, step and clock-activation mode) inputs and tunable parameters.
fn set_refusal(v: &Variable, state: State3) -> Option<&'static str> {
    use Causality3 as C;
    use Variability as V;
    if v.ty == Type3::Clock {
        return Some("is a clock; clocks are set with fmi3SetClock");
    }
    if v.variability == V::Constant {
        return Some("is a constant and can never be set");
    }
    let before_exit = matches!(state, State3::Instantiated | State3::InitializationMode);
    match v.causality {
        C::Parameter => match v.variability {
            V::Fixed if before_exit => None,
            V::Fixed => {
                Some("is a fixed parameter and can only be set before fmi3ExitInitializationMode")
            }
            V::Tunable => None,
            _ => Some("is a parameter with a variability other than fixed/tunable"),
        },
        C::Input => None,
        C::Output => Some("is an output and can never be set"),
        C::CalculatedParameter => Some("is a calculated parameter and can never be set"),
        C::Local => Some("is a local variable and can never be set"),
        C::Independent => Some("is the independent variable and can never be set"),
    }
}

impl<M: Model> Instance<M> {
    /// `fmi3Instantiate*`; `None` (NULL to the host) with the reason logged.
    pub(crate) fn instantiate(
        args: InstantiateArgs<'_>,
        sink: impl Sink + 'static,
    ) -> Option<Self> {
        let f = match args.kind {
            Kind::ScheduledExecution => "fmi3InstantiateScheduledExecution",
            Kind::CoSimulation { .. } => "fmi3InstantiateCoSimulation",
        };
        let shown = args.instance_name.unwrap_or("?");
        let mut log = Logger::new(sink, shown, args.logging_on, Errors::Filtered);
        let Some(name) = args.instance_name else {
            log.error(&format!("{f}: instanceName is NULL or not UTF-8"));
            return None;
        };
        if name.trim().is_empty() {
            log.error(&format!(
                "{f}: instanceName must be a non-empty string (FMI 3.0 section 2.3.1)"
            ));
            return None;
        }
        let Some(token) = args.token else {
            log.error(&format!("{f}: instantiationToken is NULL or not UTF-8"));
            return None;
        };
        if args.n_required_intermediate > 0 {
            log.error(&format!(
                "{f}: nRequiredIntermediateVariables = {}, but no variable of {} supports intermediate update",
                args.n_required_intermediate,
                M::MODEL_IDENTIFIER
            ));
            return None;
        }
        // FMI 3.0: a file path of the resources folder. A path that is given must be
        // usable (never silently replaced by "no resources").
        let resources = match args.resource_path {
            None => {
                log.warning(&format!(
                    "{f}: no resourcePath given; the model gets no resources folder"
                ));
                None
            }
            Some(p) => match p.to_str() {
                Ok(s) if !s.is_empty() && PathBuf::from(s).is_dir() => Some(PathBuf::from(s)),
                Ok(s) => {
                    log.error(&format!("{f}: resourcePath '{s}' is not a directory"));
                    return None;
                }
                Err(_) => {
                    log.error(&format!("{f}: resourcePath is not UTF-8"));
                    return None;
                }
            },
        };
        let model = match M::instantiate(resources.as_deref(), &log) {
            Ok(m) => m,
            Err(e) => {
                log.error(&format!(
                    "{f}: {} could not be instantiated: {e}",
                    M::MODEL_IDENTIFIER
                ));
                return None;
            }
        };
        let vars = match Fmi3Description::derive(model.description(), M::CLOCKS) {
            Ok(v) => v,
            Err(e) => {
                log.error(&format!(
                    "{f}: the variable table of {} has no FMI 3.0 form: {e}",
                    M::MODEL_IDENTIFIER
                ));
                return None;
            }
        };
        if vars.instantiation_token != token {
            log.error(&format!(
                "{f}: instantiationToken mismatch: the host passed {token} but this binary of {} has {}",
                M::MODEL_IDENTIFIER,
                vars.instantiation_token
            ));
            return None;
        }
        let has_clocks = !M::CLOCKS.is_empty();
        match args.kind {
            Kind::ScheduledExecution if !has_clocks => {
                log.error(&format!(
                    "{f}: {} has no clocks and so no Scheduled Execution interface",
                    M::MODEL_IDENTIFIER
                ));
                return None;
            }
            Kind::CoSimulation {
                event_mode_used: true,
            } if !has_clocks => {
                log.error(&format!(
                    "{f}: eventModeUsed = true, but {} declares hasEventMode = false",
                    M::MODEL_IDENTIFIER
                ));
                return None;
            }
            Kind::CoSimulation {
                event_mode_used: false,
            } if has_clocks => log.warning(&format!(
                "{f}: eventModeUsed = false although the FMU has clocks (FMI 3.0 asks for true); \
                 fmi3DoStep runs every clock tick itself, as the FMI 2.0 FMU does"
            )),
            _ => {}
        }
        for (cat, _) in &model.description().log_categories {
            log.add_category(cat, args.logging_on);
        }
        let layer = fresh_layer(&model, M::CLOCKS.len());
        let slots = slots(&model, &vars);
        Some(Instance {
            core: Core::new(model, log),
            layer,
            vars,
            slots,
            kind: args.kind,
            scratch: Vec::new(),
            scratch_vrs: Vec::new(),
        })
    }

    /// Every state change goes through here: the clock flags of event mode (set active,
    /// ticked) are cleared when the instance is in any other state, so that a state never
    /// carries them (and its serialization stays decodable).
    fn set_state(&mut self, s: State3) {
        if s != State3::EventMode {
            for c in &mut self.layer.clocks {
                c.active = false;
                c.ticked = false;
            }
        }
        self.layer.state = s;
    }

    /// Log an error of `func` and return `fmi3Error`.
    #[cold]
    pub(crate) fn fail(&self, func: Func3, message: &str) -> Status3 {
        self.core.log_error(&func, message);
        Status3::Error
    }

    #[cold]
    fn wrong_state(&self, func: Func3) -> Status3 {
        if let Some(why) = func.unsupported() {
            return self.fail(func, why);
        }
        self.fail(
            func,
            &format!(
                "illegal call sequence: called in state {} of a {} instance; allowed in: {}",
                self.layer.state,
                self.kind.name(),
                func.allowed_states()
            ),
        )
    }

    #[cold]
    pub(crate) fn null(&self, func: Func3, what: &str) -> Status3 {
        self.fail(func, &format!("{what} is NULL"))
    }

    #[cold]
    fn unknown_vr(&self, func: Func3, vr: u32) -> Status3 {
        self.fail(
            func,
            &format!(
                "unknown value reference {vr} (this FMU has value references 0..{})",
                self.vars.variables.len()
            ),
        )
    }

    // ---------------------------------------------------------------- lifecycle

    /// `fmi3SetDebugLogging`; `categories` is `None` for a NULL array (allowed with n = 0).
    pub(crate) fn set_debug_logging(
        &mut self,
        on: bool,
        n: usize,
        categories: Option<&[Option<&str>]>,
    ) -> Status3 {
        match self.core.set_debug_logging(on, n, categories) {
            Ok(()) => Status3::Ok,
            Err(e) => self.fail(Func3::SetDebugLogging, &e),
        }
    }

    /// `fmi3EnterInitializationMode` (the tolerance is not used: the models step exactly).
    pub(crate) fn enter_initialization_mode(
        &mut self,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Status3 {
        let f = Func3::EnterInitializationMode;
        if let Err(e) = check_experiment(start_time, stop_time) {
            return self.fail(f, &e);
        }
        match self.core.enter_initialization(start_time, stop_time) {
            Ok(()) => {
                self.layer.start_time = start_time;
                self.layer.stop_time = stop_time;
                self.set_state(State3::InitializationMode);
                Status3::Ok
            }
            Err(e) => self.fail(f, &e),
        }
    }

    /// `fmi3ExitInitializationMode`: to event mode (Co-Simulation with events), step mode
    /// (Co-Simulation) or clock-activation mode (Scheduled Execution).
    pub(crate) fn exit_initialization_mode(&mut self) -> Status3 {
        match self.core.exit_initialization() {
            Ok(()) => {
                self.set_state(match self.kind {
                    Kind::CoSimulation {
                        event_mode_used: true,
                    } => State3::EventMode,
                    Kind::CoSimulation { .. } => State3::StepMode,
                    Kind::ScheduledExecution => State3::ClockActivationMode,
                });
                for c in &mut self.layer.clocks {
                    c.active = false;
                    c.ticked = false;
                }
                Status3::Ok
            }
            Err(e) => self.fail(Func3::ExitInitializationMode, &e),
        }
    }

    /// `fmi3EnterEventMode` (Co-Simulation with `eventModeUsed = true`, from step mode).
    pub(crate) fn enter_event_mode(&mut self) -> Status3 {
        if self.kind
            != (Kind::CoSimulation {
                event_mode_used: true,
            })
        {
            return self.fail(
                Func3::EnterEventMode,
                "the instance was created with eventModeUsed = false",
            );
        }
        for c in &mut self.layer.clocks {
            c.active = false;
            c.ticked = false;
        }
        self.set_state(State3::EventMode);
        Status3::Ok
    }

    /// `fmi3EnterStepMode` (from event mode).
    pub(crate) fn enter_step_mode(&mut self) -> Status3 {
        if self.layer.clocks.iter().any(|c| c.active) {
            return self.fail(
                Func3::EnterStepMode,
                "a clock set active by fmi3SetClock has not been handled: call fmi3UpdateDiscreteStates first",
            );
        }
        self.set_state(State3::StepMode);
        Status3::Ok
    }

    /// `fmi3Terminate`.
    pub(crate) fn terminate(&mut self) -> Status3 {
        self.set_state(State3::Terminated);
        Status3::Ok
    }

    /// `fmi3Reset`: as freshly instantiated.
    pub(crate) fn reset(&mut self) -> Status3 {
        self.core.reset();
        self.layer = fresh_layer(&self.core.fresh, M::CLOCKS.len());
        Status3::Ok
    }

    // ---------------------------------------------------------------- variable access

    /// The variables behind `vr`, type-checked, and the number of values they address.
    fn resolve(&self, func: Func3, ty: Type3, vr: &[u32]) -> Result<usize, Status3> {
        let mut total = 0usize;
        for &r in vr {
            let Some(v) = self.vars.get(r) else {
                return Err(self.unknown_vr(func, r));
            };
            if v.ty != ty {
                return Err(self.fail(
                    func,
                    &format!(
                        "variable '{}' (vr {r}) is of type {}, not {}",
                        v.name,
                        v.ty.as_str(),
                        ty.as_str()
                    ),
                ));
            }
            total += v.len();
        }
        Ok(total)
    }

    /// Common argument checks of the getters and setters: NULL arrays and
    /// `nValues` = the number of elements the value references address.
    fn counted<'v>(
        &self,
        func: Func3,
        ty: Type3,
        vr: Option<&'v [u32]>,
        nvr: usize,
        n_values: usize,
        values_present: bool,
    ) -> Result<&'v [u32], Status3> {
        let Some(vr) = vr else {
            return Err(self.null(
                func,
                &format!("valueReferences[] (nValueReferences = {nvr})"),
            ));
        };
        if !values_present {
            return Err(self.null(func, &format!("values[] (nValues = {n_values})")));
        }
        let total = self.resolve(func, ty, vr)?;
        if total != n_values {
            return Err(self.fail(
                func,
                &format!(
                    "nValues = {n_values}, but the {nvr} value references address {total} values"
                ),
            ));
        }
        Ok(vr)
    }

    /// A getter for a type no variable of this FMU has (Float32, Int8, ..., Binary): with
    /// no value references it succeeds; otherwise the first one is refused (unknown, or of
    /// another type).
    pub(crate) fn absent_type(
        &self,
        func: Func3,
        ty_name: &str,
        vr: Option<&[u32]>,
        nvr: usize,
        n_values: usize,
    ) -> Status3 {
        let Some(vr) = vr else {
            return self.null(
                func,
                &format!("valueReferences[] (nValueReferences = {nvr})"),
            );
        };
        match vr.first() {
            None if n_values == 0 => Status3::Ok,
            None => self.fail(
                func,
                &format!("nValues = {n_values}, but no value reference was given"),
            ),
            Some(&r) => match self.vars.get(r) {
                None => self.unknown_vr(func, r),
                Some(v) => self.fail(
                    func,
                    &format!(
                        "variable '{}' (vr {r}) is of type {}, not {ty_name} (this FMU has no {ty_name} variables)",
                        v.name,
                        v.ty.as_str()
                    ),
                ),
            },
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn get_values<T>(
        &self,
        func: Func3,
        ty: Type3,
        vr: Option<&[u32]>,
        nvr: usize,
        out: Option<&mut [T]>,
        n_values: usize,
        read: impl Fn(&M, u32) -> T,
        time: impl Fn(f64) -> T,
    ) -> Status3 {
        let present = out.is_some();
        let vr = match self.counted(func, ty, vr, nvr, n_values, present) {
            Ok(v) => v,
            Err(s) => return s,
        };
        let Some(out) = out else {
            return Status3::Error;
        };
        let mut k = 0;
        for &r in vr {
            let v = &self.vars.variables[r as usize];
            if v.causality == Causality3::Independent {
                out[k] = time(self.core.model.time());
                k += 1;
            }
            for &e in &v.elements {
                out[k] = read(&self.core.model, e);
                k += 1;
            }
        }
        Status3::Ok
    }

    /// `fmi3GetFloat64`.
    #[inline]
    pub(crate) fn get_float64(
        &self,
        vr: Option<&[u32]>,
        nvr: usize,
        out: Option<&mut [f64]>,
        n: usize,
    ) -> Status3 {
        self.get_values(
            Func3::GetFloat64,
            Type3::Float64,
            vr,
            nvr,
            out,
            n,
            M::get_real,
            |t| t,
        )
    }

    /// `fmi3GetInt32`.
    pub(crate) fn get_int32(
        &self,
        vr: Option<&[u32]>,
        nvr: usize,
        out: Option<&mut [i32]>,
        n: usize,
    ) -> Status3 {
        self.get_values(
            Func3::GetInt32,
            Type3::Int32,
            vr,
            nvr,
            out,
            n,
            M::get_integer,
            |_| 0,
        )
    }

    /// `fmi3GetBoolean` (`fmi3Boolean` is a C `bool`: written as 0 or 1).
    pub(crate) fn get_boolean(
        &self,
        vr: Option<&[u32]>,
        nvr: usize,
        out: Option<&mut [u8]>,
        n: usize,
    ) -> Status3 {
        self.get_values(
            Func3::GetBoolean,
            Type3::Boolean,
            vr,
            nvr,
            out,
            n,
            |m, r| u8::from(m.get_boolean(r)),
            |_| 0,
        )
    }

    /// `fmi3GetString`: the strings stay valid until the next `fmi3GetString` call.
    pub(crate) fn get_string(
        &mut self,
        vr: Option<&[u32]>,
        nvr: usize,
        out: Option<&mut [*const std::ffi::c_char]>,
        n: usize,
    ) -> Status3 {
        let f = Func3::GetString;
        let vr = match self.counted(f, Type3::String, vr, nvr, n, out.is_some()) {
            Ok(v) => v,
            Err(s) => return s,
        };
        let Some(out) = out else {
            return Status3::Error;
        };
        let vars = &self.vars.variables;
        let elements = vr.iter().flat_map(|&r| vars[r as usize].elements.iter());
        self.core.hand_out_strings(elements.copied(), out);
        Status3::Ok
    }

    /// The two-phase setter ([`Rules::set`]) after the value references are resolved
    /// (known, of this type, `nValues` their number of values, settable now): every
    /// element is checked (finite for Float64, the model's per-value check, then the
    /// model's whole-call check) before any is applied, so a refused call leaves the
    /// instance untouched.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn set_values<T: Copy + std::fmt::Debug, L, C, B, A>(
        &mut self,
        func: Func3,
        ty: Type3,
        vr: Option<&[u32]>,
        nvr: usize,
        values: Option<&[T]>,
        n_values: usize,
        rules: Rules<L, C, B, A>,
    ) -> Status3
    where
        L: Fn(T) -> Option<&'static str>,
        C: Fn(&M, u32, u32, T) -> Result<(), String>,
        B: Fn(&M, &[u32], &[T]) -> Result<(), String>,
        A: Fn(&mut M, u32, u32, T),
    {
        let vr = match self.counted(func, ty, vr, nvr, n_values, values.is_some()) {
            Ok(v) => v,
            Err(s) => return s,
        };
        let Some(values) = values else {
            return Status3::Error;
        };
        let state = self.layer.state;
        let mut elements = std::mem::take(&mut self.scratch);
        let mut vrs = std::mem::take(&mut self.scratch_vrs);
        elements.clear();
        vrs.clear();
        let mut refusal = None;
        for &r in vr {
            let slot = &self.slots[r as usize];
            if slot.settable & state.bit() == 0 {
                let v = &self.vars.variables[r as usize];
                let why = set_refusal(v, state).unwrap_or("cannot be set in this state");
                refusal = Some(values::not_settable(&v.name, r, why, &state));
                break;
            }
            elements.extend_from_slice(&slot.elements);
            vrs.extend(slot.elements.iter().map(|e| e.vr));
        }
        let vars = &self.vars;
        let what = |_: &M, k: usize| element_name(vars, vr, k);
        if refusal.is_none()
            && let Err(e) = rules.set(&mut self.core.model, &elements, &vrs, values, what)
        {
            refusal = Some(e);
        }
        self.scratch = elements;
        self.scratch_vrs = vrs;
        match refusal {
            Some(why) => self.fail(func, &why),
            None => Status3::Ok,
        }
    }

    /// `fmi3SetFloat64`: non-finite values are refused.
    #[inline]
    pub(crate) fn set_float64(
        &mut self,
        vr: Option<&[u32]>,
        nvr: usize,
        values: Option<&[f64]>,
        n: usize,
    ) -> Status3 {
        let rules = Rules {
            layer: |v: f64| (!v.is_finite()).then_some("not finite"),
            model: M::check_real_at,
            batch: M::check_reals,
            apply: M::set_real_at,
        };
        self.set_values(Func3::SetFloat64, Type3::Float64, vr, nvr, values, n, rules)
    }

    /// `fmi3SetInt32`.
    pub(crate) fn set_int32(
        &mut self,
        vr: Option<&[u32]>,
        nvr: usize,
        values: Option<&[i32]>,
        n: usize,
    ) -> Status3 {
        let rules = Rules {
            layer: |_| None,
            model: |m: &M, _, r, v| m.check_integer(r, v),
            batch: |_: &M, _: &[u32], _: &[i32]| Ok(()),
            apply: |m: &mut M, _, r, v| m.set_integer(r, v),
        };
        self.set_values(Func3::SetInt32, Type3::Int32, vr, nvr, values, n, rules)
    }

    /// `fmi3SetBoolean` (any non-zero byte is true).
    pub(crate) fn set_boolean(
        &mut self,
        vr: Option<&[u32]>,
        nvr: usize,
        values: Option<&[u8]>,
        n: usize,
    ) -> Status3 {
        let rules = Rules {
            layer: |_| None,
            model: |m: &M, _, r, v: u8| m.check_boolean(r, v != 0),
            batch: |_: &M, _: &[u32], _: &[u8]| Ok(()),
            apply: |m: &mut M, _, r, v: u8| m.set_boolean(r, v != 0),
        };
        self.set_values(Func3::SetBoolean, Type3::Boolean, vr, nvr, values, n, rules)
    }

    /// `fmi3SetString`: an element `None` is a NULL or non-UTF-8 string (refused).
    pub(crate) fn set_string(
        &mut self,
        vr: Option<&[u32]>,
        nvr: usize,
        values: Option<&[Option<&CStr>]>,
        n: usize,
    ) -> Status3 {
        let f = Func3::SetString;
        let Some(values) = values else {
            return self.null(f, &format!("values[] (nValues = {n})"));
        };
        let strs = match values::utf8(values, "values") {
            Ok(s) => s,
            Err(e) => return self.fail(f, &e),
        };
        let rules = Rules {
            layer: |_| None,
            model: |m: &M, _, r, v: &str| m.check_string(r, v),
            batch: |_: &M, _: &[u32], _: &[&str]| Ok(()),
            apply: |m: &mut M, _, r, v: &str| m.set_string(r, v),
        };
        self.set_values(f, Type3::String, vr, nvr, Some(&strs), n, rules)
    }

    // ---------------------------------------------------------------- clocks

    /// The clock ids behind `vr` (all must be clocks).
    fn clock_ids(&self, func: Func3, vr: &[u32]) -> Result<Vec<usize>, Status3> {
        vr.iter()
            .map(|&r| match self.vars.get(r) {
                None => Err(self.unknown_vr(func, r)),
                Some(v) => match &v.clock {
                    Some(c) => Ok(c.clock_id as usize),
                    None => Err(self.fail(
                        func,
                        &format!(
                            "variable '{}' (vr {r}) is of type {}, not a Clock",
                            v.name,
                            v.ty.as_str()
                        ),
                    )),
                },
            })
            .collect()
    }

    fn clock_name(&self, id: usize) -> &str {
        self.vars
            .clock_vr(id as u32)
            .and_then(|vr| self.vars.get(vr))
            .map_or("?", |v| v.name.as_str())
    }

    /// `fmi3SetClock` in event mode (Co-Simulation with `eventModeUsed = true`): an input
    /// clock set active ticks at the next `fmi3UpdateDiscreteStates`. `canBeDeactivated =
    /// false`: an active clock cannot be set inactive (inactive on an inactive one is a
    /// no-op); a periodic clock ticks at most once per event mode.
    pub(crate) fn set_clock(
        &mut self,
        vr: Option<&[u32]>,
        nvr: usize,
        values: Option<&[u8]>,
    ) -> Status3 {
        let f = Func3::SetClock;
        let Some(vr) = vr else {
            return self.null(f, &format!("valueReferences[] (nValueReferences = {nvr})"));
        };
        let Some(values) = values else {
            return self.null(f, &format!("values[] (nValueReferences = {nvr})"));
        };
        let ids = match self.clock_ids(f, vr) {
            Ok(i) => i,
            Err(s) => return s,
        };
        for (&id, &on) in ids.iter().zip(values) {
            let c = self.layer.clocks[id];
            if on != 0 && c.ticked {
                return self.fail(
                    f,
                    &format!(
                        "clock '{}' already ticked in this event mode (a periodic clock ticks at most once per event mode); nothing was set",
                        self.clock_name(id)
                    ),
                );
            }
            if on == 0 && c.active {
                return self.fail(
                    f,
                    &format!(
                        "clock '{}' cannot be deactivated (canBeDeactivated = false); nothing was set",
                        self.clock_name(id)
                    ),
                );
            }
        }
        for (&id, &on) in ids.iter().zip(values) {
            if on != 0 {
                self.layer.clocks[id].active = true;
            }
        }
        Status3::Ok
    }

    /// `fmi3GetClock` in event mode: whether each input clock is set active.
    pub(crate) fn get_clock(
        &self,
        vr: Option<&[u32]>,
        nvr: usize,
        out: Option<&mut [u8]>,
    ) -> Status3 {
        let f = Func3::GetClock;
        let Some(vr) = vr else {
            return self.null(f, &format!("valueReferences[] (nValueReferences = {nvr})"));
        };
        let Some(out) = out else {
            return self.null(f, &format!("values[] (nValueReferences = {nvr})"));
        };
        let ids = match self.clock_ids(f, vr) {
            Ok(i) => i,
            Err(s) => return s,
        };
        for (o, id) in out.iter_mut().zip(ids) {
            *o = u8::from(self.layer.clocks[id].active);
        }
        Status3::Ok
    }

    /// The interval of clock `id`: the value of its interval parameter.
    fn interval(&self, id: usize) -> f64 {
        let vr = self
            .vars
            .clock_vr(id as u32)
            .expect("clock id from clock_ids");
        let c = self.vars.variables[vr as usize]
            .clock
            .as_ref()
            .expect("a clock");
        let p = &self.vars.variables[c.interval_parameter];
        self.core.model.get_real(p.elements[0])
    }

    /// `fmi3GetIntervalDecimal`: the interval (the value of the clock's interval parameter);
    /// qualifier `fmi3IntervalChanged` the first time and whenever it differs from the one
    /// last reported, else `fmi3IntervalUnchanged`.
    pub(crate) fn get_interval_decimal(
        &mut self,
        vr: Option<&[u32]>,
        nvr: usize,
        intervals: Option<&mut [f64]>,
        qualifiers: Option<&mut [i32]>,
    ) -> Status3 {
        let f = Func3::GetIntervalDecimal;
        let Some(vr) = vr else {
            return self.null(f, &format!("valueReferences[] (nValueReferences = {nvr})"));
        };
        let (Some(intervals), Some(qualifiers)) = (intervals, qualifiers) else {
            return self.null(
                f,
                &format!("intervals[] or qualifiers[] (nValueReferences = {nvr})"),
            );
        };
        let ids = match self.clock_ids(f, vr) {
            Ok(i) => i,
            Err(s) => return s,
        };
        for (k, &id) in ids.iter().enumerate() {
            let t = self.interval(id);
            let bits = t.to_bits();
            qualifiers[k] = if self.layer.clocks[id].reported == Some(bits) {
                IntervalQualifier::Unchanged
            } else {
                IntervalQualifier::Changed
            } as i32;
            self.layer.clocks[id].reported = Some(bits);
            intervals[k] = t;
        }
        Status3::Ok
    }

    /// `fmi3GetShiftDecimal`: every clock's first tick is at the start time (shift 0).
    pub(crate) fn get_shift_decimal(
        &self,
        vr: Option<&[u32]>,
        nvr: usize,
        shifts: Option<&mut [f64]>,
    ) -> Status3 {
        let f = Func3::GetShiftDecimal;
        let Some(vr) = vr else {
            return self.null(f, &format!("valueReferences[] (nValueReferences = {nvr})"));
        };
        let Some(shifts) = shifts else {
            return self.null(f, &format!("shifts[] (nValueReferences = {nvr})"));
        };
        let ids = match self.clock_ids(f, vr) {
            Ok(i) => i,
            Err(s) => return s,
        };
        for (o, _) in shifts.iter_mut().zip(ids) {
            *o = 0.0;
        }
        Status3::Ok
    }

    /// `fmi3SetIntervalDecimal` / `fmi3SetShiftDecimal` (`shift = true`): the clocks declare
    /// no `intervalDecimal`, so the interval is the model's (its interval parameter) and the
    /// shift 0; a call that confirms those values is accepted, any other refused.
    pub(crate) fn set_interval_or_shift(
        &self,
        shift: bool,
        vr: Option<&[u32]>,
        nvr: usize,
        values: Option<&[f64]>,
    ) -> Status3 {
        let f = if shift {
            Func3::SetShiftDecimal
        } else {
            Func3::SetIntervalDecimal
        };
        let Some(vr) = vr else {
            return self.null(f, &format!("valueReferences[] (nValueReferences = {nvr})"));
        };
        let Some(values) = values else {
            return self.null(f, &format!("values[] (nValueReferences = {nvr})"));
        };
        let ids = match self.clock_ids(f, vr) {
            Ok(i) => i,
            Err(s) => return s,
        };
        for (&id, &v) in ids.iter().zip(values) {
            let name = self.clock_name(id);
            if shift && v != 0.0 {
                return self.fail(
                    f,
                    &format!("the shift of clock '{name}' is 0 (its first tick is at startTime); {v} refused"),
                );
            }
            if !shift {
                let t = self.interval(id);
                if v != t {
                    let c = self.vars.variables
                        [self.vars.clock_vr(id as u32).unwrap_or(0) as usize]
                        .clock
                        .as_ref()
                        .map(|c| self.vars.variables[c.interval_parameter].name.clone())
                        .unwrap_or_default();
                    return self.fail(
                        f,
                        &format!(
                            "the interval of clock '{name}' is the parameter {c} = {t} (intervalVariability = fixed, no intervalDecimal); set {c} to change it; {v} refused"
                        ),
                    );
                }
            }
        }
        Status3::Ok
    }

    /// The `Fraction` variants of the interval and shift functions.
    pub(crate) fn fraction(&self, func: Func3) -> Status3 {
        self.fail(
            func,
            "the clocks declare supportsFraction = false; use the Decimal variant",
        )
    }

    // ---------------------------------------------------------------- stepping

    #[cold]
    fn model_failed(&mut self, func: Func3, e: &str) -> Status3 {
        self.set_state(State3::Error);
        self.fail(func, &format!("{e}; the instance is now in state Error"))
    }

    /// `fmi3UpdateDiscreteStates` (Co-Simulation event mode): every clock set active ticks
    /// once, at the current time.
    pub(crate) fn update_discrete_states(&mut self) -> Result<DiscreteUpdate, Status3> {
        let f = Func3::UpdateDiscreteStates;
        let t = self.core.model.time();
        for id in 0..self.layer.clocks.len() {
            if !self.layer.clocks[id].active {
                continue;
            }
            let core = &mut self.core;
            if let Err(e) = core.model.activate_clock(id as u32, t, &core.log) {
                let name = self.clock_name(id).to_string();
                return Err(
                    self.model_failed(f, &format!("tick of clock '{name}' at t = {t} failed: {e}"))
                );
            }
            let c = &mut self.layer.clocks[id];
            c.active = false;
            c.ticked = true;
        }
        let next = (0..self.layer.clocks.len() as u32)
            .filter_map(|id| self.core.model.next_clock_tick(id))
            .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.min(t))));
        Ok(DiscreteUpdate {
            next_event_time_defined: next.is_some(),
            next_event_time: next.unwrap_or(0.0),
        })
    }

    /// `fmi3DoStep` over `[t, t + h)`, the same timing as the FMI 2.0 layer (the model's
    /// `do_step`); returns `lastSuccessfulTime`. The FMU never requests event handling,
    /// never returns early and never asks to terminate.
    #[inline]
    pub(crate) fn do_step(&mut self, t: f64, h: f64) -> (Status3, f64) {
        let s = match self.core.step(t, h) {
            Ok(()) => Status3::Ok,
            Err(StepError::Refused(why)) => self.fail(Func3::DoStep, &why),
            Err(StepError::Failed(why)) => self.model_failed(Func3::DoStep, &why),
        };
        (s, self.core.model.time())
    }

    /// `fmi3ActivateModelPartition` (Scheduled Execution): one tick of the clock.
    pub(crate) fn activate_model_partition(&mut self, clock_vr: u32, time: f64) -> Status3 {
        let f = Func3::ActivateModelPartition;
        let id = match self.clock_ids(f, &[clock_vr]) {
            Ok(ids) => ids[0],
            Err(s) => return s,
        };
        if !time.is_finite() {
            return self.fail(f, &format!("activationTime = {time} is not finite"));
        }
        let core = &mut self.core;
        match core.model.activate_clock(id as u32, time, &core.log) {
            Ok(()) => Status3::Ok,
            Err(e) => {
                let name = self.clock_name(id).to_string();
                self.model_failed(
                    f,
                    &format!("activation of clock '{name}' at t = {time} failed: {e}"),
                )
            }
        }
    }
}

/// First bytes of the FMI 3.0 layer fields inside the envelope's payload.
pub const LAYER3_MAGIC: [u8; 4] = *b"FMI3";

/// The FMI 2.0-level state stored in the shared envelope's state field.
fn coarse(s: State3) -> FmiState {
    match s {
        State3::Instantiated => FmiState::Instantiated,
        State3::InitializationMode => FmiState::InitializationMode,
        State3::EventMode | State3::StepMode | State3::ClockActivationMode => {
            FmiState::StepComplete
        }
        State3::Terminated => FmiState::Terminated,
        State3::Error | State3::Fatal => FmiState::Error,
    }
}

/// How a refusal names value `k` of a setter call of the FMI 3.0 value references `vr`:
/// the variable, or the element of an array.
#[cold]
fn element_name(vars: &Fmi3Description, vr: &[u32], k: usize) -> String {
    let mut first = 0;
    for &r in vr {
        let v = &vars.variables[r as usize];
        if k < first + v.len() {
            return if v.is_array() {
                format!("element {} of '{}' (vr {r})", k - first + 1, v.name)
            } else {
                format!("variable '{}' (vr {r})", v.name)
            };
        }
        first += v.len();
    }
    format!("value #{k}")
}

impl<M: Model> Instance<M> {
    /// The serialized form of a state (`model`, `layer`) in `out`: the shared envelope
    /// ([`crate::envelope`]) with the instantiation token in its GUID field, the FMI
    /// 2.0-level state there, and a payload of the FMI 3.0 layer fields ([`LAYER3_MAGIC`],
    /// state, interface, clocks) followed by the model's own serialization.
    fn encode(&self, model: &M, l: &Layer3, out: &mut Vec<u8>) {
        let layer = LayerState {
            state: coarse(l.state),
            start_time: l.start_time,
            stop_time: l.stop_time,
        };
        envelope::encode_into(out, &self.vars.instantiation_token, &layer, |payload| {
            payload.extend_from_slice(&LAYER3_MAGIC);
            put_u8(payload, l.state.code());
            put_u8(payload, self.kind.code());
            put_u32(payload, l.clocks.len() as u32);
            for c in &l.clocks {
                put_u8(payload, u8::from(c.active));
                put_u8(payload, u8::from(c.ticked));
                put_u8(payload, u8::from(c.reported.is_some()));
                put_f64(payload, f64::from_bits(c.reported.unwrap_or(0)));
            }
            model.serialize(payload);
        });
    }
}

impl<M: Model> crate::shared::abi::Abi for Instance<M> {
    type Model = M;
    type Func = Func3;
    type Status = Status3;
    type Snapshot = Snapshot<M>;
    const SALTS: (u64, u64) = (0x3f31_a9ce, 0x3f57_e000);
    const FMU_STATE: &'static str = "FMUState";
    const SIZE_FUNCTION: &'static str = "fmi3SerializedFMUStateSize";
    const OK: Status3 = Status3::Ok;
    const ERROR: Status3 = Status3::Error;
    const FATAL: Status3 = Status3::Fatal;

    #[inline]
    fn code(status: Status3) -> std::ffi::c_int {
        status as std::ffi::c_int
    }

    fn id(&self) -> u64 {
        self.core.id
    }

    /// The allowed-state check every shim runs first (and the refusal of functions the
    /// FMU never serves).
    #[inline]
    fn check(&self, func: Func3) -> Result<(), Status3> {
        if func.allowed_in(self.layer.state) {
            Ok(())
        } else {
            Err(self.wrong_state(func))
        }
    }

    #[cold]
    fn on_panic(&mut self, func: Func3, what: &str) {
        self.set_state(State3::Fatal);
        self.core.log_panic(&func, what);
    }

    fn fail(&self, func: Func3, message: &str) -> Status3 {
        Instance::fail(self, func, message)
    }

    /// `fmi3GetFMUState`: a copy of the model and the layer state.
    fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            model: self.core.model.clone(),
            layer: self.layer.clone(),
        }
    }

    /// `fmi3SetFMUState`.
    fn restore(&mut self, s: &Snapshot<M>) {
        self.core.model = s.model.clone();
        self.layer = s.layer.clone();
    }

    fn encode_snapshot(&self, s: &Snapshot<M>, out: &mut Vec<u8>) {
        self.encode(&s.model, &s.layer, out);
    }

    fn serialize_current(&self, out: &mut Vec<u8>) {
        self.encode(&self.core.model, &self.layer, out);
    }

    /// Parse a serialized state; nothing is modified.
    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot<M>, String> {
        let (outer, payload) = envelope::decode(bytes, &self.vars.instantiation_token)?;
        let mut r = Reader::new(payload);
        if r.take(4, "FMI 3.0 layer magic")? != LAYER3_MAGIC {
            return Err("corrupted FMU state: no FMI 3.0 layer fields".to_string());
        }
        let code = r.u8("FMI 3.0 state")?;
        let state = State3::from_code(code)
            .ok_or_else(|| format!("corrupted FMU state: invalid FMI 3.0 state code {code}"))?;
        if coarse(state) != outer.state {
            return Err(format!(
                "corrupted FMU state: FMI 3.0 state {state} does not match the envelope's {}",
                outer.state.name()
            ));
        }
        let kind = r.u8("interface")?;
        if kind != self.kind.code() {
            return Err(format!(
                "the FMU state was taken from an instance of another interface (code {kind}); this instance is {}",
                self.kind.name()
            ));
        }
        if !self.kind.reaches(state) {
            return Err(format!(
                "corrupted FMU state: state {state} is not reachable by a {} instance",
                self.kind.name()
            ));
        }
        let n = r.u32("clock count")? as usize;
        if n != M::CLOCKS.len() {
            return Err(format!(
                "corrupted FMU state: {n} clocks, the model has {}",
                M::CLOCKS.len()
            ));
        }
        let mut clocks = Vec::with_capacity(n);
        for _ in 0..n {
            let active = r.bool("clock active")?;
            let ticked = r.bool("clock ticked")?;
            let reported = r.bool("clock interval reported")?;
            let bits = r.f64("clock interval")?.to_bits();
            if !reported && bits != 0 {
                return Err(
                    "corrupted FMU state: a clock interval stored but marked unreported"
                        .to_string(),
                );
            }
            if (active || ticked) && state != State3::EventMode {
                return Err(format!(
                    "corrupted FMU state: a clock marked active or ticked in state {state}"
                ));
            }
            clocks.push(ClockRt {
                active,
                ticked,
                reported: reported.then_some(bits),
            });
        }
        let rest = &payload[r.position()..];
        let model = self
            .core
            .model
            .deserialize(rest)
            .map_err(|e| format!("the model refused the FMU state payload: {e}"))?;
        Ok(Snapshot {
            model,
            layer: Layer3 {
                state,
                start_time: outer.start_time,
                stop_time: outer.stop_time,
                clocks,
            },
        })
    }
}
