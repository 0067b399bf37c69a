//! One FMI 2.0 instance: what FMI 2.0 adds to the version-neutral [`Core`] (the
//! value-reference table per base type, `fmi2Instantiate`'s arguments, the state of its
//! state machine and the status codes).
//!
//! The C shims in [`super::abi`] turn raw arguments into slices and options
//! (`None` = a NULL pointer where data was required); the shared boundary
//! ([`crate::shared::abi`]) checks the allowed-state mask and calls one method here.
//! Nothing in this module is `unsafe`.

use std::collections::HashMap;
use std::ffi::{CStr, c_char};
use std::path::Path;

use super::state::{FmiState, Func, Status};
use crate::description::{BaseType, Causality, ModelDescription, Variability};
use crate::envelope;
use crate::logger::{Errors, Logger, Sink};
use crate::model::{Log, Model};
use crate::shared::instance::{Core, StepError, check_experiment};
use crate::shared::settable_mask;
use crate::shared::values::{self, Element, Rules};

/// The layer's part of an FMI 2 instance state (in the serialized envelope too).
type LayerState = envelope::LayerState<FmiState>;
use crate::uri::resource_location_to_path;

/// `fmi2StatusKind` values.
pub(crate) mod status_kind {
    pub const DO_STEP_STATUS: i32 = 0;
    pub const PENDING_STATUS: i32 = 1;
    pub const LAST_SUCCESSFUL_TIME: i32 = 2;
    pub const TERMINATED: i32 = 3;
}

/// What the layer knows about one value reference.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slot {
    /// Index into `ModelDescription::variables`.
    var: u32,
    causality: Causality,
    variability: Variability,
    /// The states ([`FmiState::bit`]) in which `fmi2Set*` may set it: [`set_refusal`]
    /// evaluated once for every state, so the setters test one bit.
    settable: u16,
    /// The model's value reference, key and whole-call flag.
    element: Element,
}

impl Slot {
    fn new(var: u32, causality: Causality, variability: Variability, element: Element) -> Slot {
        let mut slot = Slot {
            var,
            causality,
            variability,
            settable: 0,
            element,
        };
        slot.settable = settable_mask(|state| set_refusal(slot, state));
        slot
    }
}

/// Value reference -> variable, for one base type; O(1) lookup.
#[derive(Debug, Clone)]
enum Table {
    /// Used when value references are reasonably dense (the usual case).
    Dense(Vec<Option<Slot>>),
    /// Fallback for sparse value references.
    Sparse(HashMap<u32, Slot>),
}

impl Table {
    /// The table of one base type; `model(vr)` gives a value reference's key and whether
    /// it is in the whole-call check.
    fn build(desc: &ModelDescription, base: BaseType, model: impl Fn(u32) -> (u32, bool)) -> Table {
        let vars: Vec<(u32, Slot)> = desc
            .variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.kind.base_type() == base)
            .map(|(i, v)| {
                let vr = v.value_reference;
                let (key, whole_call) = model(vr);
                let element = Element {
                    vr,
                    key,
                    whole_call,
                };
                (vr, Slot::new(i as u32, v.causality, v.variability, element))
            })
            .collect();
        let max = vars.iter().map(|(vr, _)| *vr as usize).max();
        match max {
            Some(m) if m > 256 + 16 * vars.len() => {
                let mut h = HashMap::with_capacity(vars.len());
                for (vr, s) in vars {
                    // Aliases (same vr twice): the first declaration wins.
                    h.entry(vr).or_insert(s);
                }
                Table::Sparse(h)
            }
            _ => {
                let mut d = vec![None; max.map_or(0, |m| m + 1)];
                for (vr, s) in vars {
                    d[vr as usize].get_or_insert(s);
                }
                Table::Dense(d)
            }
        }
    }

    /// The entry of `vr` (a reference into the table: the setters read the fields they
    /// need from it, rather than a copy kept in registers or on the stack).
    #[inline]
    fn get(&self, vr: u32) -> Option<&Slot> {
        match self {
            Table::Dense(d) => d.get(vr as usize).and_then(Option::as_ref),
            Table::Sparse(h) => sparse_get(h, vr),
        }
    }

    /// The model's key of `vr`, a value reference the caller found in this table.
    #[inline]
    fn key(&self, vr: u32) -> u32 {
        self.get(vr).map_or(vr, |s| s.element.key)
    }
}

/// [`Table::get`] of a sparse table, out of line: the hot path (dense tables) stays small.
#[inline(never)]
fn sparse_get(h: &HashMap<u32, Slot>, vr: u32) -> Option<&Slot> {
    h.get(&vr)
}

/// The most values an `fmi2Set*` call may have to be resolved into elements on the
/// stack; longer calls use the instance's scratch vector (allocated once).
const SHORT_CALL: usize = 4;

/// Per-base-type index tables.
#[derive(Debug, Clone)]
struct VrIndex {
    real: Table,
    integer: Table,
    boolean: Table,
    string: Table,
}

impl VrIndex {
    fn build<M: Model>(model: &M) -> Self {
        let desc = model.description();
        let plain = |vr| (vr, false);
        VrIndex {
            real: Table::build(desc, BaseType::Real, |vr| {
                (model.real_key(vr), model.real_in_check_reals(vr))
            }),
            integer: Table::build(desc, BaseType::Integer, plain),
            boolean: Table::build(desc, BaseType::Boolean, plain),
            string: Table::build(desc, BaseType::String, plain),
        }
    }

    #[inline]
    fn table(&self, base: BaseType) -> &Table {
        match base {
            BaseType::Real => &self.real,
            BaseType::Integer => &self.integer,
            BaseType::Boolean => &self.boolean,
            BaseType::String => &self.string,
        }
    }
}

/// Why a variable cannot be set now (`None`: it can).
fn set_refusal(slot: Slot, state: FmiState) -> Option<&'static str> {
    use Causality as C;
    use FmiState as S;
    use Variability as V;
    if slot.variability == V::Constant {
        return Some("is a constant and can never be set");
    }
    let before_exit = matches!(state, S::Instantiated | S::InitializationMode);
    match slot.causality {
        C::Parameter => match slot.variability {
            V::Fixed if before_exit => None,
            V::Fixed => {
                Some("is a fixed parameter and can only be set before fmi2ExitInitializationMode")
            }
            V::Tunable if before_exit || state == S::StepComplete => None,
            V::Tunable => Some("is a tunable parameter and cannot be set in this state"),
            _ => Some("is a parameter with a variability other than fixed/tunable"),
        },
        C::Input if before_exit || state == S::StepComplete => None,
        C::Input => Some("is an input and cannot be set in this state"),
        C::Output => Some("is an output and can never be set"),
        C::CalculatedParameter => Some("is a calculated parameter and can never be set"),
        C::Local => Some("is a local variable and can never be set"),
    }
}

/// How a refusal names the value of `vr` (found in `table`).
#[cold]
fn what(desc: &ModelDescription, table: &Table, vr: u32) -> String {
    let name = table
        .get(vr)
        .map_or("?", |s| desc.variables[s.var as usize].name.as_str());
    format!("variable '{name}' (vr {vr})")
}

/// A copy of an instance state (`fmi2GetFMUstate`).
#[derive(Clone)]
pub(crate) struct Snapshot<M> {
    pub(crate) model: M,
    pub(crate) layer: LayerState,
}

/// Arguments of `fmi2Instantiate`, already converted from C.
pub(crate) struct InstantiateArgs<'a> {
    pub instance_name: Option<&'a str>,
    pub fmu_type: i32,
    pub guid: Option<&'a str>,
    /// `fmuResourceLocation` as the host passed it (any bytes; NULL is `None`).
    pub resource_location: Option<&'a CStr>,
    /// Whether the `fmi2CallbackFunctions` pointer was non-NULL. Its members may all
    /// be NULL: the layer never calls `allocateMemory`/`freeMemory`
    /// ([`crate::CAN_NOT_USE_MEMORY_MANAGEMENT_FUNCTIONS`]), and with no `logger`
    /// nothing is logged.
    pub have_functions: bool,
    pub logging_on: bool,
}

/// One instance.
pub(crate) struct Instance<M: Model> {
    core: Core<M>,
    layer: LayerState,
    index: VrIndex,
    /// The elements of a setter call longer than [`SHORT_CALL`] (kept for the next one).
    scratch: Vec<Element>,
}

fn fresh_layer(desc: &ModelDescription) -> LayerState {
    LayerState {
        state: FmiState::Instantiated,
        start_time: desc.default_experiment.map_or(0.0, |d| d.start_time),
        stop_time: None,
    }
}

impl<M: Model> Instance<M> {
    /// `fmi2Instantiate`. `None` means "return NULL"; the reason was logged.
    pub(crate) fn instantiate(args: InstantiateArgs<'_>, raw: impl Sink + 'static) -> Option<Self> {
        let f = "fmi2Instantiate";
        if !args.have_functions {
            return None; // no logger to tell
        }
        let name = args.instance_name.unwrap_or("?");
        let mut log = Logger::new(raw, name, args.logging_on, Errors::Always);
        if args.instance_name.is_none() {
            log.error(&format!("{f}: instanceName is NULL or not UTF-8"));
            return None;
        }
        if args.fmu_type != 1 {
            log.error(&format!(
                "{f}: fmuType = {} ({}) is not supported; {} is a co-simulation FMU (fmi2CoSimulation = 1)",
                args.fmu_type,
                if args.fmu_type == 0 { "fmi2ModelExchange" } else { "unknown" },
                M::MODEL_IDENTIFIER
            ));
            return None;
        }
        let Some(guid) = args.guid else {
            log.error(&format!("{f}: fmuGUID is NULL or not UTF-8"));
            return None;
        };
        // A location that is given must be usable: refused (naming it) otherwise, never
        // replaced by "no resources", which would let a model fall back to defaults.
        let resources = match args.resource_location {
            None => {
                log.warning(&format!(
                    "{f}: no fmuResourceLocation given; the model gets no resources folder"
                ));
                None
            }
            Some(location) => match resource_location_to_path(location) {
                Ok(p) => Some(p),
                Err(e) => {
                    log.error(&format!("{f}: {e}"));
                    return None;
                }
            },
        };
        let shown_location = args.resource_location.map_or_else(
            || "no fmuResourceLocation was given".to_string(),
            |l| format!("fmuResourceLocation '{}'", l.to_string_lossy()),
        );
        let model = match M::instantiate(resources.as_deref().map(Path::new), &log) {
            Ok(m) => m,
            Err(e) => {
                log.error(&format!(
                    "{f}: {} could not be instantiated: {e} ({shown_location})",
                    M::MODEL_IDENTIFIER
                ));
                return None;
            }
        };
        let desc = model.description();
        if desc.guid != guid {
            log.error(&format!(
                "{f}: GUID mismatch: the host passed {guid} but this binary of {} has {} ({shown_location})",
                M::MODEL_IDENTIFIER,
                desc.guid
            ));
            return None;
        }
        for (cat, _) in &desc.log_categories {
            log.add_category(cat, args.logging_on);
        }
        let index = VrIndex::build(&model);
        let layer = fresh_layer(desc);
        Some(Instance {
            core: Core::new(model, log),
            layer,
            index,
            scratch: Vec::new(),
        })
    }

    fn desc(&self) -> &ModelDescription {
        self.core.model.description()
    }

    /// Log an error of `func` and return `fmi2Error`.
    #[cold]
    pub(crate) fn fail(&self, func: Func, message: &str) -> Status {
        self.core.log_error(&func, message);
        Status::Error
    }

    #[cold]
    fn wrong_state(&self, func: Func) -> Status {
        self.fail(
            func,
            &format!(
                "illegal call sequence: called in state {}; allowed in: {}",
                self.layer.state,
                func.allowed_states()
            ),
        )
    }

    #[cold]
    fn null(&self, func: Func, what: &str, n: usize) -> Status {
        self.fail(func, &format!("{what} is NULL with {n} elements"))
    }

    #[cold]
    fn unknown_vr(&self, func: Func, base: BaseType, vr: u32) -> Status {
        self.fail(
            func,
            &format!("unknown value reference {vr} (no {base:?} variable has it)"),
        )
    }

    #[cold]
    fn not_settable(&self, func: Func, slot: Slot, vr: u32) -> Status {
        let state = self.layer.state;
        let why = set_refusal(slot, state).unwrap_or("cannot be set in this state");
        let name = &self.desc().variables[slot.var as usize].name;
        self.fail(func, &values::not_settable(name, vr, why, &state))
    }

    // ---------------------------------------------------------------- lifecycle

    /// `fmi2SetDebugLogging`. `categories`: `None` = NULL array with n > 0;
    /// an element `None` = NULL or non-UTF-8 string.
    pub(crate) fn set_debug_logging(
        &mut self,
        on: bool,
        n: usize,
        categories: Option<&[Option<&str>]>,
    ) -> Status {
        match self.core.set_debug_logging(on, n, categories) {
            Ok(()) => Status::Ok,
            Err(e) => self.fail(Func::SetDebugLogging, &e),
        }
    }

    /// `fmi2SetupExperiment`.
    pub(crate) fn setup_experiment(
        &mut self,
        start_time: f64,
        stop_time_defined: bool,
        stop_time: f64,
    ) -> Status {
        let stop_time = stop_time_defined.then_some(stop_time);
        if let Err(e) = check_experiment(start_time, stop_time) {
            return self.fail(Func::SetupExperiment, &e);
        }
        self.layer.start_time = start_time;
        self.layer.stop_time = stop_time;
        Status::Ok
    }

    /// `fmi2EnterInitializationMode`; on a model error the instance is restored
    /// and stays in `Instantiated`.
    pub(crate) fn enter_initialization_mode(&mut self) -> Status {
        let (start, stop) = (self.layer.start_time, self.layer.stop_time);
        match self.core.enter_initialization(start, stop) {
            Ok(()) => {
                self.layer.state = FmiState::InitializationMode;
                Status::Ok
            }
            Err(e) => self.fail(Func::EnterInitializationMode, &e),
        }
    }

    /// `fmi2ExitInitializationMode`; on a model error the instance is restored
    /// and stays in `InitializationMode`.
    pub(crate) fn exit_initialization_mode(&mut self) -> Status {
        match self.core.exit_initialization() {
            Ok(()) => {
                self.layer.state = FmiState::StepComplete;
                Status::Ok
            }
            Err(e) => self.fail(Func::ExitInitializationMode, &e),
        }
    }

    /// `fmi2Terminate`.
    pub(crate) fn terminate(&mut self) -> Status {
        self.layer.state = FmiState::Terminated;
        Status::Ok
    }

    /// `fmi2Reset`: back to the freshly instantiated model (logging settings are kept).
    pub(crate) fn reset(&mut self) -> Status {
        self.core.reset();
        self.layer = fresh_layer(self.core.fresh.description());
        Status::Ok
    }

    /// `fmi2DoStep`.
    #[inline]
    pub(crate) fn do_step(&mut self, t: f64, h: f64) -> Status {
        match self.core.step(t, h) {
            Ok(()) => Status::Ok,
            Err(e) => self.step_error(e),
        }
    }

    #[cold]
    #[inline(never)]
    fn step_error(&mut self, e: StepError) -> Status {
        match e {
            StepError::Refused(why) => self.fail(Func::DoStep, &why),
            StepError::Failed(why) => {
                self.layer.state = FmiState::Error;
                self.fail(
                    Func::DoStep,
                    &format!("{why}; the instance is now in state Error"),
                )
            }
        }
    }

    // ---------------------------------------------------------------- getters

    /// Look up every value reference first (so a bad one leaves `out` untouched), then read.
    #[inline]
    fn get_values<T>(
        &self,
        func: Func,
        base: BaseType,
        vr: Option<&[u32]>,
        out: Option<&mut [T]>,
        n: usize,
        read: impl Fn(&M, u32, u32) -> T,
    ) -> Status {
        let Some(vr) = vr else {
            return self.null(func, "vr[]", n);
        };
        let Some(out) = out else {
            return self.null(func, "value[]", n);
        };
        let table = self.index.table(base);
        // one value (the usual case in a cycle): looked up once, then read
        if let ([r], [o]) = (vr, &mut *out) {
            let Some(slot) = table.get(*r) else {
                return self.unknown_vr(func, base, *r);
            };
            *o = read(&self.core.model, slot.element.key, *r);
            return Status::Ok;
        }
        self.get_many(func, base, vr, out, read)
    }

    /// [`Instance::get_values`] of any number of values, out of line: the entry points
    /// keep the one-value path small (fewer registers saved, less code in between).
    #[inline(never)]
    fn get_many<T>(
        &self,
        func: Func,
        base: BaseType,
        vr: &[u32],
        out: &mut [T],
        read: impl Fn(&M, u32, u32) -> T,
    ) -> Status {
        let table = self.index.table(base);
        for &r in vr {
            if table.get(r).is_none() {
                return self.unknown_vr(func, base, r);
            }
        }
        for (o, &r) in out.iter_mut().zip(vr) {
            *o = read(&self.core.model, table.key(r), r);
        }
        Status::Ok
    }

    /// `fmi2GetReal`.
    #[inline]
    pub(crate) fn get_real(&self, vr: Option<&[u32]>, out: Option<&mut [f64]>, n: usize) -> Status {
        self.get_values(Func::GetReal, BaseType::Real, vr, out, n, M::get_real_at)
    }

    /// `fmi2GetInteger`.
    pub(crate) fn get_integer(
        &self,
        vr: Option<&[u32]>,
        out: Option<&mut [i32]>,
        n: usize,
    ) -> Status {
        self.get_values(
            Func::GetInteger,
            BaseType::Integer,
            vr,
            out,
            n,
            |m, _, r| m.get_integer(r),
        )
    }

    /// `fmi2GetBoolean` (fmi2True = 1, fmi2False = 0).
    pub(crate) fn get_boolean(
        &self,
        vr: Option<&[u32]>,
        out: Option<&mut [i32]>,
        n: usize,
    ) -> Status {
        self.get_values(
            Func::GetBoolean,
            BaseType::Boolean,
            vr,
            out,
            n,
            |m, _, r| i32::from(m.get_boolean(r)),
        )
    }

    /// `fmi2GetString`: the returned pointers stay valid until the next
    /// `fmi2GetString`, `fmi2Reset` or `fmi2FreeInstance` of this instance.
    pub(crate) fn get_string(
        &mut self,
        vr: Option<&[u32]>,
        out: Option<&mut [*const c_char]>,
        n: usize,
    ) -> Status {
        let f = Func::GetString;
        let Some(vr) = vr else {
            return self.null(f, "vr[]", n);
        };
        let Some(out) = out else {
            return self.null(f, "value[]", n);
        };
        for &r in vr {
            if self.index.string.get(r).is_none() {
                return self.unknown_vr(f, BaseType::String, r);
            }
        }
        self.core.hand_out_strings(vr.iter().copied(), out);
        Status::Ok
    }

    // ---------------------------------------------------------------- setters

    /// The element of `r`, known and settable in this state (`Err`: the refusal, logged).
    #[inline(always)]
    fn resolve(
        &self,
        func: Func,
        base: BaseType,
        table: &Table,
        r: u32,
    ) -> Result<Element, Status> {
        let Some(slot) = table.get(r) else {
            return Err(self.unknown_vr(func, base, r));
        };
        if slot.settable & u16::from(self.layer.state.bit()) == 0 {
            return Err(self.not_settable(func, *slot, r));
        }
        Ok(slot.element)
    }

    /// The two-phase setter ([`Rules`]): every value reference resolved (known, settable
    /// now) and its value checked, then the whole call, then all applied. A short call
    /// (the usual case in a cycle: the inputs) resolves and checks each value in one pass
    /// and keeps its elements in a stack array; a longer one resolves into the instance's
    /// scratch vector first ([`Rules::set`]).
    #[inline]
    fn set_values<T: Copy + std::fmt::Debug, L, C, B, A>(
        &mut self,
        func: Func,
        base: BaseType,
        vr: Option<&[u32]>,
        values: Option<&[T]>,
        n: usize,
        rules: Rules<L, C, B, A>,
    ) -> Status
    where
        L: Fn(T) -> Option<&'static str>,
        C: Fn(&M, u32, u32, T) -> Result<(), String>,
        B: Fn(&M, &[u32], &[T]) -> Result<(), String>,
        A: Fn(&mut M, u32, u32, T),
    {
        let Some(vr) = vr else {
            return self.null(func, "vr[]", n);
        };
        let Some(values) = values else {
            return self.null(func, "value[]", n);
        };
        let k = vr.len().min(values.len());
        let (vr, values) = (&vr[..k], &values[..k]);
        if k > SHORT_CALL {
            return self.set_long(func, base, vr, values, rules);
        }
        let table = self.index.table(base);
        let state = u16::from(self.layer.state.bit());
        let mut keys = [0u32; SHORT_CALL];
        let mut whole_call = false;
        for ((key, &r), &v) in keys.iter_mut().zip(vr).zip(values) {
            let Some(slot) = table.get(r) else {
                return self.unknown_vr(func, base, r);
            };
            if slot.settable & state == 0 {
                return self.not_settable(func, *slot, r);
            }
            let model = &self.core.model;
            if let Err(why) = rules.check(model, slot.element, v, || {
                what(model.description(), table, r)
            }) {
                return self.fail(func, &why);
            }
            whole_call |= slot.element.whole_call;
            *key = slot.element.key;
        }
        if whole_call && let Err(why) = rules.check_call(&self.core.model, &[], vr, values, true) {
            return self.fail(func, &why);
        }
        for ((&key, &r), &v) in keys.iter().zip(vr).zip(values) {
            rules.apply_one(&mut self.core.model, key, r, v);
        }
        Status::Ok
    }

    /// [`Instance::set_values`] of more than [`SHORT_CALL`] values, out of line.
    #[inline(never)]
    fn set_long<T: Copy + std::fmt::Debug, L, C, B, A>(
        &mut self,
        func: Func,
        base: BaseType,
        vr: &[u32],
        values: &[T],
        rules: Rules<L, C, B, A>,
    ) -> Status
    where
        L: Fn(T) -> Option<&'static str>,
        C: Fn(&M, u32, u32, T) -> Result<(), String>,
        B: Fn(&M, &[u32], &[T]) -> Result<(), String>,
        A: Fn(&mut M, u32, u32, T),
    {
        let table = self.index.table(base);
        let mut elements = std::mem::take(&mut self.scratch);
        elements.clear();
        let mut status = Status::Ok;
        for &r in vr {
            match self.resolve(func, base, table, r) {
                Ok(e) => elements.push(e),
                Err(s) => {
                    status = s;
                    break;
                }
            }
        }
        if status == Status::Ok {
            let what = |m: &M, i: usize| what(m.description(), table, vr[i]);
            if let Err(e) = rules.set(&mut self.core.model, &elements, vr, values, what) {
                status = self.fail(func, &e);
            }
        }
        self.scratch = elements;
        status
    }

    /// `fmi2SetReal`: non-finite values are refused.
    #[inline]
    pub(crate) fn set_real(
        &mut self,
        vr: Option<&[u32]>,
        values: Option<&[f64]>,
        n: usize,
    ) -> Status {
        let rules = Rules {
            layer: |v: f64| (!v.is_finite()).then_some("not finite"),
            model: M::check_real_at,
            batch: M::check_reals,
            apply: M::set_real_at,
        };
        self.set_values(Func::SetReal, BaseType::Real, vr, values, n, rules)
    }

    /// `fmi2SetInteger`.
    pub(crate) fn set_integer(
        &mut self,
        vr: Option<&[u32]>,
        values: Option<&[i32]>,
        n: usize,
    ) -> Status {
        let rules = Rules {
            layer: |_| None,
            model: |m: &M, _, r, v| m.check_integer(r, v),
            batch: |_: &M, _: &[u32], _: &[i32]| Ok(()),
            apply: |m: &mut M, _, r, v| m.set_integer(r, v),
        };
        self.set_values(Func::SetInteger, BaseType::Integer, vr, values, n, rules)
    }

    /// `fmi2SetBoolean`: 0 is false, any other value true.
    pub(crate) fn set_boolean(
        &mut self,
        vr: Option<&[u32]>,
        values: Option<&[i32]>,
        n: usize,
    ) -> Status {
        let rules = Rules {
            layer: |_| None,
            model: |m: &M, _, r, v: i32| m.check_boolean(r, v != 0),
            batch: |_: &M, _: &[u32], _: &[i32]| Ok(()),
            apply: |m: &mut M, _, r, v: i32| m.set_boolean(r, v != 0),
        };
        self.set_values(Func::SetBoolean, BaseType::Boolean, vr, values, n, rules)
    }

    /// `fmi2SetString`: an element `None` is a NULL or non-UTF-8 string (refused).
    pub(crate) fn set_string(
        &mut self,
        vr: Option<&[u32]>,
        values: Option<&[Option<&CStr>]>,
        n: usize,
    ) -> Status {
        let f = Func::SetString;
        let Some(values) = values else {
            return self.null(f, "value[]", n);
        };
        let strs = match values::utf8(values, "value") {
            Ok(s) => s,
            Err(e) => return self.fail(f, &e),
        };
        let rules = Rules {
            layer: |_| None,
            model: |m: &M, _, r, v: &str| m.check_string(r, v),
            batch: |_: &M, _: &[u32], _: &[&str]| Ok(()),
            apply: |m: &mut M, _, r, v: &str| m.set_string(r, v),
        };
        self.set_values(f, BaseType::String, vr, Some(&strs), n, rules)
    }

    // ---------------------------------------------------------------- status

    /// `fmi2GetStatus`: nothing is pending in a synchronous slave.
    pub(crate) fn get_status(&self, kind: i32) -> Status {
        self.status_kind(Func::GetStatus, kind)
            .map_or(Status::Error, |()| Status::Discard)
    }

    fn status_kind(&self, func: Func, kind: i32) -> Result<(), ()> {
        if (0..=3).contains(&kind) {
            Ok(())
        } else {
            self.fail(func, &format!("invalid fmi2StatusKind {kind}"));
            Err(())
        }
    }

    /// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is the model time.
    pub(crate) fn get_real_status(&self, kind: i32, out: &mut f64) -> Status {
        match self.status_kind(Func::GetRealStatus, kind) {
            Err(()) => Status::Error,
            Ok(()) if kind == status_kind::LAST_SUCCESSFUL_TIME => {
                *out = self.core.model.time();
                Status::Ok
            }
            Ok(()) => Status::Discard,
        }
    }

    /// `fmi2GetIntegerStatus`: no integer status is defined for co-simulation.
    pub(crate) fn get_integer_status(&self, kind: i32) -> Status {
        self.status_kind(Func::GetIntegerStatus, kind)
            .map_or(Status::Error, |()| Status::Discard)
    }

    /// `fmi2GetBooleanStatus`: `fmi2Terminated` is always false (the slave never asks to stop).
    pub(crate) fn get_boolean_status(&self, kind: i32, out: &mut i32) -> Status {
        match self.status_kind(Func::GetBooleanStatus, kind) {
            Err(()) => Status::Error,
            Ok(()) if kind == status_kind::TERMINATED => {
                *out = 0;
                Status::Ok
            }
            Ok(()) => Status::Discard,
        }
    }

    /// `fmi2GetStringStatus`: `fmi2PendingStatus` is never available.
    pub(crate) fn get_string_status(&self, kind: i32) -> Status {
        let _ = status_kind::PENDING_STATUS;
        let _ = status_kind::DO_STEP_STATUS;
        self.status_kind(Func::GetStringStatus, kind)
            .map_or(Status::Error, |()| Status::Discard)
    }
}

impl<M: Model> Instance<M> {
    /// The serialized form of a state (`model`, `layer`) in `out` (see
    /// [`crate::envelope`]).
    fn encode(&self, model: &M, layer: &LayerState, out: &mut Vec<u8>) {
        envelope::encode_into(out, &self.desc().guid, layer, |payload| {
            model.serialize(payload)
        });
    }
}

impl<M: Model> crate::shared::abi::Abi for Instance<M> {
    type Model = M;
    type Func = Func;
    type Status = Status;
    type Snapshot = Snapshot<M>;
    const SALTS: (u64, u64) = (0x1157_a9ce, 0x5747_e000);
    const FMU_STATE: &'static str = "FMUstate";
    const SIZE_FUNCTION: &'static str = "fmi2SerializedFMUstateSize";
    const OK: Status = Status::Ok;
    const ERROR: Status = Status::Error;
    const FATAL: Status = Status::Fatal;

    #[inline]
    fn code(status: Status) -> std::ffi::c_int {
        status as std::ffi::c_int
    }

    fn id(&self) -> u64 {
        self.core.id
    }

    #[inline]
    fn check(&self, func: Func) -> Result<(), Status> {
        if func.allowed_in(self.layer.state) {
            Ok(())
        } else {
            Err(self.wrong_state(func))
        }
    }

    #[cold]
    fn on_panic(&mut self, func: Func, what: &str) {
        self.layer.state = FmiState::Fatal;
        self.core.log_panic(&func, what);
    }

    fn fail(&self, func: Func, message: &str) -> Status {
        Instance::fail(self, func, message)
    }

    fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            model: self.core.model.clone(),
            layer: self.layer,
        }
    }

    fn restore(&mut self, s: &Snapshot<M>) {
        self.core.model = s.model.clone();
        self.layer = s.layer;
    }

    fn encode_snapshot(&self, s: &Snapshot<M>, out: &mut Vec<u8>) {
        self.encode(&s.model, &s.layer, out);
    }

    fn serialize_current(&self, out: &mut Vec<u8>) {
        self.encode(&self.core.model, &self.layer, out);
    }

    /// Parse a serialized state; nothing is modified.
    fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot<M>, String> {
        let (layer, payload) = envelope::decode(bytes, &self.desc().guid)?;
        let model = self
            .core
            .model
            .deserialize(payload)
            .map_err(|e| format!("the model refused the FMU state payload: {e}"))?;
        Ok(Snapshot { model, layer })
    }
}
