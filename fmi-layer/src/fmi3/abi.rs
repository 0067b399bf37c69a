//! The C ABI of FMI 3.0 (Co-Simulation and Scheduled Execution): the C types, the
//! generic shim bodies, and the [`export_fmi3!`](crate::export_fmi3) macro that exports
//! every function `fmi3Functions.h` declares.
//!
//! **All `unsafe` code of the FMI 3.0 layer lives in this file and in the boundary both
//! versions share (`crate::shared::abi`: handles, panic guard, FMU-state functions).**
//! Every shim:
//!
//! 1. refuses a NULL (or foreign) `fmi3Instance` with `fmi3Error` without touching memory;
//! 2. runs its whole body inside [`std::panic::catch_unwind`]: a panic never crosses the
//!    C ABI; it is logged (`fmi3Fatal`, category `logStatusFatal`), the instance goes to
//!    state `Fatal`, and the call returns `fmi3Fatal`;
//! 3. checks the allowed-state mask of the function ([`Func3::mask`]); functions the FMU
//!    does not serve (Model Exchange, derivatives, configuration mode, ...) fail here with
//!    their reason ([`Func3::unsupported`]);
//! 4. turns raw pointers into slices / options (a NULL array where data is needed is
//!    `fmi3Error`; `n == 0` never dereferences anything);
//! 5. calls the safe generic code (`fmi3/instance.rs`).
//!
//! `fmi3Boolean` and `fmi3Clock` are C `bool`s; they are taken as `u8` (any non-zero byte
//! is true) so that a host passing another byte causes no undefined behaviour, and written
//! as 0 or 1.
//!
//! What cannot be checked is what the FMI 2.0 layer cannot check either: dangling
//! instance or FMU-state pointers (a magic word catches NULL, other models and simple
//! mix-ups), arrays shorter than their stated length, strings without a NUL, and calls
//! on one instance from several threads at once.

use std::ffi::{CStr, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::logger::{Errors, Level, Logger, Sink};
use crate::model::Model;
use crate::shared::abi::{self as shared, c_str, c_strs, slice, slice_mut, utf8_strs};

use super::instance::{Instance, InstantiateArgs, Kind};
use super::state::{Func3, Status3};

/// `fmi3Instance`.
pub type Fmi3Instance = *mut c_void;
/// `fmi3InstanceEnvironment`.
pub type InstanceEnvironment = *mut c_void;
/// `fmi3FMUState`.
pub type FmuState3 = *mut c_void;
/// `fmi3ValueReference`.
pub type ValueReference3 = u32;
/// `fmi3Boolean` / `fmi3Clock` (C `bool`), read as a byte.
pub type Boolean3 = u8;
/// `fmi3String`.
pub type String3 = *const c_char;
/// `fmi3Status` as returned over the ABI (see [`Status3`]).
pub type StatusCode3 = c_int;
/// `fmi3LogMessageCallback`.
pub type LogMessageCallback =
    unsafe extern "C" fn(InstanceEnvironment, StatusCode3, String3, String3);
/// Callbacks the FMU never calls (`fmi3IntermediateUpdateCallback`,
/// `fmi3ClockUpdateCallback`, `fmi3Lock/UnlockPreemptionCallback`): taken as opaque pointers.
pub type UnusedCallback = *const c_void;

/// The host's log callback and environment; the only place it is called.
struct CSink {
    callback: Option<LogMessageCallback>,
    env: InstanceEnvironment,
}

impl Sink for CSink {
    fn present(&self) -> bool {
        self.callback.is_some()
    }

    /// `fmi3LogMessageCallback` has no instance name (the environment identifies it).
    fn emit(&self, _name: &CStr, level: Level, category: &CStr, message: &CStr) {
        let status = match level {
            Level::Ok => Status3::Ok,
            Level::Warning => Status3::Warning,
            Level::Error => Status3::Error,
            Level::Fatal => Status3::Fatal,
        };
        if let Some(cb) = self.callback {
            // SAFETY: the host's fmi3LogMessageCallback, called with the environment it
            // gave and two valid NUL-terminated strings that outlive the call.
            unsafe {
                cb(
                    self.env,
                    status as StatusCode3,
                    category.as_ptr(),
                    message.as_ptr(),
                )
            }
        }
    }
}

/// [`shared::with_instance`] for the FMI 3.0 instance of `M`.
///
/// # Safety
/// `c` is NULL or a live `fmi3Instance` of `M`.
#[inline]
unsafe fn with_instance<M: Model>(
    c: Fmi3Instance,
    func: Func3,
    body: impl FnOnce(&mut Instance<M>) -> Status3,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe { shared::with_instance::<Instance<M>>(c, func, body) }
}

// ------------------------------------------------------------------ shim bodies
//
// Each function below is the body of one exported fmi3 function; see the FMI 3.0
// standard for the meaning of the arguments. They are `unsafe` because they trust the
// host's pointers as the standard requires.

/// `fmi3GetVersion`: `"3.0"`.
pub fn get_version() -> *const c_char {
    c"3.0".as_ptr()
}

/// `fmi3InstantiateModelExchange`: not an interface of this FMU; NULL, the reason logged.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn instantiate_model_exchange<M: Model>(
    logging_on: Boolean3,
    env: InstanceEnvironment,
    log_message: Option<LogMessageCallback>,
) -> Fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let sink = CSink {
            callback: log_message,
            env,
        };
        let log = Logger::new(sink, "?", logging_on != 0, Errors::Filtered);
        log.error(&format!(
            "fmi3InstantiateModelExchange: {} has no Model Exchange interface (Co-Simulation{})",
            M::MODEL_IDENTIFIER,
            if M::CLOCKS.is_empty() {
                ""
            } else {
                " and Scheduled Execution"
            }
        ));
    }));
    std::ptr::null_mut()
}

/// The common part of the two `fmi3Instantiate*`.
///
/// # Safety
/// FMI 3.0 pointer contract.
unsafe fn instantiate<M: Model>(
    (instance_name, token, resource_path): (String3, String3, String3),
    logging_on: Boolean3,
    kind: Kind,
    n_required_intermediate: usize,
    sink: CSink,
) -> Fmi3Instance {
    catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the host's contract.
        let (name, token, res) =
            unsafe { (c_str(instance_name), c_str(token), c_str(resource_path)) };
        let args = InstantiateArgs {
            instance_name: name.and_then(|s| s.to_str().ok()),
            token: token.and_then(|s| s.to_str().ok()),
            resource_path: res,
            logging_on: logging_on != 0,
            kind,
            n_required_intermediate,
        };
        shared::into_handle(Instance::<M>::instantiate(args, sink))
    }))
    .unwrap_or(std::ptr::null_mut())
}

/// `fmi3InstantiateCoSimulation`.
///
/// # Safety
/// FMI 3.0 pointer contract.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Model>(
    instance_name: String3,
    token: String3,
    resource_path: String3,
    _visible: Boolean3,
    logging_on: Boolean3,
    event_mode_used: Boolean3,
    _early_return_allowed: Boolean3,
    _required_intermediate: *const ValueReference3,
    n_required_intermediate: usize,
    env: InstanceEnvironment,
    log_message: Option<LogMessageCallback>,
    _intermediate_update: UnusedCallback,
) -> Fmi3Instance {
    let kind = Kind::CoSimulation {
        event_mode_used: event_mode_used != 0,
    };
    let sink = CSink {
        callback: log_message,
        env,
    };
    let strings = (instance_name, token, resource_path);
    // SAFETY: forwarded contract.
    unsafe { instantiate::<M>(strings, logging_on, kind, n_required_intermediate, sink) }
}

/// `fmi3InstantiateScheduledExecution` (models with clocks only).
///
/// # Safety
/// FMI 3.0 pointer contract.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_scheduled_execution<M: Model>(
    instance_name: String3,
    token: String3,
    resource_path: String3,
    _visible: Boolean3,
    logging_on: Boolean3,
    env: InstanceEnvironment,
    log_message: Option<LogMessageCallback>,
    _clock_update: UnusedCallback,
    _lock_preemption: UnusedCallback,
    _unlock_preemption: UnusedCallback,
) -> Fmi3Instance {
    let sink = CSink {
        callback: log_message,
        env,
    };
    let strings = (instance_name, token, resource_path);
    let kind = Kind::ScheduledExecution;
    // SAFETY: forwarded contract.
    unsafe { instantiate::<M>(strings, logging_on, kind, 0, sink) }
}

/// `fmi3FreeInstance`: NULL is a no-op; accepted in every state.
///
/// # Safety
/// `c` is NULL or a live instance of `M` (a double free cannot be detected in general).
pub unsafe fn free_instance<M: Model>(c: Fmi3Instance) {
    // SAFETY: forwarded contract.
    unsafe { shared::free_instance::<Instance<M>>(c) }
}

/// A function this FMU does not serve: `fmi3Error` with the reason, in every state.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn unsupported<M: Model>(c: Fmi3Instance, func: Func3) -> StatusCode3 {
    // SAFETY: forwarded contract; the body is never reached (the mask is empty).
    unsafe { with_instance::<M>(c, func, |i| i.fail(func, "is not supported")) }
}

/// `fmi3SetDebugLogging`.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn set_debug_logging<M: Model>(
    c: Fmi3Instance,
    logging_on: Boolean3,
    n: usize,
    categories: *const String3,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::SetDebugLogging, |i| {
            let cats = utf8_strs(categories, n);
            i.set_debug_logging(logging_on != 0, n, cats.as_deref())
        })
    }
}

/// `fmi3EnterInitializationMode` (the tolerance is not used).
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn enter_initialization_mode<M: Model>(
    c: Fmi3Instance,
    _tolerance_defined: Boolean3,
    _tolerance: f64,
    start_time: f64,
    stop_time_defined: Boolean3,
    stop_time: f64,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::EnterInitializationMode, |i| {
            i.enter_initialization_mode(start_time, (stop_time_defined != 0).then_some(stop_time))
        })
    }
}

/// A function without arguments besides the instance.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn simple<M: Model>(c: Fmi3Instance, func: Func3) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, func, |i| match func {
            Func3::ExitInitializationMode => i.exit_initialization_mode(),
            Func3::EnterEventMode => i.enter_event_mode(),
            Func3::EnterStepMode => i.enter_step_mode(),
            Func3::Terminate => i.terminate(),
            Func3::Reset => i.reset(),
            _ => i.fail(func, "is not supported"),
        })
    }
}

/// The getters and setters of the types the FMU has, one per type:
/// `(valueReferences, nValueReferences, values, nValues)` turned into slices.
macro_rules! get_set {
    ($($(#[$attr:meta])* $name:ident $func:ident $ptr:tt $slice:ident $t:ty;)*) => {$(
        $(#[$attr])*
        ///
        /// # Safety
        /// FMI 3.0 pointer contract.
        pub unsafe fn $name<M: Model>(
            c: Fmi3Instance,
            vr: *const ValueReference3,
            nvr: usize,
            values: *$ptr $t,
            n: usize,
        ) -> StatusCode3 {
            // SAFETY: forwarded contract.
            unsafe {
                with_instance::<M>(c, Func3::$func, |i| {
                    i.$name(slice(vr, nvr), nvr, $slice(values, n), n)
                })
            }
        }
    )*};
}

get_set! {
    /// `fmi3GetFloat64`.
    get_float64 GetFloat64 mut slice_mut f64;
    /// `fmi3GetInt32`.
    get_int32 GetInt32 mut slice_mut i32;
    /// `fmi3GetBoolean`.
    get_boolean GetBoolean mut slice_mut Boolean3;
    /// `fmi3GetString`.
    get_string GetString mut slice_mut String3;
    /// `fmi3SetFloat64`.
    set_float64 SetFloat64 const slice f64;
    /// `fmi3SetInt32`.
    set_int32 SetInt32 const slice i32;
    /// `fmi3SetBoolean`.
    set_boolean SetBoolean const slice Boolean3;
}

/// `fmi3SetString`.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn set_string<M: Model>(
    c: Fmi3Instance,
    vr: *const ValueReference3,
    nvr: usize,
    values: *const String3,
    n: usize,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::SetString, |i| {
            let vals = c_strs(values, n);
            i.set_string(slice(vr, nvr), nvr, vals.as_deref(), n)
        })
    }
}

/// A getter or setter of a type no variable of this FMU has (`fmi3GetFloat32`,
/// `fmi3SetInt8`, ..., `fmi3GetBinary`): the value array is never touched.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn absent_type<M: Model>(
    c: Fmi3Instance,
    func: Func3,
    ty_name: &str,
    vr: *const ValueReference3,
    nvr: usize,
    n: usize,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, func, |i| {
            i.absent_type(func, ty_name, slice(vr, nvr), nvr, n)
        })
    }
}

/// `fmi3GetClock`.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn get_clock<M: Model>(
    c: Fmi3Instance,
    vr: *const ValueReference3,
    nvr: usize,
    values: *mut Boolean3,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::GetClock, |i| {
            i.get_clock(slice(vr, nvr), nvr, slice_mut(values, nvr))
        })
    }
}

/// `fmi3SetClock`.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn set_clock<M: Model>(
    c: Fmi3Instance,
    vr: *const ValueReference3,
    nvr: usize,
    values: *const Boolean3,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::SetClock, |i| {
            i.set_clock(slice(vr, nvr), nvr, slice(values, nvr))
        })
    }
}

/// `fmi3GetIntervalDecimal`.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn get_interval_decimal<M: Model>(
    c: Fmi3Instance,
    vr: *const ValueReference3,
    nvr: usize,
    intervals: *mut f64,
    qualifiers: *mut c_int,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::GetIntervalDecimal, |i| {
            i.get_interval_decimal(
                slice(vr, nvr),
                nvr,
                slice_mut(intervals, nvr),
                slice_mut(qualifiers, nvr),
            )
        })
    }
}

/// `fmi3GetShiftDecimal`.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn get_shift_decimal<M: Model>(
    c: Fmi3Instance,
    vr: *const ValueReference3,
    nvr: usize,
    shifts: *mut f64,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::GetShiftDecimal, |i| {
            i.get_shift_decimal(slice(vr, nvr), nvr, slice_mut(shifts, nvr))
        })
    }
}

/// `fmi3SetIntervalDecimal` (`shift = false`) / `fmi3SetShiftDecimal` (`shift = true`).
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn set_interval_or_shift<M: Model>(
    c: Fmi3Instance,
    shift: bool,
    vr: *const ValueReference3,
    nvr: usize,
    values: *const f64,
) -> StatusCode3 {
    let func = if shift {
        Func3::SetShiftDecimal
    } else {
        Func3::SetIntervalDecimal
    };
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, func, |i| {
            i.set_interval_or_shift(shift, slice(vr, nvr), nvr, slice(values, nvr))
        })
    }
}

/// The `Fraction` variants (`supportsFraction = false`).
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn fraction<M: Model>(c: Fmi3Instance, func: Func3) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe { with_instance::<M>(c, func, |i| i.fraction(func)) }
}

/// Write a boolean output.
///
/// # Safety
/// `p` is NULL or writable.
unsafe fn put_bool(p: *mut Boolean3, v: bool) {
    // SAFETY: the caller checked `p` non-NULL; the host's contract makes it writable.
    unsafe { p.write(u8::from(v)) }
}

/// `fmi3UpdateDiscreteStates`.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn update_discrete_states<M: Model>(
    c: Fmi3Instance,
    discrete_states_need_update: *mut Boolean3,
    terminate_simulation: *mut Boolean3,
    nominals_changed: *mut Boolean3,
    values_changed: *mut Boolean3,
    next_event_time_defined: *mut Boolean3,
    next_event_time: *mut f64,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::UpdateDiscreteStates, |i| {
            let f = Func3::UpdateDiscreteStates;
            for (p, name) in [
                (discrete_states_need_update, "discreteStatesNeedUpdate"),
                (terminate_simulation, "terminateSimulation"),
                (nominals_changed, "nominalsOfContinuousStatesChanged"),
                (values_changed, "valuesOfContinuousStatesChanged"),
                (next_event_time_defined, "nextEventTimeDefined"),
            ] {
                if p.is_null() {
                    return i.null(f, name);
                }
            }
            if next_event_time.is_null() {
                return i.null(f, "nextEventTime");
            }
            match i.update_discrete_states() {
                Ok(u) => {
                    put_bool(discrete_states_need_update, false);
                    put_bool(terminate_simulation, false);
                    put_bool(nominals_changed, false);
                    put_bool(values_changed, false);
                    put_bool(next_event_time_defined, u.next_event_time_defined);
                    next_event_time.write(u.next_event_time);
                    Status3::Ok
                }
                Err(s) => s,
            }
        })
    }
}

/// `fmi3DoStep`: `eventHandlingNeeded`, `terminateSimulation` and `earlyReturn` are
/// always false; `lastSuccessfulTime` is the model time after the call.
///
/// # Safety
/// FMI 3.0 pointer contract.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    c: Fmi3Instance,
    t: f64,
    h: f64,
    _no_set_fmu_state_prior: Boolean3,
    event_handling_needed: *mut Boolean3,
    terminate_simulation: *mut Boolean3,
    early_return: *mut Boolean3,
    last_successful_time: *mut f64,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::DoStep, |i| {
            let f = Func3::DoStep;
            for (p, name) in [
                (event_handling_needed, "eventHandlingNeeded"),
                (terminate_simulation, "terminateSimulation"),
                (early_return, "earlyReturn"),
            ] {
                if p.is_null() {
                    return i.null(f, name);
                }
            }
            if last_successful_time.is_null() {
                return i.null(f, "lastSuccessfulTime");
            }
            let (s, last) = i.do_step(t, h);
            put_bool(event_handling_needed, false);
            put_bool(terminate_simulation, false);
            put_bool(early_return, false);
            last_successful_time.write(last);
            s
        })
    }
}

/// `fmi3ActivateModelPartition`.
///
/// # Safety
/// FMI 3.0 pointer contract.
pub unsafe fn activate_model_partition<M: Model>(
    c: Fmi3Instance,
    clock: ValueReference3,
    time: f64,
) -> StatusCode3 {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func3::ActivateModelPartition, |i| {
            i.activate_model_partition(clock, time)
        })
    }
}

/// The FMU-state functions, each the shared body ([`crate::shared::abi`]) for FMI 3.0.
macro_rules! fmu_state {
    ($($(#[$doc:meta])* $name:ident $func:ident ($($arg:ident: $t:ty),*);)*) => {$(
        $(#[$doc])*
        ///
        /// # Safety
        /// FMI 3.0 pointer contract.
        pub unsafe fn $name<M: Model>(c: Fmi3Instance, $($arg: $t),*) -> StatusCode3 {
            // SAFETY: forwarded contract.
            unsafe { shared::$name::<Instance<M>>(c, Func3::$func, $($arg),*) }
        }
    )*};
}

fmu_state! {
    /// `fmi3GetFMUState`: a new state if `*state` is NULL, else `*state` is overwritten.
    get_fmu_state GetFMUState (state: *mut FmuState3);
    /// `fmi3SetFMUState`.
    set_fmu_state SetFMUState (state: FmuState3);
    /// `fmi3FreeFMUState`: `*state` NULL is a no-op; sets `*state` to NULL.
    free_fmu_state FreeFMUState (state: *mut FmuState3);
    /// `fmi3SerializedFMUStateSize`.
    serialized_fmu_state_size SerializedFMUStateSize (state: FmuState3, size: *mut usize);
    /// `fmi3SerializeFMUState`: `size` must be exactly the serialized size.
    serialize_fmu_state SerializeFMUState (state: FmuState3, out: *mut u8, size: usize);
    /// `fmi3DeserializeFMUState`: a corrupted blob is refused and nothing changes.
    deserialize_fmu_state DeserializeFMUState (bytes: *const u8, size: usize, state: *mut FmuState3);
    /// Not an FMI function: the bytes `fmi3SerializeFMUState` would write for the state
    /// `fmi3GetFMUState` would get now but the last four (the CRC-32 of the others), in
    /// `out`, and the status `fmi3GetFMUState` would return, without creating the state
    /// (no copy of the model, no handle, no checksum). For test hosts that compare the
    /// whole instance state after every call (the fuzzers' oracle);
    /// `fmi-layer/tests/fmi3_fmu_state.rs` checks it against the three calls.
    current_state GetFMUState (out: &mut Vec<u8>);
}

/// Export the whole FMI 3.0 API (Co-Simulation and, for models with clocks, Scheduled
/// Execution) for model type `$model`. Invoke it once, at the top level of a `cdylib` crate:
///
/// ```ignore
/// fmi_layer::export_fmi3!(my_crate::MyModel);
/// ```
///
/// It defines every function of `fmi3Functions.h` as a `#[no_mangle] extern "C"` shim
/// forwarding to [`crate::fmi3::abi`]. The crate must be built with `panic = "unwind"` (the
/// default). One invocation per linked binary (the symbol names are fixed by the standard).
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        $crate::__export_fmi3_impl!($model);
    };
}

/// Implementation detail of [`export_fmi3!`]: every `fmi3*` function as one row, its C
/// parameters and the body in [`crate::fmi3::abi`] it calls; the `@shims` arm writes the
/// `extern "C"` shim of each row.
#[doc(hidden)]
#[macro_export]
macro_rules! __export_fmi3_impl {
    ($m:ty) => {
        /// FMI 3.0 `fmi3GetVersion`.
        #[unsafe(no_mangle)]
        pub extern "C" fn fmi3GetVersion() -> *const ::std::ffi::c_char {
            $crate::fmi3::abi::get_version()
        }

        /// FMI 3.0 `fmi3InstantiateModelExchange` (not supported: NULL).
        ///
        /// # Safety
        /// Pointers as the FMI 3.0 standard requires.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi3InstantiateModelExchange(
            _name: $crate::fmi3::abi::String3,
            _token: $crate::fmi3::abi::String3,
            _res: $crate::fmi3::abi::String3,
            _visible: $crate::fmi3::abi::Boolean3,
            logging_on: $crate::fmi3::abi::Boolean3,
            env: $crate::fmi3::abi::InstanceEnvironment,
            log: Option<$crate::fmi3::abi::LogMessageCallback>,
        ) -> $crate::fmi3::abi::Fmi3Instance {
            unsafe { $crate::fmi3::abi::instantiate_model_exchange::<$m>(logging_on, env, log) }
        }

        /// FMI 3.0 `fmi3InstantiateCoSimulation`.
        ///
        /// # Safety
        /// Pointers as the FMI 3.0 standard requires.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
            name: $crate::fmi3::abi::String3,
            token: $crate::fmi3::abi::String3,
            res: $crate::fmi3::abi::String3,
            visible: $crate::fmi3::abi::Boolean3,
            logging_on: $crate::fmi3::abi::Boolean3,
            event_mode_used: $crate::fmi3::abi::Boolean3,
            early_return_allowed: $crate::fmi3::abi::Boolean3,
            required: *const $crate::fmi3::abi::ValueReference3,
            n_required: usize,
            env: $crate::fmi3::abi::InstanceEnvironment,
            log: Option<$crate::fmi3::abi::LogMessageCallback>,
            intermediate: $crate::fmi3::abi::UnusedCallback,
        ) -> $crate::fmi3::abi::Fmi3Instance {
            unsafe {
                $crate::fmi3::abi::instantiate_co_simulation::<$m>(
                    name, token, res, visible, logging_on, event_mode_used,
                    early_return_allowed, required, n_required, env, log, intermediate,
                )
            }
        }

        /// FMI 3.0 `fmi3InstantiateScheduledExecution`.
        ///
        /// # Safety
        /// Pointers as the FMI 3.0 standard requires.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
            name: $crate::fmi3::abi::String3,
            token: $crate::fmi3::abi::String3,
            res: $crate::fmi3::abi::String3,
            visible: $crate::fmi3::abi::Boolean3,
            logging_on: $crate::fmi3::abi::Boolean3,
            env: $crate::fmi3::abi::InstanceEnvironment,
            log: Option<$crate::fmi3::abi::LogMessageCallback>,
            clock_update: $crate::fmi3::abi::UnusedCallback,
            lock: $crate::fmi3::abi::UnusedCallback,
            unlock: $crate::fmi3::abi::UnusedCallback,
        ) -> $crate::fmi3::abi::Fmi3Instance {
            unsafe {
                $crate::fmi3::abi::instantiate_scheduled_execution::<$m>(
                    name, token, res, visible, logging_on, env, log, clock_update, lock,
                    unlock,
                )
            }
        }

        /// FMI 3.0 `fmi3FreeInstance`.
        ///
        /// # Safety
        /// Pointers as the FMI 3.0 standard requires.
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn fmi3FreeInstance(c: $crate::fmi3::abi::Fmi3Instance) {
            unsafe { $crate::fmi3::abi::free_instance::<$m>(c) }
        }

        $crate::__export_fmi3_impl!(@rows $m,
            $crate::fmi3::abi::Fmi3Instance,
            $crate::fmi3::abi::Boolean3,
            $crate::fmi3::abi::String3,
            $crate::fmi3::abi::ValueReference3,
            $crate::fmi3::abi::FmuState3,
            $crate::fmi3::state::Func3
        );
    };

    // The rows, with short names for the C types (I instance, B fmi3Boolean, S fmi3String,
    // V fmi3ValueReference, X fmi3FMUState, F the function enum).
    (@rows $m:ty, $I:ty, $B:ty, $S:ty, $V:ty, $X:ty, $F:ty) => {
        $crate::__export_fmi3_impl!(@shims $m;
            fmi3SetDebugLogging [""] (c: $I, on: $B, n: usize, cats: *const $S) => set_debug_logging(c, on, n, cats);
            fmi3EnterInitializationMode [""] (c: $I, tol_defined: $B, tol: f64, start: f64, stop_defined: $B, stop: f64)
                => enter_initialization_mode(c, tol_defined, tol, start, stop_defined, stop);
            fmi3ExitInitializationMode [""] (c: $I) => simple(c, <$F>::ExitInitializationMode);
            fmi3EnterEventMode [""] (c: $I) => simple(c, <$F>::EnterEventMode);
            fmi3Terminate [""] (c: $I) => simple(c, <$F>::Terminate);
            fmi3Reset [""] (c: $I) => simple(c, <$F>::Reset);
            fmi3EnterStepMode [""] (c: $I) => simple(c, <$F>::EnterStepMode);
            fmi3GetFloat64 [""] (c: $I, vr: *const $V, nvr: usize, v: *mut f64, n: usize) => get_float64(c, vr, nvr, v, n);
            fmi3GetInt32 [""] (c: $I, vr: *const $V, nvr: usize, v: *mut i32, n: usize) => get_int32(c, vr, nvr, v, n);
            fmi3GetBoolean [""] (c: $I, vr: *const $V, nvr: usize, v: *mut $B, n: usize) => get_boolean(c, vr, nvr, v, n);
            fmi3GetString [""] (c: $I, vr: *const $V, nvr: usize, v: *mut $S, n: usize) => get_string(c, vr, nvr, v, n);
            fmi3SetFloat64 [""] (c: $I, vr: *const $V, nvr: usize, v: *const f64, n: usize) => set_float64(c, vr, nvr, v, n);
            fmi3SetInt32 [""] (c: $I, vr: *const $V, nvr: usize, v: *const i32, n: usize) => set_int32(c, vr, nvr, v, n);
            fmi3SetBoolean [""] (c: $I, vr: *const $V, nvr: usize, v: *const $B, n: usize) => set_boolean(c, vr, nvr, v, n);
            fmi3SetString [""] (c: $I, vr: *const $V, nvr: usize, v: *const $S, n: usize) => set_string(c, vr, nvr, v, n);
        );
        $crate::__export_fmi3_impl!(@absent $m, $I, $V, $F;
            fmi3GetFloat32 GetFloat32 *mut f32 "Float32", fmi3GetInt8 GetInt8 *mut i8 "Int8",
            fmi3GetUInt8 GetUInt8 *mut u8 "UInt8", fmi3GetInt16 GetInt16 *mut i16 "Int16",
            fmi3GetUInt16 GetUInt16 *mut u16 "UInt16", fmi3GetUInt32 GetUInt32 *mut u32 "UInt32",
            fmi3GetInt64 GetInt64 *mut i64 "Int64", fmi3GetUInt64 GetUInt64 *mut u64 "UInt64",
            fmi3SetFloat32 SetFloat32 *const f32 "Float32", fmi3SetInt8 SetInt8 *const i8 "Int8",
            fmi3SetUInt8 SetUInt8 *const u8 "UInt8", fmi3SetInt16 SetInt16 *const i16 "Int16",
            fmi3SetUInt16 SetUInt16 *const u16 "UInt16", fmi3SetUInt32 SetUInt32 *const u32 "UInt32",
            fmi3SetInt64 SetInt64 *const i64 "Int64", fmi3SetUInt64 SetUInt64 *const u64 "UInt64"
        );
        $crate::__export_fmi3_impl!(@shims $m;
            fmi3GetBinary [" (no Binary variables)"] (c: $I, vr: *const $V, nvr: usize, _sizes: *mut usize, _v: *mut *const u8, n: usize)
                => absent_type(c, <$F>::GetBinary, "Binary", vr, nvr, n);
            fmi3SetBinary [" (no Binary variables)"] (c: $I, vr: *const $V, nvr: usize, _sizes: *const usize, _v: *const *const u8, n: usize)
                => absent_type(c, <$F>::SetBinary, "Binary", vr, nvr, n);
            fmi3GetClock [""] (c: $I, vr: *const $V, nvr: usize, v: *mut $B) => get_clock(c, vr, nvr, v);
            fmi3SetClock [""] (c: $I, vr: *const $V, nvr: usize, v: *const $B) => set_clock(c, vr, nvr, v);
            fmi3GetNumberOfVariableDependencies [" (not provided)"] (c: $I, _vr: $V, _n: *mut usize)
                => unsupported(c, <$F>::GetNumberOfVariableDependencies);
            fmi3GetVariableDependencies [" (not provided)"] (c: $I, _dependent: $V, _element_indices_of_dependent: *mut usize,
                _independents: *mut $V, _element_indices_of_independents: *mut usize, _kinds: *mut ::std::ffi::c_int, _n: usize)
                => unsupported(c, <$F>::GetVariableDependencies);
            fmi3GetFMUState [""] (c: $I, s: *mut $X) => get_fmu_state(c, s);
            fmi3SetFMUState [""] (c: $I, s: $X) => set_fmu_state(c, s);
            fmi3FreeFMUState [""] (c: $I, s: *mut $X) => free_fmu_state(c, s);
            fmi3SerializedFMUStateSize [""] (c: $I, s: $X, size: *mut usize) => serialized_fmu_state_size(c, s, size);
            fmi3SerializeFMUState [""] (c: $I, s: $X, out: *mut u8, size: usize) => serialize_fmu_state(c, s, out, size);
            fmi3DeserializeFMUState [""] (c: $I, bytes: *const u8, size: usize, s: *mut $X) => deserialize_fmu_state(c, bytes, size, s);
            fmi3GetDirectionalDerivative [" (not provided)"] (c: $I, _unknowns: *const $V, _n_unknowns: usize, _knowns: *const $V,
                _n_knowns: usize, _seed: *const f64, _n_seed: usize, _sensitivity: *mut f64, _n_sensitivity: usize)
                => unsupported(c, <$F>::GetDirectionalDerivative);
            fmi3GetAdjointDerivative [" (not provided)"] (c: $I, _unknowns: *const $V, _n_unknowns: usize, _knowns: *const $V,
                _n_knowns: usize, _seed: *const f64, _n_seed: usize, _sensitivity: *mut f64, _n_sensitivity: usize)
                => unsupported(c, <$F>::GetAdjointDerivative);
            fmi3EnterConfigurationMode [" (not supported)"] (c: $I) => unsupported(c, <$F>::EnterConfigurationMode);
            fmi3ExitConfigurationMode [" (not supported)"] (c: $I) => unsupported(c, <$F>::ExitConfigurationMode);
            fmi3EvaluateDiscreteStates [" (not supported)"] (c: $I) => unsupported(c, <$F>::EvaluateDiscreteStates);
            fmi3EnterContinuousTimeMode [" (not supported)"] (c: $I) => unsupported(c, <$F>::EnterContinuousTimeMode);
            fmi3GetIntervalDecimal [""] (c: $I, vr: *const $V, nvr: usize, intervals: *mut f64, qualifiers: *mut ::std::ffi::c_int)
                => get_interval_decimal(c, vr, nvr, intervals, qualifiers);
            fmi3GetIntervalFraction [" (`supportsFraction = false`)"] (c: $I, _vr: *const $V, _nvr: usize, _counters: *mut u64,
                _resolutions: *mut u64, _qualifiers: *mut ::std::ffi::c_int) => fraction(c, <$F>::GetIntervalFraction);
            fmi3GetShiftDecimal [""] (c: $I, vr: *const $V, nvr: usize, shifts: *mut f64) => get_shift_decimal(c, vr, nvr, shifts);
            fmi3GetShiftFraction [" (`supportsFraction = false`)"] (c: $I, _vr: *const $V, _nvr: usize, _counters: *mut u64,
                _resolutions: *mut u64) => fraction(c, <$F>::GetShiftFraction);
            fmi3SetIntervalDecimal [" (only the model's own interval is accepted)"] (c: $I, vr: *const $V, nvr: usize, v: *const f64)
                => set_interval_or_shift(c, false, vr, nvr, v);
            fmi3SetIntervalFraction [" (`supportsFraction = false`)"] (c: $I, _vr: *const $V, _nvr: usize, _counters: *const u64,
                _resolutions: *const u64) => fraction(c, <$F>::SetIntervalFraction);
            fmi3SetShiftDecimal [" (only shift 0 is accepted)"] (c: $I, vr: *const $V, nvr: usize, v: *const f64)
                => set_interval_or_shift(c, true, vr, nvr, v);
            fmi3SetShiftFraction [" (`supportsFraction = false`)"] (c: $I, _vr: *const $V, _nvr: usize, _counters: *const u64,
                _resolutions: *const u64) => fraction(c, <$F>::SetShiftFraction);
            fmi3UpdateDiscreteStates [""] (c: $I, need_update: *mut $B, terminate: *mut $B, nominals_changed: *mut $B,
                values_changed: *mut $B, next_defined: *mut $B, next_time: *mut f64)
                => update_discrete_states(c, need_update, terminate, nominals_changed, values_changed, next_defined, next_time);
            fmi3CompletedIntegratorStep [" (Model Exchange: not supported)"] (c: $I, _no_set_prior: $B, _enter_event_mode: *mut $B,
                _terminate: *mut $B) => unsupported(c, <$F>::CompletedIntegratorStep);
            fmi3SetTime [" (Model Exchange: not supported)"] (c: $I, _time: f64) => unsupported(c, <$F>::SetTime);
            fmi3SetContinuousStates [" (Model Exchange: not supported)"] (c: $I, _x: *const f64, _n: usize)
                => unsupported(c, <$F>::SetContinuousStates);
            fmi3GetContinuousStateDerivatives [" (Model Exchange: not supported)"] (c: $I, _v: *mut f64, _n: usize)
                => unsupported(c, <$F>::GetContinuousStateDerivatives);
            fmi3GetEventIndicators [" (Model Exchange: not supported)"] (c: $I, _v: *mut f64, _n: usize)
                => unsupported(c, <$F>::GetEventIndicators);
            fmi3GetContinuousStates [" (Model Exchange: not supported)"] (c: $I, _v: *mut f64, _n: usize)
                => unsupported(c, <$F>::GetContinuousStates);
            fmi3GetNominalsOfContinuousStates [" (Model Exchange: not supported)"] (c: $I, _v: *mut f64, _n: usize)
                => unsupported(c, <$F>::GetNominalsOfContinuousStates);
            fmi3GetNumberOfEventIndicators [" (Model Exchange: not supported)"] (c: $I, _n: *mut usize)
                => unsupported(c, <$F>::GetNumberOfEventIndicators);
            fmi3GetNumberOfContinuousStates [" (Model Exchange: not supported)"] (c: $I, _n: *mut usize)
                => unsupported(c, <$F>::GetNumberOfContinuousStates);
            fmi3GetOutputDerivatives [" (not provided)"] (c: $I, _vr: *const $V, _nvr: usize, _orders: *const i32, _v: *mut f64, _n: usize)
                => unsupported(c, <$F>::GetOutputDerivatives);
            fmi3DoStep [""] (c: $I, t: f64, h: f64, no_set_prior: $B, event_handling_needed: *mut $B, terminate: *mut $B,
                early_return: *mut $B, last_successful_time: *mut f64)
                => do_step(c, t, h, no_set_prior, event_handling_needed, terminate, early_return, last_successful_time);
            fmi3ActivateModelPartition [""] (c: $I, clock: $V, t: f64) => activate_model_partition(c, clock, t);
        );
    };

    // A getter or setter of a type the FMU has no variable of (the values never touched).
    (@absent $m:ty, $I:ty, $V:ty, $F:ty; $($name:ident $f:ident *$p:tt $t:ident $tn:literal),*) => {
        $crate::__export_fmi3_impl!(@shims $m; $(
            $name [" (no ", $tn, " variables)"] (c: $I, vr: *const $V, nvr: usize, _v: *$p $t, n: usize)
                => absent_type(c, <$F>::$f, $tn, vr, nvr, n);
        )*);
    };

    // One `extern "C"` shim per row: `name "doc" (C parameters) => body(arguments);`.
    (@shims $m:ty; $($name:ident [$($doc:tt)*] ($($arg:ident: $t:ty),*) => $body:ident($($call:expr),*);)*) => {$(
        #[doc = concat!("FMI 3.0 `", stringify!($name), "`", $($doc)*, ".")]
        ///
        /// # Safety
        /// Pointers as the FMI 3.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(clippy::too_many_arguments)]
        pub unsafe extern "C" fn $name($($arg: $t),*) -> $crate::fmi3::abi::StatusCode3 {
            unsafe { $crate::fmi3::abi::$body::<$m>($($call),*) }
        }
    )*};
}
