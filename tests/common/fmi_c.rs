//! The controller FMU's exported fmi2 functions, declared for the tests and benches
//! that call them through the C ABI (they are linked from the udesmc rlib), and the
//! memory callbacks an instantiation needs (the layer never calls them).
#![allow(dead_code)]

use std::ffi::{c_char, c_int, c_uint, c_void};

use fmi_layer::abi::{CallbackFunctions, Component, FmuState};

unsafe extern "C" {
    pub fn fmi2Instantiate(
        name: *const c_char,
        kind: c_int,
        guid: *const c_char,
        resources: *const c_char,
        callbacks: *const CallbackFunctions,
        visible: c_int,
        logging_on: c_int,
    ) -> Component;
    pub fn fmi2FreeInstance(c: Component);
    pub fn fmi2SetupExperiment(
        c: Component,
        tol_defined: c_int,
        tol: f64,
        start: f64,
        stop_defined: c_int,
        stop: f64,
    ) -> c_int;
    pub fn fmi2EnterInitializationMode(c: Component) -> c_int;
    pub fn fmi2ExitInitializationMode(c: Component) -> c_int;
    pub fn fmi2Terminate(c: Component) -> c_int;
    pub fn fmi2Reset(c: Component) -> c_int;
    pub fn fmi2SetReal(c: Component, vr: *const c_uint, n: usize, v: *const f64) -> c_int;
    pub fn fmi2GetReal(c: Component, vr: *const c_uint, n: usize, v: *mut f64) -> c_int;
    pub fn fmi2SetInteger(c: Component, vr: *const c_uint, n: usize, v: *const c_int) -> c_int;
    pub fn fmi2GetInteger(c: Component, vr: *const c_uint, n: usize, v: *mut c_int) -> c_int;
    pub fn fmi2DoStep(c: Component, t: f64, h: f64, no_prior: c_int) -> c_int;
    pub fn fmi2GetFMUstate(c: Component, s: *mut FmuState) -> c_int;
    pub fn fmi2SetFMUstate(c: Component, s: FmuState) -> c_int;
    pub fn fmi2FreeFMUstate(c: Component, s: *mut FmuState) -> c_int;
    pub fn fmi2SerializedFMUstateSize(c: Component, s: FmuState, size: *mut usize) -> c_int;
    pub fn fmi2SerializeFMUstate(
        c: Component,
        s: FmuState,
        bytes: *mut c_char,
        size: usize,
    ) -> c_int;
    pub fn fmi2DeSerializeFMUstate(
        c: Component,
        bytes: *const c_char,
        size: usize,
        s: *mut FmuState,
    ) -> c_int;
}

/// `allocateMemory` for the callbacks.
pub unsafe extern "C" fn test_alloc(_n: usize, _size: usize) -> *mut c_void {
    std::ptr::null_mut()
}

/// `freeMemory` for the callbacks.
pub unsafe extern "C" fn test_free(_p: *mut c_void) {}
