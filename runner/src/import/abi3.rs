//! Every FMI 3.0 C call of the runner, and all of the importer's `unsafe` for FMI 3.0.
//!
//! [`Instance3`] loads the FMU's shared library (`Fmi3Binding` of the unpacked folder),
//! checks at instantiation that it exports every function called here (a missing one is
//! an error naming it, not a panic at its first call), instantiates it for
//! Co-Simulation with this module's logger callback ([`log_message3`]) and calls the
//! functions through their pointers. Every call returns the FMU's raw status;
//! [`super::instance`] checks it.
//!
//! The logger: the record's target is the message's category, its module `fmu` (as the
//! `fmi` crate's own callback), and it never panics (a NULL string reads as `NULL`, an
//! undefined status is logged as an error; the `fmi` crate's callback panics on both,
//! which would abort the process from inside the FMU's C code).

use std::ffi::{CStr, CString, c_char, c_void};

use fmi::fmi3::binding::{
    self, Fmi3Binding, fmi3Float64, fmi3Instance, fmi3Status, fmi3String, fmi3ValueReference,
};
use fmi::fmi3::import::Fmi3Import;
use fmi::traits::FmiImport;

type SetFloat64 = unsafe extern "C" fn(
    fmi3Instance,
    *const fmi3ValueReference,
    usize,
    *const fmi3Float64,
    usize,
) -> fmi3Status;
type GetFloat64 = unsafe extern "C" fn(
    fmi3Instance,
    *const fmi3ValueReference,
    usize,
    *mut fmi3Float64,
    usize,
) -> fmi3Status;
type DoStep = unsafe extern "C" fn(
    fmi3Instance,
    fmi3Float64,
    fmi3Float64,
    bool,
    *mut bool,
    *mut bool,
    *mut bool,
    *mut fmi3Float64,
) -> fmi3Status;

/// What [`Instance3::do_step`] returns besides the status.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct StepFlags {
    pub(crate) event_handling_needed: bool,
    pub(crate) terminate_simulation: bool,
    pub(crate) early_return: bool,
    pub(crate) last_successful_time: f64,
}

/// One FMI 3.0 Co-Simulation instance (freed with `fmi3FreeInstance` when dropped).
pub(crate) struct Instance3 {
    instance: fmi3Instance,
    set_float64_fn: SetFloat64,
    get_float64_fn: GetFloat64,
    do_step_fn: DoStep,
    // dropped after `instance` is freed (fields drop in order; `Drop` frees first)
    binding: Fmi3Binding,
}

impl Drop for Instance3 {
    fn drop(&mut self) {
        // SAFETY: `instance` came from this binding's fmi3InstantiateCoSimulation and is
        // freed once (fmi3FreeInstance was checked to be exported).
        unsafe { self.binding.fmi3FreeInstance(self.instance) }
    }
}

impl Instance3 {
    /// `fmi3InstantiateCoSimulation` (not visible, `loggingOn` as given, no event mode,
    /// no early return, no intermediate update) of the FMU `import` whose Co-Simulation
    /// `modelIdentifier` is `model_identifier`; `what` names the FMU in the messages.
    /// The resource path is the absolute path of the unpacked `resources` folder with a
    /// trailing separator, as FMI 3.0 (section 2.3.1) asks.
    pub(crate) fn instantiate(
        import: &Fmi3Import,
        model_identifier: &str,
        instance_name: &str,
        logging_on: bool,
        what: &str,
    ) -> Result<Self, String> {
        let failed = || format!("fmi3InstantiateCoSimulation of {what} failed");
        let binding = import
            .binding(model_identifier)
            .map_err(|e| format!("{}: {e}", failed()))?;
        let set_float64_fn = super::resolved("fmi3SetFloat64", &binding.fmi3SetFloat64)?;
        let get_float64_fn = super::resolved("fmi3GetFloat64", &binding.fmi3GetFloat64)?;
        let do_step_fn = super::resolved("fmi3DoStep", &binding.fmi3DoStep)?;
        super::require!(binding; fmi3InstantiateCoSimulation, fmi3FreeInstance, fmi3SetDebugLogging, fmi3EnterInitializationMode, fmi3ExitInitializationMode, fmi3SetInt32, fmi3SetBoolean, fmi3Terminate, fmi3Reset)?;
        let md = import.model_description();
        let cstr = |s: &str, what: &str| {
            CString::new(s).map_err(|_| format!("the {what} contains a NUL byte"))
        };
        let name = cstr(instance_name, "instance name")?;
        let token = cstr(&md.instantiation_token, "instantiationToken")?;
        let mut resources = import.canonical_resource_path_string();
        if !resources.ends_with(std::path::MAIN_SEPARATOR) {
            resources.push(std::path::MAIN_SEPARATOR);
        }
        let resources = cstr(&resources, "resource path")?;
        // SAFETY: valid C strings (the FMU copies those it keeps), no intermediate
        // variables, a logger callback that lives for the process.
        let instance = unsafe {
            binding.fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                resources.as_ptr(),
                false,
                logging_on,
                false,
                false,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                Some(log_message3),
                None,
            )
        };
        if instance.is_null() {
            return Err(format!(
                "{}: fmi3InstantiateCoSimulation returned NULL",
                failed()
            ));
        }
        Ok(Instance3 {
            instance,
            set_float64_fn,
            get_float64_fn,
            do_step_fn,
            binding,
        })
    }

    /// `fmi3SetDebugLogging(logging_on, categories)` (none: every category).
    pub(crate) fn set_debug_logging(
        &mut self,
        logging_on: bool,
        categories: &[&str],
    ) -> Result<fmi3Status, String> {
        let owned = categories
            .iter()
            .map(|c| {
                CString::new(*c).map_err(|_| format!("log category {c:?} contains a NUL byte"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let ptrs: Vec<fmi3String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: a live instance; `ptrs.len()` C strings that outlive the call.
        Ok(unsafe {
            self.binding
                .fmi3SetDebugLogging(self.instance, logging_on, ptrs.len(), ptrs.as_ptr())
        })
    }

    /// `fmi3EnterInitializationMode(tolerance undefined, start, stop)`.
    pub(crate) fn enter_initialization_mode(
        &mut self,
        start: f64,
        stop: Option<f64>,
    ) -> fmi3Status {
        // SAFETY: a live instance of this binding.
        unsafe {
            self.binding.fmi3EnterInitializationMode(
                self.instance,
                false,
                0.0,
                start,
                stop.is_some(),
                stop.unwrap_or(0.0),
            )
        }
    }

    /// `fmi3ExitInitializationMode`.
    pub(crate) fn exit_initialization_mode(&mut self) -> fmi3Status {
        // SAFETY: a live instance of this binding.
        unsafe { self.binding.fmi3ExitInitializationMode(self.instance) }
    }

    /// `fmi3SetFloat64` of the variables `vrs`, `values` holding all their elements.
    #[inline]
    pub(crate) fn set_float64(&mut self, vrs: &[u32], values: &[f64]) -> fmi3Status {
        // SAFETY: a live instance; the slices' own lengths.
        unsafe {
            (self.set_float64_fn)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        }
    }

    /// `fmi3GetFloat64` of the variables `vrs` into `out` (room for all their elements).
    #[inline]
    pub(crate) fn get_float64(&mut self, vrs: &[u32], out: &mut [f64]) -> fmi3Status {
        // SAFETY: a live instance; the slices' own lengths.
        unsafe {
            (self.get_float64_fn)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
                out.len(),
            )
        }
    }

    /// `fmi3SetInt32` of one scalar.
    pub(crate) fn set_int32(&mut self, vr: u32, v: i32) -> fmi3Status {
        // SAFETY: a live instance; one value reference and one value.
        unsafe { self.binding.fmi3SetInt32(self.instance, &vr, 1, &v, 1) }
    }

    /// `fmi3SetBoolean` of one scalar.
    pub(crate) fn set_boolean(&mut self, vr: u32, v: bool) -> fmi3Status {
        // SAFETY: a live instance; one value reference and one value.
        unsafe { self.binding.fmi3SetBoolean(self.instance, &vr, 1, &v, 1) }
    }

    /// `fmi3DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)` and the flags it
    /// returned.
    #[inline]
    pub(crate) fn do_step(&mut self, t: f64, h: f64) -> (fmi3Status, StepFlags) {
        let mut f = StepFlags {
            last_successful_time: t,
            ..StepFlags::default()
        };
        // SAFETY: a live instance; four places for the results.
        let s = unsafe {
            (self.do_step_fn)(
                self.instance,
                t,
                h,
                true,
                &mut f.event_handling_needed,
                &mut f.terminate_simulation,
                &mut f.early_return,
                &mut f.last_successful_time,
            )
        };
        (s, f)
    }

    /// `fmi3Terminate`.
    pub(crate) fn terminate(&mut self) -> fmi3Status {
        // SAFETY: a live instance of this binding.
        unsafe { self.binding.fmi3Terminate(self.instance) }
    }

    /// `fmi3Reset`: back to the state right after instantiation.
    pub(crate) fn reset(&mut self) -> fmi3Status {
        // SAFETY: a live instance of this binding.
        unsafe { self.binding.fmi3Reset(self.instance) }
    }
}

/// The text of a C string from the FMU, `NULL` for a null pointer, lossy for invalid
/// UTF-8.
///
/// # Safety
/// `s` is null or a NUL-terminated string that lives for the call.
unsafe fn text<'a>(s: *const c_char) -> std::borrow::Cow<'a, str> {
    if s.is_null() {
        return "NULL".into();
    }
    // SAFETY: the caller's contract
    unsafe { CStr::from_ptr(s) }.to_string_lossy()
}

/// `fmi3LogMessageCallback`: one record to the `log` facade.
///
/// # Safety
/// Called by the FMU with NUL-terminated strings (or null pointers) that live for the
/// call, as FMI 3.0 requires.
unsafe extern "C" fn log_message3(
    _environment: *mut c_void,
    status: binding::fmi3Status,
    category: binding::fmi3String,
    message: binding::fmi3String,
) {
    let level = match status {
        binding::fmi3Status_fmi3OK => log::Level::Info,
        binding::fmi3Status_fmi3Warning | binding::fmi3Status_fmi3Discard => log::Level::Warn,
        _ => log::Level::Error,
    };
    // a panic must not unwind into the FMU (it would abort the process): the backends
    // do not panic, and anything that still does is dropped here
    let _ = std::panic::catch_unwind(|| {
        // SAFETY: the FMU's strings, valid for the call (the contract above)
        let (category, message) = unsafe { (text(category), text(message)) };
        log::logger().log(
            &log::Record::builder()
                .args(format_args!("{message}"))
                .level(level)
                .module_path(Some("fmu"))
                .target(&category)
                .build(),
        );
    });
}

#[cfg(test)]
mod tests {
    use super::log_message3;

    /// NULL strings and an undefined status (which the `fmi` crate's own callback
    /// panics on, from inside the FMU's C code) are logged, not a panic.
    #[test]
    fn logger_callback_takes_anything() {
        // SAFETY: null pointers and a static C string are what the callback accepts
        unsafe {
            log_message3(std::ptr::null_mut(), 99, std::ptr::null(), std::ptr::null());
            log_message3(
                std::ptr::null_mut(),
                3,
                c"logStatusError".as_ptr(),
                std::ptr::null(),
            );
            log_message3(
                std::ptr::null_mut(),
                0,
                std::ptr::null(),
                c"\xff not UTF-8".as_ptr(),
            );
        }
    }
}
