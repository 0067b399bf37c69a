//! Every FMI 2.0 C call of the runner, and all of the importer's `unsafe` for FMI 2.0.
//!
//! [`Instance2`] loads the FMU's shared library (`Fmi2Binding` of the unpacked folder,
//! as the `fmi` crate does), checks at instantiation that it exports every function
//! called here (a missing one is an error naming it, not a panic at its first call),
//! instantiates it with the `fmi` crate's callbacks (its C logger formats the message
//! and forwards it to the `log` facade, [`super::messages`]), and calls the functions
//! through their pointers: no per-call lookup, status conversion or slice check. Every
//! call returns the FMU's raw status; [`super::instance`] checks it.

use std::ffi::CString;

use fmi::fmi2::CallbackFunctions;
use fmi::fmi2::binding::{
    self, Fmi2Binding, fmi2Component, fmi2FMUstate, fmi2Real, fmi2Status, fmi2ValueReference,
};
use fmi::fmi2::import::Fmi2Import;
use fmi::traits::FmiImport;

type SetReal = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *const fmi2Real,
) -> fmi2Status;
type GetReal = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *mut fmi2Real,
) -> fmi2Status;
type DoStep = unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, i32) -> fmi2Status;

/// One FMI 2.0 co-simulation instance (freed with `fmi2FreeInstance` when dropped,
/// after its saved FMU states).
pub(crate) struct Instance2 {
    component: fmi2Component,
    set_real_fn: SetReal,
    get_real_fn: GetReal,
    do_step_fn: DoStep,
    states: Vec<fmi2FMUstate>,
    // dropped after `component` is freed (fields drop in order; `Drop` frees first)
    binding: Fmi2Binding,
    _callbacks: Box<CallbackFunctions>,
}

impl Drop for Instance2 {
    fn drop(&mut self) {
        // SAFETY: `component` came from this binding's fmi2Instantiate and is freed once,
        // its states before it (fmi2FreeFMUstate and fmi2FreeInstance were checked to
        // be exported at instantiation).
        unsafe {
            for s in &mut self.states {
                self.binding.fmi2FreeFMUstate(self.component, s);
            }
            self.binding.fmi2FreeInstance(self.component);
        }
    }
}

impl Instance2 {
    /// `fmi2Instantiate` (co-simulation, not visible, logging off) of the FMU `import`
    /// whose co-simulation `modelIdentifier` is `model_identifier`; `what` names the
    /// FMU in the messages.
    pub(crate) fn instantiate(
        import: &Fmi2Import,
        model_identifier: &str,
        instance_name: &str,
        what: &str,
    ) -> Result<Self, String> {
        let md = import.model_description();
        let failed = || format!("fmi2Instantiate of {what} failed");
        let binding = import
            .binding(model_identifier)
            .map_err(|e| format!("{}: {e}", failed()))?;
        let set_real_fn = super::resolved("fmi2SetReal", &binding.fmi2SetReal)?;
        let get_real_fn = super::resolved("fmi2GetReal", &binding.fmi2GetReal)?;
        let do_step_fn = super::resolved("fmi2DoStep", &binding.fmi2DoStep)?;
        super::require!(binding; fmi2Instantiate, fmi2FreeInstance, fmi2SetupExperiment, fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2SetInteger, fmi2SetBoolean, fmi2Terminate, fmi2Reset, fmi2FreeFMUstate)?;
        let callbacks = Box::<CallbackFunctions>::default();
        let cstr = |s: &str, what: &str| {
            CString::new(s).map_err(|_| format!("the {what} contains a NUL byte"))
        };
        let name = cstr(instance_name, "instance name")?;
        let guid = cstr(&md.guid, "guid")?;
        let resources = cstr(&import.canonical_resource_path_string(), "resource path")?;
        // SAFETY: valid C strings and callbacks that live as long as the instance
        // (boxed, moved into it); the FMU copies the strings it keeps.
        let component = unsafe {
            binding.fmi2Instantiate(
                name.as_ptr(),
                binding::fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                resources.as_ptr(),
                (&*callbacks as *const CallbackFunctions).cast(),
                0,
                0,
            )
        };
        if component.is_null() {
            return Err(format!("{}: fmi2Instantiate returned NULL", failed()));
        }
        Ok(Instance2 {
            component,
            set_real_fn,
            get_real_fn,
            do_step_fn,
            states: Vec::new(),
            binding,
            _callbacks: callbacks,
        })
    }

    /// `fmi2SetupExperiment(tolerance undefined, start, stop)`.
    pub(crate) fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> fmi2Status {
        // SAFETY: a live component of this binding.
        unsafe {
            self.binding.fmi2SetupExperiment(
                self.component,
                0,
                0.0,
                start,
                i32::from(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        }
    }

    /// `fmi2EnterInitializationMode`.
    pub(crate) fn enter_initialization_mode(&mut self) -> fmi2Status {
        // SAFETY: a live component of this binding.
        unsafe { self.binding.fmi2EnterInitializationMode(self.component) }
    }

    /// `fmi2ExitInitializationMode`.
    pub(crate) fn exit_initialization_mode(&mut self) -> fmi2Status {
        // SAFETY: a live component of this binding.
        unsafe { self.binding.fmi2ExitInitializationMode(self.component) }
    }

    /// `fmi2SetReal` of `vrs.len()` values (the caller checked the lengths).
    #[inline]
    pub(crate) fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> fmi2Status {
        debug_assert_eq!(vrs.len(), values.len());
        let n = vrs.len().min(values.len());
        // SAFETY: a live component; `n` references and as many values.
        unsafe { (self.set_real_fn)(self.component, vrs.as_ptr(), n, values.as_ptr()) }
    }

    /// `fmi2GetReal` of `vrs.len()` values (the caller checked the lengths).
    #[inline]
    pub(crate) fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> fmi2Status {
        debug_assert_eq!(vrs.len(), out.len());
        let n = vrs.len().min(out.len());
        // SAFETY: a live component; `n` references and room for as many values.
        unsafe { (self.get_real_fn)(self.component, vrs.as_ptr(), n, out.as_mut_ptr()) }
    }

    /// `fmi2SetInteger` of one value.
    pub(crate) fn set_integer(&mut self, vr: u32, v: i32) -> fmi2Status {
        // SAFETY: a live component; one value reference and one value.
        unsafe { self.binding.fmi2SetInteger(self.component, &vr, 1, &v) }
    }

    /// `fmi2SetBoolean` of one value.
    pub(crate) fn set_boolean(&mut self, vr: u32, v: bool) -> fmi2Status {
        let b = i32::from(v);
        // SAFETY: a live component; one value reference and one value.
        unsafe { self.binding.fmi2SetBoolean(self.component, &vr, 1, &b) }
    }

    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)`.
    #[inline]
    pub(crate) fn do_step(&mut self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: a live component of this binding.
        unsafe { (self.do_step_fn)(self.component, t, h, 1) }
    }

    /// `fmi2Terminate`.
    pub(crate) fn terminate(&mut self) -> fmi2Status {
        // SAFETY: a live component of this binding.
        unsafe { self.binding.fmi2Terminate(self.component) }
    }

    /// `fmi2Reset`: back to the state right after `fmi2Instantiate`.
    pub(crate) fn reset(&mut self) -> fmi2Status {
        // SAFETY: a live component of this binding.
        unsafe { self.binding.fmi2Reset(self.component) }
    }

    /// `fmi2GetFMUstate` into `slot` (an index of this instance's states): a new state
    /// when `slot` is `None`, else the one it names is overwritten (repeated saves
    /// allocate nothing new). The states are freed with the instance. An FMU without
    /// the function, or that returns `fmi2OK` and a NULL state, is an error.
    pub(crate) fn save_fmu_state(
        &mut self,
        slot: &mut Option<usize>,
    ) -> Result<fmi2Status, String> {
        super::require!(self.binding; fmi2GetFMUstate)?;
        match slot.and_then(|i| self.states.get_mut(i)) {
            Some(state) => {
                // SAFETY: a live component and a state it returned.
                Ok(unsafe { self.binding.fmi2GetFMUstate(self.component, state) })
            }
            None => {
                let mut state: fmi2FMUstate = std::ptr::null_mut();
                // SAFETY: a live component; NULL asks for a new state.
                let s = unsafe { self.binding.fmi2GetFMUstate(self.component, &mut state) };
                if s == binding::fmi2Status_fmi2OK {
                    if state.is_null() {
                        return Err("fmi2GetFMUstate returned fmi2OK and a NULL state".into());
                    }
                    self.states.push(state);
                    *slot = Some(self.states.len() - 1);
                }
                Ok(s)
            }
        }
    }

    /// `fmi2SetFMUstate` of a state [`Self::save_fmu_state`] saved in this instance; an
    /// error if `slot` is not one of them.
    pub(crate) fn restore_fmu_state(&mut self, slot: usize) -> Result<fmi2Status, String> {
        super::require!(self.binding; fmi2SetFMUstate)?;
        let state = *self
            .states
            .get(slot)
            .ok_or_else(|| format!("no saved FMU state {slot} in this instance"))?;
        // SAFETY: a live component and a state it returned.
        Ok(unsafe { self.binding.fmi2SetFMUstate(self.component, state) })
    }
}
