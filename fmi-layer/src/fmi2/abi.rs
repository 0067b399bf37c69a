//! The C ABI of FMI 2.0 co-simulation: the C types, the generic shim bodies,
//! and the [`export_fmi2!`](crate::export_fmi2) macro that exports them.
//!
//! **All `unsafe` code of FMI 2.0 lives in this file and in the boundary both versions
//! share (`crate::shared::abi`).** Every shim:
//!
//! 1. refuses a NULL (or foreign, see below) `fmi2Component` with `fmi2Error`
//!    without touching memory;
//! 2. runs its whole body inside [`std::panic::catch_unwind`]: a panic never
//!    crosses the C ABI; it is logged (`fmi2Fatal`, category `logStatusFatal`),
//!    the instance goes to state `Fatal`, and the call returns `fmi2Fatal`;
//! 3. checks the allowed-state mask of the function ([`super::state::Func::mask`]);
//! 4. turns raw pointers into slices / options (`nvr > 0` with a NULL array is
//!    reported as `fmi2Error`; `nvr == 0` never dereferences anything);
//! 5. calls the safe generic code (`Instance<M>`).
//!
//! Steps 1, 2 and the FMU-state functions are the shared boundary's; the shims here
//! only convert FMI 2.0's arguments.
//!
//! # What cannot be checked
//! - A dangling or random `fmi2Component` or `fmi2FMUstate`: instances and FMU
//!   states carry a magic word (derived from the model identifier) that is
//!   checked before use, which catches NULL, pointers of another model and
//!   simple mix-ups, but reading through a wild pointer is undefined behaviour
//!   in itself. In particular a double `fmi2FreeInstance` / `fmi2FreeFMUstate`
//!   cannot be detected in general (the magic word is cleared on free, which
//!   catches it only while the freed memory has not been reused).
//! - An FMU state created by *another instance* of the same model is refused
//!   (each state records the id of the instance that created it).
//! - Arrays shorter than `nvr`, strings without a terminating NUL: the host's contract.
//! - Calls on one instance from several threads at once (forbidden by the standard).

use std::ffi::{CStr, c_char, c_int, c_uint, c_void};
use std::panic::catch_unwind;

use super::instance::{Instance, InstantiateArgs};
use super::state::{Func, Status};
use crate::logger::{Level, Sink};
use crate::model::Model;
use crate::shared::abi::{self as shared, c_str, c_strs, slice, slice_mut, utf8_strs};

/// `fmi2Component`: the opaque instance pointer.
pub type Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the host's opaque pointer passed back to callbacks.
pub type ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: the opaque FMU-state pointer.
pub type FmuState = *mut c_void;
/// `fmi2Real`.
pub type Real = f64;
/// `fmi2Integer`.
pub type Integer = c_int;
/// `fmi2Boolean` (`fmi2True` = 1, `fmi2False` = 0).
pub type Boolean = c_int;
/// `fmi2String`.
pub type FmiString = *const c_char;
/// `fmi2Byte`.
pub type Byte = c_char;
/// `fmi2ValueReference`.
pub type ValueReference = c_uint;
/// `fmi2Status` as returned over the ABI (see [`Status`]).
pub type StatusCode = c_int;
/// `fmi2Type`: `fmi2ModelExchange` = 0, `fmi2CoSimulation` = 1.
pub type FmuType = c_int;
/// `fmi2StatusKind`: `fmi2DoStepStatus` = 0, `fmi2PendingStatus` = 1,
/// `fmi2LastSuccessfulTime` = 2, `fmi2Terminated` = 3.
pub type StatusKind = c_int;

/// `fmi2CoSimulation`.
pub const FMI2_CO_SIMULATION: FmuType = 1;
/// `fmi2ModelExchange`.
pub const FMI2_MODEL_EXCHANGE: FmuType = 0;

/// `fmi2CallbackLogger`: `(env, instanceName, status, category, message, ...)`,
/// `message` being a printf format. The layer always passes `"%s"` as the
/// format and the message as the single variadic argument.
pub type CallbackLogger =
    unsafe extern "C" fn(ComponentEnvironment, FmiString, StatusCode, FmiString, FmiString, ...);
/// `fmi2CallbackAllocateMemory`: `(nobj, size) -> void*` (checked for presence, never used:
/// the layer allocates with Rust's global allocator).
pub type CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
/// `fmi2CallbackFreeMemory` (checked for presence, never used).
pub type CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
/// `fmi2StepFinished` (unused: the slave is synchronous).
pub type StepFinished = unsafe extern "C" fn(ComponentEnvironment, StatusCode);

/// `fmi2CallbackFunctions`. NULL function pointers are represented by `None`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct CallbackFunctions {
    /// May be NULL (then nothing is logged).
    pub logger: Option<CallbackLogger>,
    /// Required by the standard.
    pub allocate_memory: Option<CallbackAllocateMemory>,
    /// Required by the standard.
    pub free_memory: Option<CallbackFreeMemory>,
    /// May be NULL.
    pub step_finished: Option<StepFinished>,
    /// Passed back as first argument of `logger`.
    pub component_environment: ComponentEnvironment,
}

/// The host's logger callback and environment; the only place it is called.
#[derive(Clone, Copy)]
pub(crate) struct RawLogger {
    callback: Option<CallbackLogger>,
    env: ComponentEnvironment,
}

impl Sink for RawLogger {
    fn present(&self) -> bool {
        self.callback.is_some()
    }

    /// Call the host's logger with `"%s"` as format and `message` as argument.
    fn emit(&self, name: &CStr, level: Level, category: &CStr, message: &CStr) {
        let status = match level {
            Level::Ok => Status::Ok,
            Level::Warning => Status::Warning,
            Level::Error => Status::Error,
            Level::Fatal => Status::Fatal,
        };
        if let Some(cb) = self.callback {
            // SAFETY: `cb` is the host's fmi2CallbackLogger, called with the
            // environment it gave us and valid NUL-terminated strings; the
            // format "%s" consumes exactly the one `char*` vararg passed.
            unsafe {
                cb(
                    self.env,
                    name.as_ptr(),
                    status as StatusCode,
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    message.as_ptr(),
                )
            }
        }
    }
}

/// [`shared::with_instance`] for the FMI 2.0 instance of `M`.
///
/// # Safety
/// `c` is NULL or a live `fmi2Component` of `M`.
#[inline]
unsafe fn with_instance<M: Model>(
    c: Component,
    func: Func,
    body: impl FnOnce(&mut Instance<M>) -> Status,
) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe { shared::with_instance::<Instance<M>>(c, func, body) }
}

// ------------------------------------------------------------------ shim bodies
//
// Each function below is the body of one exported fmi2 function; see the
// FMI 2.0 standard for the meaning of the arguments. All are `unsafe` because
// they trust the host's pointers as the standard requires.

/// `fmi2GetTypesPlatform`: `"default"`.
pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`: `"2.0"`.
pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2Instantiate`.
///
/// # Safety
/// The pointers follow the FMI 2.0 contract (NULL or valid).
pub unsafe fn instantiate<M: Model>(
    instance_name: FmiString,
    fmu_type: FmuType,
    guid: FmiString,
    resource_location: FmiString,
    functions: *const CallbackFunctions,
    _visible: Boolean,
    logging_on: Boolean,
) -> Component {
    let r = catch_unwind(|| {
        // SAFETY: the host's contract.
        let functions = unsafe { functions.as_ref() }.copied();
        let raw = RawLogger {
            callback: functions.and_then(|f| f.logger),
            env: functions.map_or(std::ptr::null_mut(), |f| f.component_environment),
        };
        // SAFETY: the host's contract.
        let (name, guid, res) =
            unsafe { (c_str(instance_name), c_str(guid), c_str(resource_location)) };
        let args = InstantiateArgs {
            instance_name: name.and_then(|s| s.to_str().ok()),
            fmu_type,
            guid: guid.and_then(|s| s.to_str().ok()),
            resource_location: res,
            have_functions: functions.is_some(),
            logging_on: logging_on != 0,
        };
        shared::into_handle(Instance::<M>::instantiate(args, raw))
    });
    r.unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`: NULL is a no-op; accepted in every state.
///
/// # Safety
/// `c` is NULL or a live instance of `M` (a double free cannot be detected in general).
pub unsafe fn free_instance<M: Model>(c: Component) {
    // SAFETY: forwarded contract.
    unsafe { shared::free_instance::<Instance<M>>(c) }
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn set_debug_logging<M: Model>(
    c: Component,
    logging_on: Boolean,
    n: usize,
    categories: *const FmiString,
) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func::SetDebugLogging, |i| {
            let cats = utf8_strs(categories, n);
            i.set_debug_logging(logging_on != 0, n, cats.as_deref())
        })
    }
}

/// `fmi2SetupExperiment` (the tolerance is ignored).
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn setup_experiment<M: Model>(
    c: Component,
    _tolerance_defined: Boolean,
    _tolerance: Real,
    start_time: Real,
    stop_time_defined: Boolean,
    stop_time: Real,
) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func::SetupExperiment, |i| {
            i.setup_experiment(start_time, stop_time_defined != 0, stop_time)
        })
    }
}

/// The functions that take only the instance, each calling one method.
macro_rules! simple {
    ($($(#[$doc:meta])* $name:ident $func:ident $method:ident;)*) => {$(
        $(#[$doc])*
        ///
        /// # Safety
        /// FMI 2.0 pointer contract.
        pub unsafe fn $name<M: Model>(c: Component) -> StatusCode {
            // SAFETY: forwarded contract.
            unsafe { with_instance::<M>(c, Func::$func, |i| i.$method()) }
        }
    )*};
}

simple! {
    /// `fmi2EnterInitializationMode`.
    enter_initialization_mode EnterInitializationMode enter_initialization_mode;
    /// `fmi2ExitInitializationMode`.
    exit_initialization_mode ExitInitializationMode exit_initialization_mode;
    /// `fmi2Terminate`.
    terminate Terminate terminate;
    /// `fmi2Reset`.
    reset Reset reset;
}

/// The getters and setters, one per base type: `(vr, nvr, value)` turned into slices.
macro_rules! get_set {
    ($($(#[$attr:meta])* $name:ident $func:ident $ptr:tt $slice:ident $t:ty;)*) => {$(
        $(#[$attr])*
        ///
        /// # Safety
        /// FMI 2.0 pointer contract.
        pub unsafe fn $name<M: Model>(
            c: Component,
            vr: *const ValueReference,
            n: usize,
            value: *$ptr $t,
        ) -> StatusCode {
            // SAFETY: forwarded contract.
            unsafe {
                with_instance::<M>(c, Func::$func, |i| i.$name(slice(vr, n), $slice(value, n), n))
            }
        }
    )*};
}

get_set! {
    /// `fmi2GetReal`.
    #[inline]
    get_real GetReal mut slice_mut Real;
    /// `fmi2GetInteger`.
    get_integer GetInteger mut slice_mut Integer;
    /// `fmi2GetBoolean`.
    get_boolean GetBoolean mut slice_mut Boolean;
    /// `fmi2GetString`.
    get_string GetString mut slice_mut FmiString;
    /// `fmi2SetReal`.
    #[inline]
    set_real SetReal const slice Real;
    /// `fmi2SetInteger`.
    set_integer SetInteger const slice Integer;
    /// `fmi2SetBoolean`.
    set_boolean SetBoolean const slice Boolean;
}

/// `fmi2SetString`.
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn set_string<M: Model>(
    c: Component,
    vr: *const ValueReference,
    n: usize,
    value: *const FmiString,
) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func::SetString, |i| {
            let vals = c_strs(value, n);
            i.set_string(slice(vr, n), vals.as_deref(), n)
        })
    }
}

/// Not an FMI function: the bytes `fmi2SerializeFMUstate` would write for the state
/// `fmi2GetFMUstate` would get now but the last four (the CRC-32 of the others), in
/// `out`, and the status `fmi2GetFMUstate` would return, without creating the state (no
/// copy of the model, no handle, no checksum). For test hosts that compare the whole
/// instance state after every call (the fuzzers' oracle); `fmi-layer/tests/behaviour.rs`
/// checks it against the three calls.
///
/// # Safety
/// FMI 2.0 pointer contract for `c`.
pub unsafe fn current_state<M: Model>(c: Component, out: &mut Vec<u8>) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe { shared::current_state::<Instance<M>>(c, Func::GetFMUstate, out) }
}

/// `fmi2GetFMUstate`: a new state if `*state` is NULL, else `*state` is overwritten.
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn get_fmu_state<M: Model>(c: Component, state: *mut FmuState) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe { shared::get_fmu_state::<Instance<M>>(c, Func::GetFMUstate, state) }
}

/// `fmi2SetFMUstate`.
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn set_fmu_state<M: Model>(c: Component, state: FmuState) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe { shared::set_fmu_state::<Instance<M>>(c, Func::SetFMUstate, state) }
}

/// `fmi2FreeFMUstate`: `*state` NULL is a no-op; sets `*state` to NULL.
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn free_fmu_state<M: Model>(c: Component, state: *mut FmuState) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe { shared::free_fmu_state::<Instance<M>>(c, Func::FreeFMUstate, state) }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: Component,
    state: FmuState,
    size: *mut usize,
) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe {
        shared::serialized_fmu_state_size::<Instance<M>>(
            c,
            Func::SerializedFMUstateSize,
            state,
            size,
        )
    }
}

/// `fmi2SerializeFMUstate`: `size` must be what `fmi2SerializedFMUstateSize` returned.
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: Component,
    state: FmuState,
    bytes: *mut Byte,
    size: usize,
) -> StatusCode {
    let (f, bytes) = (Func::SerializeFMUstate, bytes.cast::<u8>());
    // SAFETY: forwarded contract.
    unsafe { shared::serialize_fmu_state::<Instance<M>>(c, f, state, bytes, size) }
}

/// `fmi2DeSerializeFMUstate`: on any error nothing is allocated and `*state` is unchanged.
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: Component,
    bytes: *const Byte,
    size: usize,
    state: *mut FmuState,
) -> StatusCode {
    let (f, bytes) = (Func::DeSerializeFMUstate, bytes.cast::<u8>());
    // SAFETY: forwarded contract.
    unsafe { shared::deserialize_fmu_state::<Instance<M>>(c, f, bytes, size, state) }
}

/// The functions this FMU does not provide: `fmi2Error` with the reason.
macro_rules! not_provided {
    ($($(#[$doc:meta])* $name:ident $func:ident $why:literal;)*) => {$(
        $(#[$doc])*
        ///
        /// # Safety
        /// FMI 2.0 pointer contract.
        pub unsafe fn $name<M: Model>(c: Component) -> StatusCode {
            // SAFETY: forwarded contract.
            unsafe { with_instance::<M>(c, Func::$func, |i| i.fail(Func::$func, $why)) }
        }
    )*};
}

not_provided! {
    /// `fmi2GetDirectionalDerivative`: not provided.
    get_directional_derivative GetDirectionalDerivative
        "not provided by this FMU (providesDirectionalDerivative = false)";
    /// `fmi2SetRealInputDerivatives`: not provided.
    set_real_input_derivatives SetRealInputDerivatives
        "not provided by this FMU (canInterpolateInputs = false)";
    /// `fmi2GetRealOutputDerivatives`: not provided.
    get_real_output_derivatives GetRealOutputDerivatives
        "not provided by this FMU (maxOutputDerivativeOrder = 0)";
}

/// `fmi2DoStep` (`noSetFMUStatePriorToCurrentPoint` is ignored).
///
/// # Safety
/// FMI 2.0 pointer contract.
#[inline]
pub unsafe fn do_step<M: Model>(
    c: Component,
    current_communication_point: Real,
    communication_step_size: Real,
    _no_set_fmu_state_prior_to_current_point: Boolean,
) -> StatusCode {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<M>(c, Func::DoStep, |i| {
            i.do_step(current_communication_point, communication_step_size)
        })
    }
}

/// `fmi2CancelStep`: always `fmi2Error` (the slave is synchronous).
///
/// # Safety
/// FMI 2.0 pointer contract.
pub unsafe fn cancel_step<M: Model>(c: Component) -> StatusCode {
    // SAFETY: forwarded contract (the mask of CancelStep is empty: always refused, logged).
    unsafe { with_instance::<M>(c, Func::CancelStep, |_| Status::Error) }
}

/// The status getters: `value` must not be NULL; the instance answers from `kind`.
macro_rules! status {
    ($($(#[$doc:meta])* $name:ident $func:ident $t:ty, |$i:ident, $kind:ident, $v:ident| $body:expr;)*) => {$(
        $(#[$doc])*
        ///
        /// # Safety
        /// FMI 2.0 pointer contract.
        pub unsafe fn $name<M: Model>(c: Component, kind: StatusKind, value: *mut $t) -> StatusCode {
            // SAFETY: forwarded contract.
            unsafe {
                with_instance::<M>(c, Func::$func, |$i| match value.as_mut() {
                    Some($v) => {
                        let $kind = kind;
                        $body
                    }
                    None => $i.fail(Func::$func, "value is NULL"),
                })
            }
        }
    )*};
}

status! {
    /// `fmi2GetStatus`: `fmi2Discard` (nothing is pending).
    get_status GetStatus StatusCode, |i, kind, _v| i.get_status(kind);
    /// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` → the model time; others `fmi2Discard`.
    get_real_status GetRealStatus Real, |i, kind, v| i.get_real_status(kind, v);
    /// `fmi2GetIntegerStatus`: `fmi2Discard`.
    get_integer_status GetIntegerStatus Integer, |i, kind, _v| i.get_integer_status(kind);
    /// `fmi2GetBooleanStatus`: `fmi2Terminated` → false; others `fmi2Discard`.
    get_boolean_status GetBooleanStatus Boolean, |i, kind, v| i.get_boolean_status(kind, v);
    /// `fmi2GetStringStatus`: `fmi2Discard`.
    get_string_status GetStringStatus FmiString, |i, kind, _v| i.get_string_status(kind);
}

/// Export every function of the FMI 2.0 co-simulation API for one model type.
///
/// Invoke it once, at the top level of a `cdylib` crate:
///
/// ```ignore
/// fmi_layer::export_fmi2!(my_crate::MyModel);
/// ```
///
/// It defines `#[no_mangle] pub unsafe extern "C" fn fmi2Instantiate(...)` and
/// the 33 other functions as one-line shims forwarding to [`crate::fmi2::abi`].
/// The crate must be built with `panic = "unwind"` (the default) for the
/// panic guard to work. Only one invocation per linked binary (the symbol
/// names are fixed by the standard).
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        $crate::__export_fmi2_impl!($model);
    };
}

/// Implementation detail of [`export_fmi2!`].
#[doc(hidden)]
#[macro_export]
macro_rules! __export_fmi2_impl {
    ($m:ty) => {
        /// FMI 2.0 `fmi2GetTypesPlatform`.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
            $crate::fmi2::abi::get_types_platform()
        }

        /// FMI 2.0 `fmi2GetVersion`.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
            $crate::fmi2::abi::get_version()
        }

        /// FMI 2.0 `fmi2SetDebugLogging`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetDebugLogging(
            c: $crate::fmi2::abi::Component,
            logging_on: $crate::fmi2::abi::Boolean,
            n_categories: usize,
            categories: *const $crate::fmi2::abi::FmiString,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::set_debug_logging::<$m>(c, logging_on, n_categories, categories) }
        }

        /// FMI 2.0 `fmi2Instantiate`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2Instantiate(
            instance_name: $crate::fmi2::abi::FmiString,
            fmu_type: $crate::fmi2::abi::FmuType,
            fmu_guid: $crate::fmi2::abi::FmiString,
            fmu_resource_location: $crate::fmi2::abi::FmiString,
            functions: *const $crate::fmi2::abi::CallbackFunctions,
            visible: $crate::fmi2::abi::Boolean,
            logging_on: $crate::fmi2::abi::Boolean,
        ) -> $crate::fmi2::abi::Component {
            unsafe {
                $crate::fmi2::abi::instantiate::<$m>(
                    instance_name,
                    fmu_type,
                    fmu_guid,
                    fmu_resource_location,
                    functions,
                    visible,
                    logging_on,
                )
            }
        }

        /// FMI 2.0 `fmi2FreeInstance`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2FreeInstance(c: $crate::fmi2::abi::Component) {
            unsafe { $crate::fmi2::abi::free_instance::<$m>(c) }
        }

        /// FMI 2.0 `fmi2SetupExperiment`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetupExperiment(
            c: $crate::fmi2::abi::Component,
            tolerance_defined: $crate::fmi2::abi::Boolean,
            tolerance: $crate::fmi2::abi::Real,
            start_time: $crate::fmi2::abi::Real,
            stop_time_defined: $crate::fmi2::abi::Boolean,
            stop_time: $crate::fmi2::abi::Real,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe {
                $crate::fmi2::abi::setup_experiment::<$m>(
                    c,
                    tolerance_defined,
                    tolerance,
                    start_time,
                    stop_time_defined,
                    stop_time,
                )
            }
        }

        /// FMI 2.0 `fmi2EnterInitializationMode`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2EnterInitializationMode(
            c: $crate::fmi2::abi::Component,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::enter_initialization_mode::<$m>(c) }
        }

        /// FMI 2.0 `fmi2ExitInitializationMode`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2ExitInitializationMode(
            c: $crate::fmi2::abi::Component,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::exit_initialization_mode::<$m>(c) }
        }

        /// FMI 2.0 `fmi2Terminate`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2Terminate(c: $crate::fmi2::abi::Component) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::terminate::<$m>(c) }
        }

        /// FMI 2.0 `fmi2Reset`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2Reset(c: $crate::fmi2::abi::Component) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::reset::<$m>(c) }
        }

        $crate::__export_fmi2_impl!(@getset $m,
            fmi2GetReal get_real *mut $crate::fmi2::abi::Real,
            fmi2GetInteger get_integer *mut $crate::fmi2::abi::Integer,
            fmi2GetBoolean get_boolean *mut $crate::fmi2::abi::Boolean,
            fmi2GetString get_string *mut $crate::fmi2::abi::FmiString,
            fmi2SetReal set_real *const $crate::fmi2::abi::Real,
            fmi2SetInteger set_integer *const $crate::fmi2::abi::Integer,
            fmi2SetBoolean set_boolean *const $crate::fmi2::abi::Boolean,
            fmi2SetString set_string *const $crate::fmi2::abi::FmiString
        );

        /// FMI 2.0 `fmi2GetFMUstate`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetFMUstate(
            c: $crate::fmi2::abi::Component,
            state: *mut $crate::fmi2::abi::FmuState,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::get_fmu_state::<$m>(c, state) }
        }

        /// FMI 2.0 `fmi2SetFMUstate`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetFMUstate(
            c: $crate::fmi2::abi::Component,
            state: $crate::fmi2::abi::FmuState,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::set_fmu_state::<$m>(c, state) }
        }

        /// FMI 2.0 `fmi2FreeFMUstate`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2FreeFMUstate(
            c: $crate::fmi2::abi::Component,
            state: *mut $crate::fmi2::abi::FmuState,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::free_fmu_state::<$m>(c, state) }
        }

        /// FMI 2.0 `fmi2SerializedFMUstateSize`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
            c: $crate::fmi2::abi::Component,
            state: $crate::fmi2::abi::FmuState,
            size: *mut usize,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::serialized_fmu_state_size::<$m>(c, state, size) }
        }

        /// FMI 2.0 `fmi2SerializeFMUstate`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SerializeFMUstate(
            c: $crate::fmi2::abi::Component,
            state: $crate::fmi2::abi::FmuState,
            bytes: *mut $crate::fmi2::abi::Byte,
            size: usize,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::serialize_fmu_state::<$m>(c, state, bytes, size) }
        }

        /// FMI 2.0 `fmi2DeSerializeFMUstate`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
            c: $crate::fmi2::abi::Component,
            bytes: *const $crate::fmi2::abi::Byte,
            size: usize,
            state: *mut $crate::fmi2::abi::FmuState,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::deserialize_fmu_state::<$m>(c, bytes, size, state) }
        }

        /// FMI 2.0 `fmi2GetDirectionalDerivative` (not provided: fmi2Error).
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
            c: $crate::fmi2::abi::Component,
            _unknown: *const $crate::fmi2::abi::ValueReference,
            _n_unknown: usize,
            _known: *const $crate::fmi2::abi::ValueReference,
            _n_known: usize,
            _dv_known: *const $crate::fmi2::abi::Real,
            _dv_unknown: *mut $crate::fmi2::abi::Real,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::get_directional_derivative::<$m>(c) }
        }

        /// FMI 2.0 `fmi2SetRealInputDerivatives` (not provided: fmi2Error).
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
            c: $crate::fmi2::abi::Component,
            _vr: *const $crate::fmi2::abi::ValueReference,
            _nvr: usize,
            _order: *const $crate::fmi2::abi::Integer,
            _value: *const $crate::fmi2::abi::Real,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::set_real_input_derivatives::<$m>(c) }
        }

        /// FMI 2.0 `fmi2GetRealOutputDerivatives` (not provided: fmi2Error).
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
            c: $crate::fmi2::abi::Component,
            _vr: *const $crate::fmi2::abi::ValueReference,
            _nvr: usize,
            _order: *const $crate::fmi2::abi::Integer,
            _value: *mut $crate::fmi2::abi::Real,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::get_real_output_derivatives::<$m>(c) }
        }

        /// FMI 2.0 `fmi2DoStep`.
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2DoStep(
            c: $crate::fmi2::abi::Component,
            current_communication_point: $crate::fmi2::abi::Real,
            communication_step_size: $crate::fmi2::abi::Real,
            no_set_fmu_state_prior_to_current_point: $crate::fmi2::abi::Boolean,
        ) -> $crate::fmi2::abi::StatusCode {
            unsafe {
                $crate::fmi2::abi::do_step::<$m>(
                    c,
                    current_communication_point,
                    communication_step_size,
                    no_set_fmu_state_prior_to_current_point,
                )
            }
        }

        /// FMI 2.0 `fmi2CancelStep` (synchronous slave: fmi2Error).
        ///
        /// # Safety
        /// Pointers as the FMI 2.0 standard requires.
        #[unsafe(no_mangle)]
        #[allow(non_snake_case)]
        pub unsafe extern "C" fn fmi2CancelStep(c: $crate::fmi2::abi::Component) -> $crate::fmi2::abi::StatusCode {
            unsafe { $crate::fmi2::abi::cancel_step::<$m>(c) }
        }

        $crate::__export_fmi2_impl!(@status $m,
            fmi2GetStatus get_status $crate::fmi2::abi::StatusCode,
            fmi2GetRealStatus get_real_status $crate::fmi2::abi::Real,
            fmi2GetIntegerStatus get_integer_status $crate::fmi2::abi::Integer,
            fmi2GetBooleanStatus get_boolean_status $crate::fmi2::abi::Boolean,
            fmi2GetStringStatus get_string_status $crate::fmi2::abi::FmiString
        );
    };

    (@getset $m:ty, $($name:ident $body:ident $arr:ty),*) => {
        $(
            #[doc = concat!("FMI 2.0 `", stringify!($name), "`.")]
            ///
            /// # Safety
            /// Pointers as the FMI 2.0 standard requires.
            #[unsafe(no_mangle)]
            #[allow(non_snake_case)]
            pub unsafe extern "C" fn $name(
                c: $crate::fmi2::abi::Component,
                vr: *const $crate::fmi2::abi::ValueReference,
                nvr: usize,
                value: $arr,
            ) -> $crate::fmi2::abi::StatusCode {
                unsafe { $crate::fmi2::abi::$body::<$m>(c, vr, nvr, value) }
            }
        )*
    };

    (@status $m:ty, $($name:ident $body:ident $out:ty),*) => {
        $(
            #[doc = concat!("FMI 2.0 `", stringify!($name), "`.")]
            ///
            /// # Safety
            /// Pointers as the FMI 2.0 standard requires.
            #[unsafe(no_mangle)]
            #[allow(non_snake_case)]
            pub unsafe extern "C" fn $name(
                c: $crate::fmi2::abi::Component,
                kind: $crate::fmi2::abi::StatusKind,
                value: *mut $out,
            ) -> $crate::fmi2::abi::StatusCode {
                unsafe { $crate::fmi2::abi::$body::<$m>(c, kind, value) }
            }
        )*
    };
}
