//! Fuzz bodies that drive one FMU through its exported `fmi2*` C symbols: FMU-state
//! blobs through `fmi2DeSerializeFMUstate` ([`state_blob`]) and arbitrary call
//! sequences ([`call_sequence`]).
//!
//! Both FMUs export the same `fmi2*` names, so a binary may export only one of them
//! (`fuzz/src/controller.rs` or `plant.rs` invoke `export_fmi2!`): this module never
//! names either crate. The binary (a fuzz target or a corpus
//! replay test) builds an [`Api`] from the symbols it links with [`linked_fmi2!`]
//! and describes the FMU in a [`Target`] (its variable table and resources).
//!
//! Shared, through `#[path]`, by `fuzz/fuzz_targets/*.rs` (nightly, libFuzzer) and by
//! the stable corpus replay tests (`tests/fuzz_corpus.rs`, `plant/tests/fuzz_corpus.rs`).
#![allow(dead_code)]

#[path = "param_sets.rs"]
mod param_sets;

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::ptr::{null, null_mut};

use fmi_layer::fmi2::abi::{
    Boolean, Byte, CallbackFunctions, CallbackLogger, Component, FmiString, FmuState, FmuType,
    Integer, Real, StatusCode, StatusKind, ValueReference,
};
use fmi_layer::{Causality, ModelDescription, VarKind};

const OK: StatusCode = 0;
const WARNING: StatusCode = 1;
const DISCARD: StatusCode = 2;
const ERROR: StatusCode = 3;
const FATAL: StatusCode = 4;

/// The `fmi2*` functions of one linked FMU, as plain function pointers.
#[allow(missing_docs)]
pub struct Api {
    pub instantiate: unsafe extern "C" fn(
        FmiString,
        FmuType,
        FmiString,
        FmiString,
        *const CallbackFunctions,
        Boolean,
        Boolean,
    ) -> Component,
    pub free_instance: unsafe extern "C" fn(Component),
    pub set_debug_logging:
        unsafe extern "C" fn(Component, Boolean, usize, *const FmiString) -> StatusCode,
    pub setup_experiment:
        unsafe extern "C" fn(Component, Boolean, Real, Real, Boolean, Real) -> StatusCode,
    pub enter_initialization_mode: unsafe extern "C" fn(Component) -> StatusCode,
    pub exit_initialization_mode: unsafe extern "C" fn(Component) -> StatusCode,
    pub terminate: unsafe extern "C" fn(Component) -> StatusCode,
    pub reset: unsafe extern "C" fn(Component) -> StatusCode,
    pub get_real:
        unsafe extern "C" fn(Component, *const ValueReference, usize, *mut Real) -> StatusCode,
    pub get_integer:
        unsafe extern "C" fn(Component, *const ValueReference, usize, *mut Integer) -> StatusCode,
    pub get_boolean:
        unsafe extern "C" fn(Component, *const ValueReference, usize, *mut Boolean) -> StatusCode,
    pub get_string:
        unsafe extern "C" fn(Component, *const ValueReference, usize, *mut FmiString) -> StatusCode,
    pub set_real:
        unsafe extern "C" fn(Component, *const ValueReference, usize, *const Real) -> StatusCode,
    pub set_integer:
        unsafe extern "C" fn(Component, *const ValueReference, usize, *const Integer) -> StatusCode,
    pub set_boolean:
        unsafe extern "C" fn(Component, *const ValueReference, usize, *const Boolean) -> StatusCode,
    pub set_string: unsafe extern "C" fn(
        Component,
        *const ValueReference,
        usize,
        *const FmiString,
    ) -> StatusCode,
    pub get_fmu_state: unsafe extern "C" fn(Component, *mut FmuState) -> StatusCode,
    pub set_fmu_state: unsafe extern "C" fn(Component, FmuState) -> StatusCode,
    pub free_fmu_state: unsafe extern "C" fn(Component, *mut FmuState) -> StatusCode,
    pub serialized_fmu_state_size:
        unsafe extern "C" fn(Component, FmuState, *mut usize) -> StatusCode,
    pub serialize_fmu_state:
        unsafe extern "C" fn(Component, FmuState, *mut Byte, usize) -> StatusCode,
    pub deserialize_fmu_state:
        unsafe extern "C" fn(Component, *const Byte, usize, *mut FmuState) -> StatusCode,
    pub get_directional_derivative: unsafe extern "C" fn(
        Component,
        *const ValueReference,
        usize,
        *const ValueReference,
        usize,
        *const Real,
        *mut Real,
    ) -> StatusCode,
    pub do_step: unsafe extern "C" fn(Component, Real, Real, Boolean) -> StatusCode,
    pub cancel_step: unsafe extern "C" fn(Component) -> StatusCode,
    pub get_status: unsafe extern "C" fn(Component, StatusKind, *mut StatusCode) -> StatusCode,
    pub get_real_status: unsafe extern "C" fn(Component, StatusKind, *mut Real) -> StatusCode,
    pub get_boolean_status: unsafe extern "C" fn(Component, StatusKind, *mut Boolean) -> StatusCode,
}

/// An [`Api`] of the `fmi2*` symbols linked into the calling binary (declared
/// `extern "C"` here, resolved by the linker from the one `export_fmi2!` of the binary).
#[macro_export]
macro_rules! linked_fmi2 {
    () => {{
        use fmi_layer::fmi2::abi::*;
        unsafe extern "C" {
            fn fmi2Instantiate(
                n: FmiString,
                k: FmuType,
                g: FmiString,
                r: FmiString,
                f: *const CallbackFunctions,
                v: Boolean,
                l: Boolean,
            ) -> Component;
            fn fmi2FreeInstance(c: Component);
            fn fmi2SetDebugLogging(
                c: Component,
                on: Boolean,
                n: usize,
                cat: *const FmiString,
            ) -> StatusCode;
            fn fmi2SetupExperiment(
                c: Component,
                td: Boolean,
                t: Real,
                s: Real,
                sd: Boolean,
                e: Real,
            ) -> StatusCode;
            fn fmi2EnterInitializationMode(c: Component) -> StatusCode;
            fn fmi2ExitInitializationMode(c: Component) -> StatusCode;
            fn fmi2Terminate(c: Component) -> StatusCode;
            fn fmi2Reset(c: Component) -> StatusCode;
            fn fmi2GetReal(
                c: Component,
                vr: *const ValueReference,
                n: usize,
                v: *mut Real,
            ) -> StatusCode;
            fn fmi2GetInteger(
                c: Component,
                vr: *const ValueReference,
                n: usize,
                v: *mut Integer,
            ) -> StatusCode;
            fn fmi2GetBoolean(
                c: Component,
                vr: *const ValueReference,
                n: usize,
                v: *mut Boolean,
            ) -> StatusCode;
            fn fmi2GetString(
                c: Component,
                vr: *const ValueReference,
                n: usize,
                v: *mut FmiString,
            ) -> StatusCode;
            fn fmi2SetReal(
                c: Component,
                vr: *const ValueReference,
                n: usize,
                v: *const Real,
            ) -> StatusCode;
            fn fmi2SetInteger(
                c: Component,
                vr: *const ValueReference,
                n: usize,
                v: *const Integer,
            ) -> StatusCode;
            fn fmi2SetBoolean(
                c: Component,
                vr: *const ValueReference,
                n: usize,
                v: *const Boolean,
            ) -> StatusCode;
            fn fmi2SetString(
                c: Component,
                vr: *const ValueReference,
                n: usize,
                v: *const FmiString,
            ) -> StatusCode;
            fn fmi2GetFMUstate(c: Component, s: *mut FmuState) -> StatusCode;
            fn fmi2SetFMUstate(c: Component, s: FmuState) -> StatusCode;
            fn fmi2FreeFMUstate(c: Component, s: *mut FmuState) -> StatusCode;
            fn fmi2SerializedFMUstateSize(c: Component, s: FmuState, n: *mut usize) -> StatusCode;
            fn fmi2SerializeFMUstate(
                c: Component,
                s: FmuState,
                b: *mut Byte,
                n: usize,
            ) -> StatusCode;
            fn fmi2DeSerializeFMUstate(
                c: Component,
                b: *const Byte,
                n: usize,
                s: *mut FmuState,
            ) -> StatusCode;
            fn fmi2GetDirectionalDerivative(
                c: Component,
                u: *const ValueReference,
                nu: usize,
                k: *const ValueReference,
                nk: usize,
                dk: *const Real,
                du: *mut Real,
            ) -> StatusCode;
            fn fmi2DoStep(c: Component, t: Real, h: Real, np: Boolean) -> StatusCode;
            fn fmi2CancelStep(c: Component) -> StatusCode;
            fn fmi2GetStatus(c: Component, k: StatusKind, v: *mut StatusCode) -> StatusCode;
            fn fmi2GetRealStatus(c: Component, k: StatusKind, v: *mut Real) -> StatusCode;
            fn fmi2GetBooleanStatus(c: Component, k: StatusKind, v: *mut Boolean) -> StatusCode;
        }
        $crate::fmi2::Api {
            instantiate: fmi2Instantiate,
            free_instance: fmi2FreeInstance,
            set_debug_logging: fmi2SetDebugLogging,
            setup_experiment: fmi2SetupExperiment,
            enter_initialization_mode: fmi2EnterInitializationMode,
            exit_initialization_mode: fmi2ExitInitializationMode,
            terminate: fmi2Terminate,
            reset: fmi2Reset,
            get_real: fmi2GetReal,
            get_integer: fmi2GetInteger,
            get_boolean: fmi2GetBoolean,
            get_string: fmi2GetString,
            set_real: fmi2SetReal,
            set_integer: fmi2SetInteger,
            set_boolean: fmi2SetBoolean,
            set_string: fmi2SetString,
            get_fmu_state: fmi2GetFMUstate,
            set_fmu_state: fmi2SetFMUstate,
            free_fmu_state: fmi2FreeFMUstate,
            serialized_fmu_state_size: fmi2SerializedFMUstateSize,
            serialize_fmu_state: fmi2SerializeFMUstate,
            deserialize_fmu_state: fmi2DeSerializeFMUstate,
            get_directional_derivative: fmi2GetDirectionalDerivative,
            do_step: fmi2DoStep,
            cancel_step: fmi2CancelStep,
            get_status: fmi2GetStatus,
            get_real_status: fmi2GetRealStatus,
            get_boolean_status: fmi2GetBooleanStatus,
        }
    }};
}

/// One FMU to fuzz: its linked functions, its variable table and the
/// `fmuResourceLocation` an instance is created with.
pub struct Target {
    /// The linked `fmi2*` functions.
    pub api: Api,
    /// The variable table (GUID, value references, types, causalities).
    pub description: ModelDescription,
    /// `file:` URI of a resources folder, or `None`.
    pub resources: Option<String>,
    /// The number of inner steps (controller samples, plant substeps) an
    /// `fmi2DoStep` of size `h` makes, from the current values (read by name).
    /// A step's time is proportional to it and neither FMU bounds it (a step over
    /// 1e300 s, or of 1e-3 s at `T_s` = 1e-300 s, runs for ever: docs/fuzzing.md,
    /// "Open"); the bodies skip steps above [`Target::max_inner_steps`].
    pub inner_steps: InnerSteps,
    /// The most inner steps of a step the bodies make (a step's time grows with them;
    /// the controller's are samples, whose code is the same for each).
    pub max_inner_steps: f64,
    /// Whether [`call_sequence`] sets parameters only to the fixed parameter sets of
    /// `param_sets.rs` (the controller, whose designs of new random parameter sets took
    /// most of the target's time).
    pub fixed_designs: bool,
    /// `fmi_layer::fmi2::abi::current_state` of the FMU's model: the instance's serialized
    /// state without creating an FMU state, the oracle's fingerprint after every call.
    pub current_state: CurrentState,
}

/// [`Target::inner_steps`]: `(read a Real by name, h) -> inner steps`.
pub type InnerSteps = fn(&dyn Fn(&str) -> f64, f64) -> f64;

/// [`Target::current_state`].
pub type CurrentState = unsafe fn(Component, &mut Vec<u8>) -> StatusCode;

/// The most calls [`call_sequence`] makes of one input: the oracle serializes the
/// instance after every call, and with 64 calls the target runs above 1000 inputs a
/// CPU-second (docs/fuzzing.md, "Issue 19, item 5, again"). 64 calls reach every state
/// of the table and every FMU-state operation on states taken in it.
pub const MAX_CALLS: usize = 64;

/// Value references by base type.
struct Vrs {
    real: Vec<u32>,
    integer: Vec<u32>,
    boolean: Vec<u32>,
    string: Vec<u32>,
    /// Every variable that is not a parameter (what a host reads and writes in a run).
    real_io: Vec<u32>,
    /// The Real outputs (finite whenever read with fmi2OK).
    real_out: Vec<u32>,
    /// The Real parameters, the elements of one array (`A[1,1]`, ...) together, and their
    /// start values.
    params: Vec<param_sets::Param>,
    /// The start value of each Integer variable.
    integer_start: Vec<i32>,
}

impl Vrs {
    fn of(d: &ModelDescription) -> Vrs {
        let mut v = Vrs {
            real: vec![],
            integer: vec![],
            boolean: vec![],
            string: vec![],
            real_io: vec![],
            real_out: vec![],
            params: vec![],
            integer_start: vec![],
        };
        let mut groups: Vec<(String, param_sets::Param)> = vec![];
        for s in &d.variables {
            match s.kind {
                VarKind::Real { start, .. } => {
                    v.real.push(s.value_reference);
                    if s.causality == Causality::Parameter {
                        let base = s.name.split('[').next().unwrap_or(&s.name);
                        let same = |q: &&mut (String, param_sets::Param)| q.0 == base;
                        match groups.iter_mut().find(same) {
                            Some((_, p)) => {
                                p.vrs.push(s.value_reference);
                                p.start.push(start.unwrap_or(0.0));
                            }
                            None => groups.push((
                                base.to_string(),
                                param_sets::Param {
                                    vrs: vec![s.value_reference],
                                    start: vec![start.unwrap_or(0.0)],
                                },
                            )),
                        }
                    }
                    if matches!(s.causality, Causality::Input | Causality::Output) {
                        v.real_io.push(s.value_reference);
                    }
                    if s.causality == Causality::Output {
                        v.real_out.push(s.value_reference);
                    }
                }
                VarKind::Integer { start, .. } => {
                    v.integer.push(s.value_reference);
                    v.integer_start.push(start.unwrap_or(0));
                }
                VarKind::Boolean { .. } => v.boolean.push(s.value_reference),
                VarKind::String { .. } => v.string.push(s.value_reference),
            }
        }
        v.params = groups.into_iter().map(|g| g.1).collect();
        v
    }
}

/// Both FMUs promise finite outputs whenever `fmi2GetReal` returns fmi2OK (the
/// controller since issue 11 item 2, the plant since its divergence check): `got` read
/// from `vrs` with status `r`.
fn assert_finite_outputs(v: &Vrs, vrs: &[u32], got: &[f64], r: StatusCode) {
    if r != OK {
        return;
    }
    for (vr, x) in vrs.iter().zip(got) {
        assert!(
            x.is_finite() || !v.real_out.contains(vr),
            "fmi2OK with the non-finite output #{vr} = {x}"
        );
    }
}

// ------------------------------------------------------------------ logger

// `fmi2CallbackLogger` is C-variadic; stable Rust cannot define one, so the logger takes
// the one extra pointer the layer always passes (format "%s" + message). Calling it
// through the variadic pointer type is ABI-compatible on x86_64 and aarch64 Linux.
#[cfg(all(target_arch = "aarch64", target_vendor = "apple"))]
compile_error!("the fuzz logger is not ABI-compatible with a variadic call on aarch64 Apple");

extern "C" fn logger(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    _format: *const c_char,
    message: *const c_char,
) {
    // SAFETY: the layer passes NUL-terminated strings and our own counter as env.
    // Reading every byte lets AddressSanitizer see a dangling or unterminated string.
    unsafe {
        let n = CStr::from_ptr(message).to_bytes().len()
            + CStr::from_ptr(category).to_bytes().len()
            + CStr::from_ptr(instance).to_bytes().len();
        assert!((0..=4).contains(&status), "logger status {status}");
        *(env as *mut usize) += n;
    }
}

unsafe extern "C" fn alloc(_n: usize, _size: usize) -> *mut c_void {
    null_mut()
}

unsafe extern "C" fn free(_p: *mut c_void) {}

fn callbacks(env: *mut usize) -> CallbackFunctions {
    // SAFETY: see `logger`.
    let logger: CallbackLogger = unsafe {
        std::mem::transmute::<
            extern "C" fn(
                *mut c_void,
                *const c_char,
                c_int,
                *const c_char,
                *const c_char,
                *const c_char,
            ),
            CallbackLogger,
        >(logger)
    };
    CallbackFunctions {
        logger: Some(logger),
        allocate_memory: Some(alloc),
        free_memory: Some(free),
        step_finished: None,
        component_environment: env.cast(),
    }
}

// ------------------------------------------------------------------ the host side

/// One live instance, its callbacks (which must outlive it) and its log counter.
struct Host<'t> {
    t: &'t Target,
    c: Component,
    _cb: Box<CallbackFunctions>,
    _log: Box<usize>,
    /// The FMU state [`Host::snapshot`] gets into (NULL until the first snapshot),
    /// freed with the instance.
    snap: std::cell::Cell<FmuState>,
}

impl<'t> Host<'t> {
    fn new(t: &'t Target, logging_on: bool) -> Host<'t> {
        let mut log = Box::new(0usize);
        let cb = Box::new(callbacks(&mut *log));
        let name = c"fuzz";
        let guid = CString::new(t.description.guid.as_str()).unwrap();
        let res = t.resources.as_deref().map(|r| CString::new(r).unwrap());
        // SAFETY: valid strings and callbacks that outlive the instance.
        let c = unsafe {
            (t.api.instantiate)(
                name.as_ptr(),
                fmi_layer::fmi2::abi::FMI2_CO_SIMULATION,
                guid.as_ptr(),
                res.as_ref().map_or(null(), |r| r.as_ptr()),
                &*cb,
                0,
                c_int::from(logging_on),
            )
        };
        assert!(
            !c.is_null(),
            "fmi2Instantiate with valid arguments returned NULL"
        );
        Host {
            t,
            c,
            _cb: cb,
            _log: log,
            snap: std::cell::Cell::new(null_mut()),
        }
    }

    fn api(&self) -> &Api {
        &self.t.api
    }

    /// The serialized current state of the instance, `None` where fmi2GetFMUstate is
    /// refused. Used as its fingerprint: a refused call must leave it unchanged. Got
    /// into the one FMU state this host keeps for it (`fmi2GetFMUstate` with a non-NULL
    /// state overwrites that state), so a snapshot allocates no state handle.
    fn snapshot(&self) -> Option<Vec<u8>> {
        let mut s = self.snap.get();
        // SAFETY: live instance, `s` NULL or a live state of this instance.
        unsafe {
            if (self.api().get_fmu_state)(self.c, &mut s) != OK {
                assert_eq!(
                    s,
                    self.snap.get(),
                    "a refused fmi2GetFMUstate changed the state"
                );
                return None;
            }
            assert!(!s.is_null());
            self.snap.set(s);
            Some(self.serialize(s))
        }
    }

    /// [`Host::snapshot`] as `fmi_layer::fmi2::abi::current_state` gives it (the same
    /// bytes and status, without creating an FMU state: what the call-sequence oracle
    /// takes after every call), into `out`, reusing its buffer.
    fn current_into(&self, out: &mut Option<Vec<u8>>) {
        let mut buf = out.take().unwrap_or_default();
        // SAFETY: live instance.
        if unsafe { (self.t.current_state)(self.c, &mut buf) } == OK {
            *out = Some(buf);
        }
    }

    /// The bytes of a live FMU state.
    ///
    /// # Safety
    /// `s` is a live state of this instance.
    unsafe fn serialize(&self, s: FmuState) -> Vec<u8> {
        let mut size = usize::MAX;
        unsafe {
            assert_eq!(
                (self.api().serialized_fmu_state_size)(self.c, s, &mut size),
                OK
            );
            assert!(size < 1 << 20, "serialized FMU state of {size} bytes");
            let mut blob = vec![0u8; size];
            assert_eq!(
                (self.api().serialize_fmu_state)(self.c, s, blob.as_mut_ptr().cast(), size),
                OK
            );
            blob
        }
    }

    /// A Real variable by name (NaN when it cannot be read now).
    fn real(&self, name: &str) -> f64 {
        let Some(v) = self.t.description.variables.iter().find(|v| v.name == name) else {
            return f64::NAN;
        };
        let mut x = f64::NAN;
        // SAFETY: live instance, one value reference, one value.
        let r = unsafe { (self.api().get_real)(self.c, &v.value_reference, 1, &mut x) };
        if r == OK { x } else { f64::NAN }
    }

    fn time(&self) -> Option<f64> {
        let mut t = f64::NAN;
        // SAFETY: live instance; kind 2 = fmi2LastSuccessfulTime.
        (unsafe { (self.api().get_real_status)(self.c, 2, &mut t) } == OK).then_some(t)
    }

    /// Drive a fresh instance to `stage`: 0 Instantiated, 1 InitializationMode,
    /// 2 StepComplete after one step, 3 Terminated.
    fn drive(&self, stage: u8) {
        let a = self.api();
        // SAFETY: live instance.
        unsafe {
            if stage == 0 {
                return;
            }
            assert_eq!((a.setup_experiment)(self.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!((a.enter_initialization_mode)(self.c), OK);
            if stage == 1 {
                return;
            }
            assert!((a.exit_initialization_mode)(self.c) <= WARNING);
            assert!((a.do_step)(self.c, 0.0, 1e-3, 1) <= WARNING);
            if stage == 3 {
                assert_eq!((a.terminate)(self.c), OK);
            }
        }
    }
}

thread_local! {
    /// Instances kept between inputs (this thread's, one per target), see [`Host::reused`].
    static POOL: std::cell::RefCell<Vec<Host<'static>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A [`Host`] taken from this thread's pool, put back when dropped.
struct Pooled(Option<Host<'static>>);

impl std::ops::Deref for Pooled {
    type Target = Host<'static>;
    fn deref(&self) -> &Host<'static> {
        self.0.as_ref().expect("taken only on drop")
    }
}

impl Drop for Pooled {
    /// Back to the pool after `fmi2Reset` (dropped if refused): what the input allocated
    /// in the instance is freed within the input, so libFuzzer's leak check (which
    /// re-runs every input that allocated more than it freed) does not run for it.
    fn drop(&mut self) {
        if let Some(h) = self.0.take() {
            // SAFETY: a live instance of this thread.
            if unsafe { (h.api().reset)(h.c) } == OK {
                POOL.with(|p| p.borrow_mut().push(h));
            }
        }
    }
}

impl Host<'static> {
    /// An instance as freshly instantiated with `logging_on`: one this thread used for an
    /// earlier input (reset when it came back, see [`Pooled`]), after
    /// `fmi2SetDebugLogging(logging_on)` of every category (what `fmi2Reset` keeps), or a
    /// new one. Instantiating (reading and
    /// parsing the configuration, building the tables) for every input would dominate
    /// the fuzzer's time.
    fn reused(t: &'static Target, logging_on: bool) -> Pooled {
        let kept = POOL.with(|p| {
            let mut p = p.borrow_mut();
            let i = p.iter().position(|h| std::ptr::eq(h.t, t))?;
            Some(p.swap_remove(i))
        });
        if let Some(h) = kept {
            // SAFETY: a live instance of this thread.
            let ok = unsafe {
                (h.api().set_debug_logging)(h.c, c_int::from(logging_on), 0, null()) == OK
            };
            if ok {
                return Pooled(Some(h));
            }
        }
        Pooled(Some(Host::new(t, logging_on)))
    }
}

impl Drop for Host<'_> {
    fn drop(&mut self) {
        // SAFETY: live instance and its state, each freed once.
        unsafe {
            let mut s = self.snap.get();
            if !s.is_null() {
                assert_eq!((self.t.api.free_fmu_state)(self.c, &mut s), OK);
            }
            (self.t.api.free_instance)(self.c)
        }
    }
}

/// Offset of the FMI state code in a blob (see `fmi_layer::envelope`), if the blob is
/// long enough to have one.
fn state_code_offset(blob: &[u8]) -> Option<usize> {
    let g = u32::from_le_bytes(blob.get(12..16)?.try_into().ok()?) as usize;
    let at = 24usize.checked_add(g)?;
    (at < blob.len()).then_some(at)
}

/// Make a blob's length and checksum fields consistent with its bytes, so that
/// mutations reach the model's payload decoder instead of stopping at the CRC.
fn fix_envelope(blob: &mut [u8]) {
    let n = blob.len();
    if n < 46 {
        return;
    }
    let g = u32::from_le_bytes(blob[12..16].try_into().unwrap()) as usize;
    if let Some(p) = n.checked_sub(46).and_then(|r| r.checked_sub(g)) {
        blob[16 + g..24 + g].copy_from_slice(&(p as u64).to_le_bytes());
    }
    let crc = fmi_layer::envelope::crc32(&blob[..n - 4]);
    blob[n - 4..].copy_from_slice(&crc.to_le_bytes());
}

/// What one fuzz input did, for the replay tests' sanity checks.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Outcome {
    /// `fmi2DeSerializeFMUstate` accepted a blob.
    pub accepted: bool,
    /// Number of calls made.
    pub calls: usize,
}

/// Fuzz body: `data[0]` picks the receiving instance's stage (bits 1-2) and whether
/// the envelope's length and CRC fields are fixed up (bit 0); the rest is the blob.
///
/// Asserts: no panic, no fmi2Fatal; a refused blob returns no state and leaves the
/// instance bit-identical (its own serialized state unchanged); an accepted blob
/// serializes back to the same bytes and, once set with fmi2SetFMUstate, is what
/// the instance serializes to; stepping, reading and resetting it then never crash.
pub fn state_blob(t: &'static Target, data: &[u8]) -> Outcome {
    let Some((&mode, rest)) = data.split_first() else {
        return Outcome::default();
    };
    let mut blob = rest.to_vec();
    if mode & 1 != 0 {
        fix_envelope(&mut blob);
    }
    let h = Host::reused(t, mode & 0x80 != 0);
    h.drive((mode >> 1) & 3);
    let a = h.api();
    let before = h.snapshot().expect("fmi2GetFMUstate in a live state");
    let mut s: FmuState = null_mut();
    // SAFETY: live instance, valid buffer and out-pointer.
    let r = unsafe { (a.deserialize_fmu_state)(h.c, blob.as_ptr().cast(), blob.len(), &mut s) };
    assert!(r != FATAL, "fmi2DeSerializeFMUstate returned fmi2Fatal");
    if r != OK {
        assert_eq!(r, ERROR, "a refused blob: fmi2Error");
        assert!(s.is_null(), "a refused blob returned a state");
        assert!(
            h.snapshot() == Some(before),
            "a refused blob changed the instance"
        );
        return Outcome {
            accepted: false,
            calls: 1,
        };
    }
    assert!(!s.is_null());
    // SAFETY: `s` is a live state of `h`.
    unsafe {
        let back = h.serialize(s);
        if back != blob {
            let i = back.iter().zip(&blob).position(|(a, b)| a != b);
            let around =
                |v: &[u8]| i.map(|i| v[i.saturating_sub(4)..(i + 12).min(v.len())].to_vec());
            panic!(
                "an accepted blob does not serialize back to itself: {} vs {} bytes, first difference at {i:?}: {:?} vs {:?}",
                back.len(),
                blob.len(),
                around(&back),
                around(&blob),
            );
        }
        let r = (a.set_fmu_state)(h.c, s);
        assert!(r == OK || r == ERROR, "fmi2SetFMUstate: {r}");
        if r == OK {
            assert!(
                h.snapshot().as_deref() == Some(&blob[..]),
                "the instance is not the state set"
            );
        } else {
            assert!(
                h.snapshot() == Some(before),
                "a refused fmi2SetFMUstate changed the instance"
            );
        }
        assert_eq!((a.free_fmu_state)(h.c, &mut s), OK);
        exercise(&h);
        let r = (a.reset)(h.c);
        assert_eq!(r, OK, "fmi2Reset after a restored state");
    }
    Outcome {
        accepted: true,
        calls: 1,
    }
}

/// Read every variable, step a few times and terminate, whatever the state; only
/// fmi2Fatal (a caught panic) is a failure.
///
/// # Safety
/// `h` is a live instance.
unsafe fn exercise(h: &Host) {
    let a = h.api();
    let v = Vrs::of(&h.t.description);
    let mut reals = vec![0.0; v.real.len()];
    let mut ints = vec![0; v.integer.len()];
    let mut bools = vec![0; v.boolean.len()];
    let mut strs = vec![null(); v.string.len()];
    unsafe {
        let r = (a.get_real)(h.c, v.real.as_ptr(), v.real.len(), reals.as_mut_ptr());
        assert!(r != FATAL);
        assert_finite_outputs(&v, &v.real, &reals, r);
        let r = (a.get_integer)(h.c, v.integer.as_ptr(), v.integer.len(), ints.as_mut_ptr());
        assert!(r != FATAL);
        let r = (a.get_boolean)(h.c, v.boolean.as_ptr(), v.boolean.len(), bools.as_mut_ptr());
        assert!(r != FATAL);
        let r = (a.get_string)(h.c, v.string.as_ptr(), v.string.len(), strs.as_mut_ptr());
        assert!(r != FATAL);
        if r == OK {
            for s in &strs {
                assert!(!s.is_null(), "fmi2GetString OK with a NULL string");
                let _ = CStr::from_ptr(*s).to_bytes().len();
            }
        }
        for _ in 0..3 {
            let n = (h.t.inner_steps)(&|name| h.real(name), 1e-3);
            if n.is_nan() || n > h.t.max_inner_steps {
                break; // (restored parameters that make a step run for ever)
            }
            let t = h.time().unwrap_or(0.0);
            assert!((a.do_step)(h.c, t, 1e-3, 1) != FATAL);
        }
        assert!((a.terminate)(h.c) != FATAL);
    }
}

// ------------------------------------------------------------------ call sequences

/// The FMI 2.0 co-simulation state of the instance, as the host sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum S {
    Instantiated,
    Init,
    StepComplete,
    Error,
    Terminated,
}

impl S {
    fn from_code(c: u8) -> Option<S> {
        Some(match c {
            0 => S::Instantiated,
            1 => S::Init,
            2 => S::StepComplete,
            3 => S::Error,
            4 => S::Terminated,
            _ => return None,
        })
    }
}

/// Calls and the states the standard allows them in (FMI 2.0, section 4.2.4, the
/// co-simulation state table restricted to a synchronous slave), written here
/// independently of `fmi_layer::fmi2::state`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum F {
    Setup,
    EnterInit,
    ExitInit,
    Terminate,
    Reset,
    Get,
    Set,
    /// Setting a fixed parameter, an input or a tunable one: the state table allows
    /// fmi2SetReal in these states; the variable's variability may still refuse it.
    FmuState,
    DoStep,
    Status,
    Logging,
    DirectionalDerivative,
    /// fmi2SetFMUstate (the new state is the restored one).
    Restore,
    /// No instance call (a second instantiation).
    Other,
}

fn allowed(f: F, s: S) -> bool {
    use S::*;
    match f {
        F::Setup | F::EnterInit => s == Instantiated,
        F::ExitInit => s == Init,
        F::Terminate | F::DoStep => s == StepComplete,
        F::Reset | F::FmuState | F::Restore | F::Logging | F::Other => true,
        F::Get | F::DirectionalDerivative => s != Instantiated,
        F::Set => matches!(s, Instantiated | Init | StepComplete),
        F::Status => matches!(s, StepComplete | Terminated),
    }
}

/// Reads fuzz input bytes; past the end every read is 0.
struct Bytes<'a> {
    d: &'a [u8],
    i: usize,
}

impl Bytes<'_> {
    fn done(&self) -> bool {
        self.i >= self.d.len()
    }
    fn u8(&mut self) -> u8 {
        let b = self.d.get(self.i).copied().unwrap_or(0);
        self.i += 1;
        b
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    fn f64(&mut self) -> f64 {
        const TABLE: [f64; 24] = [
            0.0,
            1.0,
            -1.0,
            0.5,
            1e-3,
            1e-4,
            0.1,
            10.0,
            100.0,
            1e3,
            0.94,
            -0.94,
            2.0,
            4.0,
            -0.0,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            1e-12,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let b = self.u8();
        if (b as usize) < TABLE.len() {
            TABLE[b as usize]
        } else if b == 255 {
            let mut x = [0u8; 8];
            x.iter_mut().for_each(|v| *v = self.u8());
            f64::from_le_bytes(x)
        } else {
            // small multiples of 1/8: plausible times, gains and inputs
            (f64::from(b) - 140.0) / 8.0
        }
    }
    /// 0..=4 elements.
    fn count(&mut self) -> usize {
        (self.u8() % 5) as usize
    }
    /// A value reference: mostly one of `vrs`, sometimes any (unknown ones included).
    fn vr(&mut self, vrs: &[u32]) -> u32 {
        let b = self.u8();
        if b < 200 && !vrs.is_empty() {
            vrs[b as usize % vrs.len()]
        } else if b < 250 {
            u32::from(b)
        } else {
            self.u32()
        }
    }
}

/// One FMU-state slot of the host.
struct Slot {
    s: FmuState,
    /// The instance state it restores, if known.
    state: Option<S>,
}

/// Fuzz body: decode `data` into a sequence of fmi2 calls with arguments (bad ones
/// included: unknown value references, NULL arrays, non-finite reals, wrong times,
/// calls in states that do not allow them, corrupted FMU states) against one
/// instance.
///
/// Asserts, besides no crash: no call ever returns fmi2Fatal (a caught panic) or a
/// status outside 0..=3; a call the state table does not allow returns fmi2Error;
/// every fmi2Error (except from fmi2DoStep) leaves the instance bit-identical (its
/// serialized state); after a failed fmi2DoStep the instance is in Error and refuses
/// fmi2DoStep, inputs and fmi2Terminate until fmi2Reset or fmi2SetFMUstate; a wrong
/// GUID or model-exchange instantiation returns NULL.
pub fn call_sequence(t: &'static Target, data: &[u8]) -> Outcome {
    let mut b = Bytes { d: data, i: 0 };
    let h = Host::reused(t, b.u8() & 1 != 0);
    let a = h.api();
    let v = Vrs::of(&t.description);
    let mut state = S::Instantiated;
    let mut slots: [Slot; 3] = std::array::from_fn(|_| Slot {
        s: null_mut(),
        state: None,
    });
    let mut calls = 0;
    const CATEGORIES: [&CStr; 5] = [
        c"logAll",
        c"logStatusError",
        c"logStatusWarning",
        c"nonsense",
        c"",
    ];
    // The instance's serialized state before the next call: the state after the last one
    // (nothing but a call changes the instance, and a skipped call makes none), so each
    // call costs one serialization, not two. Taken by `current_state` (no FMU state
    // created, no CRC), checked against the FMI calls at the end.
    let mut after_buf = None;
    h.current_into(&mut after_buf);
    let mut before = after_buf.take().expect("fmi2GetFMUstate outside Fatal");
    while !b.done() && calls < MAX_CALLS {
        calls += 1;
        let op = b.u8() % 26;
        let mut restored: Option<S> = None;
        // (function class, status)
        let (f, r): (F, StatusCode) = unsafe {
            match op {
                0 => {
                    let (td, tol, start, sd, stop) =
                        (b.u8() & 1, b.f64(), b.f64(), b.u8() & 1, b.f64());
                    (
                        F::Setup,
                        (a.setup_experiment)(h.c, td.into(), tol, start, sd.into(), stop),
                    )
                }
                1 => (F::EnterInit, (a.enter_initialization_mode)(h.c)),
                2 => (F::ExitInit, (a.exit_initialization_mode)(h.c)),
                3 => (F::Terminate, (a.terminate)(h.c)),
                4 => (F::Reset, (a.reset)(h.c)),
                5 | 6 => {
                    let n = b.count();
                    let vrs: Vec<u32> = (0..n)
                        .map(|_| b.vr(if op == 5 { &v.real_io } else { &v.real }))
                        .collect();
                    let param = vrs
                        .first()
                        .and_then(|vr| v.params.iter().position(|p| p.vrs.contains(vr)));
                    match param.filter(|_| t.fixed_designs) {
                        // a parameter of the controller: one of the fixed parameter sets
                        Some(i) => {
                            let (vrs, vals) = param_sets::call(&v.params, i, b.u8());
                            (
                                F::Set,
                                (a.set_real)(h.c, vrs.as_ptr(), vrs.len(), vals.as_ptr()),
                            )
                        }
                        None => {
                            let vals: Vec<f64> = vrs
                                .iter()
                                .map(|vr| {
                                    // (no other parameter in the call, see `fixed_designs`)
                                    let p = t.fixed_designs
                                        && v.params.iter().any(|p| p.vrs.contains(vr));
                                    if p { f64::NAN } else { b.f64() }
                                })
                                .collect();
                            (F::Set, (a.set_real)(h.c, vrs.as_ptr(), n, vals.as_ptr()))
                        }
                    }
                }
                7 => {
                    let n = b.count();
                    let vrs: Vec<u32> = (0..n).map(|_| b.vr(&v.real)).collect();
                    let mut out = vec![f64::NAN; n];
                    let r = (a.get_real)(h.c, vrs.as_ptr(), n, out.as_mut_ptr());
                    assert_finite_outputs(&v, &vrs, &out, r);
                    (F::Get, r)
                }
                8 => {
                    let n = b.count();
                    let vrs: Vec<u32> = (0..n).map(|_| b.vr(&v.integer)).collect();
                    let vals: Vec<c_int> = vrs
                        .iter()
                        .map(|vr| {
                            let x = b.u8();
                            match v.integer.iter().position(|i| i == vr) {
                                // the controller's Integer variables are design parameters
                                Some(i) if t.fixed_designs => {
                                    param_sets::integer(v.integer_start[i], x)
                                }
                                _ => x as i8 as c_int,
                            }
                        })
                        .collect();
                    (F::Set, (a.set_integer)(h.c, vrs.as_ptr(), n, vals.as_ptr()))
                }
                9 => {
                    let n = b.count();
                    let vrs: Vec<u32> = (0..n).map(|_| b.vr(&v.integer)).collect();
                    let mut out = vec![0; n];
                    (
                        F::Get,
                        (a.get_integer)(h.c, vrs.as_ptr(), n, out.as_mut_ptr()),
                    )
                }
                10 => {
                    let n = b.count();
                    let vrs: Vec<u32> = (0..n).map(|_| b.vr(&v.boolean)).collect();
                    let vals: Vec<c_int> = (0..n).map(|_| c_int::from(b.u8() % 3)).collect();
                    (F::Set, (a.set_boolean)(h.c, vrs.as_ptr(), n, vals.as_ptr()))
                }
                11 => {
                    let n = b.count();
                    let vrs: Vec<u32> = (0..n).map(|_| b.vr(&v.boolean)).collect();
                    let mut out = vec![0; n];
                    (
                        F::Get,
                        (a.get_boolean)(h.c, vrs.as_ptr(), n, out.as_mut_ptr()),
                    )
                }
                12 => {
                    let n = b.count();
                    let vrs: Vec<u32> = (0..n).map(|_| b.vr(&v.string)).collect();
                    let owned: Vec<CString> = (0..n)
                        .map(|i| CString::new(format!("s{i}x{}", b.u8())).unwrap())
                        .collect();
                    let null_at = b.u8() as usize;
                    let ptrs: Vec<FmiString> = owned
                        .iter()
                        .enumerate()
                        .map(|(i, s)| if i == null_at { null() } else { s.as_ptr() })
                        .collect();
                    (F::Set, (a.set_string)(h.c, vrs.as_ptr(), n, ptrs.as_ptr()))
                }
                13 => {
                    let n = b.count();
                    let vrs: Vec<u32> = (0..n).map(|_| b.vr(&v.string)).collect();
                    let mut out = vec![null(); n];
                    let r = (a.get_string)(h.c, vrs.as_ptr(), n, out.as_mut_ptr());
                    if r == OK {
                        for s in &out {
                            assert!(!s.is_null(), "fmi2GetString OK with a NULL string");
                            let _ = CStr::from_ptr(*s).to_bytes().len();
                        }
                    }
                    (F::Get, r)
                }
                14 => {
                    // NULL arrays: n = 0 is valid, n > 0 must be refused
                    let n = b.count();
                    let which = b.u8() % 4;
                    let r = match which {
                        0 => (a.set_real)(h.c, null(), n, null()),
                        1 => (a.get_real)(h.c, null(), n, null_mut()),
                        2 => {
                            (a.set_integer)(h.c, v.integer.as_ptr(), n.min(v.integer.len()), null())
                        }
                        _ => (a.get_integer)(h.c, null(), n, null_mut()),
                    };
                    let n = if which == 2 {
                        n.min(v.integer.len())
                    } else {
                        n
                    };
                    if n > 0 {
                        assert!(r == ERROR, "NULL array with n = {n}: status {r}");
                    }
                    (if which % 2 == 0 { F::Set } else { F::Get }, r)
                }
                15 | 16 => {
                    let now = h.time().unwrap_or(0.0);
                    let tt = if op == 15 { now } else { b.f64() };
                    let hh = b.f64();
                    if state == S::StepComplete && hh.is_finite() && hh > 0.0 {
                        let n = (t.inner_steps)(&|name| h.real(name), hh);
                        if n.is_nan() || n > h.t.max_inner_steps {
                            continue; // a step that would run for minutes or for ever
                        }
                    }
                    (F::DoStep, (a.do_step)(h.c, tt, hh, c_int::from(b.u8() & 1)))
                }
                17 => {
                    let k = (b.u8() % 3) as usize;
                    let mut s: FmuState = null_mut();
                    let r = (a.get_fmu_state)(h.c, &mut s);
                    if r == OK {
                        assert!(!s.is_null());
                        if !slots[k].s.is_null() {
                            assert_eq!((a.free_fmu_state)(h.c, &mut slots[k].s), OK);
                        }
                        slots[k] = Slot {
                            s,
                            state: Some(state),
                        };
                    } else {
                        assert!(s.is_null());
                    }
                    (F::FmuState, r)
                }
                18 => {
                    let k = (b.u8() % 3) as usize;
                    let r = (a.set_fmu_state)(h.c, slots[k].s);
                    if slots[k].s.is_null() {
                        assert_eq!(r, ERROR, "fmi2SetFMUstate(NULL)");
                    }
                    restored = slots[k].state;
                    (F::Restore, r)
                }
                19 => {
                    let k = (b.u8() % 3) as usize;
                    let r = (a.free_fmu_state)(h.c, &mut slots[k].s);
                    if r == OK {
                        assert!(slots[k].s.is_null());
                        slots[k].state = None;
                    }
                    (F::FmuState, r)
                }
                20 => {
                    // serialize slot k (asking with a wrong size first), maybe corrupt
                    // one byte, deserialize into slot j
                    let (k, j) = ((b.u8() % 3) as usize, (b.u8() % 3) as usize);
                    let (at, x, short) = (b.u8() as usize, b.u8(), b.u8() % 4);
                    if slots[k].s.is_null() {
                        let mut size = 0;
                        let r = (a.serialized_fmu_state_size)(h.c, null_mut(), &mut size);
                        assert_eq!(r, ERROR, "fmi2SerializedFMUstateSize(NULL)");
                        (F::FmuState, r)
                    } else {
                        let mut size = 0;
                        let r = (a.serialized_fmu_state_size)(h.c, slots[k].s, &mut size);
                        assert_eq!(r, OK);
                        let mut small = vec![0u8; size.saturating_sub(usize::from(short) + 1)];
                        let r = (a.serialize_fmu_state)(
                            h.c,
                            slots[k].s,
                            small.as_mut_ptr().cast(),
                            small.len(),
                        );
                        assert_eq!(r, ERROR, "fmi2SerializeFMUstate into a buffer too small");
                        let mut blob = vec![0u8; size];
                        let r = (a.serialize_fmu_state)(
                            h.c,
                            slots[k].s,
                            blob.as_mut_ptr().cast(),
                            size,
                        );
                        assert_eq!(r, OK);
                        if x != 0 && !blob.is_empty() {
                            let fix = short & 1 == 0;
                            // Under `fixed_designs` a corruption the envelope is fixed for
                            // stays in its header (the FMI state, the times): an accepted
                            // corrupted payload is a new parameter set, designed on
                            // deserialization (what `controller_state` fuzzes); a corrupted
                            // payload is still sent, with its CRC wrong.
                            let header = state_code_offset(&blob).map_or(blob.len(), |o| o + 18);
                            let n = if fix && t.fixed_designs {
                                header.min(blob.len())
                            } else {
                                blob.len()
                            };
                            let i = at % n;
                            blob[i] ^= x;
                            if fix {
                                fix_envelope(&mut blob);
                            }
                        }
                        let mut s: FmuState = null_mut();
                        let r = (a.deserialize_fmu_state)(h.c, blob.as_ptr().cast(), size, &mut s);
                        if r == OK {
                            assert!(!s.is_null());
                            if !slots[j].s.is_null() {
                                assert_eq!((a.free_fmu_state)(h.c, &mut slots[j].s), OK);
                            }
                            let code = state_code_offset(&blob).map(|o| blob[o]);
                            let st = code.and_then(S::from_code);
                            assert!(st.is_some(), "accepted blob with state code {code:?}");
                            slots[j] = Slot { s, state: st };
                        } else {
                            assert!(s.is_null());
                        }
                        (F::FmuState, r)
                    }
                }
                21 => {
                    let on = c_int::from(b.u8() & 1);
                    let n = b.count();
                    let cats: Vec<FmiString> = (0..n)
                        .map(|_| CATEGORIES[(b.u8() % 5) as usize].as_ptr())
                        .collect();
                    let p = if b.u8() & 7 == 0 {
                        null()
                    } else {
                        cats.as_ptr()
                    };
                    (F::Logging, (a.set_debug_logging)(h.c, on, n, p))
                }
                22 => {
                    let mut x = f64::NAN;
                    let kind = c_int::from(b.u8() % 5);
                    (F::Status, (a.get_real_status)(h.c, kind, &mut x))
                }
                23 => {
                    let mut x = 0;
                    let kind = c_int::from(b.u8() % 5);
                    let r1 = (a.get_status)(h.c, kind, &mut x);
                    let r2 = (a.get_boolean_status)(h.c, kind, &mut x);
                    assert!(r1 != FATAL && r2 != FATAL);
                    (
                        F::Status,
                        if r1 == ERROR || r2 == ERROR {
                            ERROR
                        } else {
                            r1.max(r2)
                        },
                    )
                }
                24 => {
                    // not provided by these FMUs: always fmi2Error
                    let vr = v.real.first().copied().unwrap_or(0);
                    let dv = [1.0];
                    let mut out = [0.0];
                    let r = (a.get_directional_derivative)(
                        h.c,
                        &vr,
                        1,
                        &vr,
                        1,
                        dv.as_ptr(),
                        out.as_mut_ptr(),
                    );
                    assert_eq!(r, ERROR, "fmi2GetDirectionalDerivative");
                    let r = (a.cancel_step)(h.c);
                    assert_eq!(r, ERROR, "fmi2CancelStep");
                    (F::DirectionalDerivative, r)
                }
                _ => {
                    // a second, bad instantiation: wrong GUID or model exchange
                    let bad = b.u8() % 3;
                    let guid = match bad {
                        0 => CString::new("{00000000-0000-0000-0000-000000000000}").unwrap(),
                        _ => CString::new(t.description.guid.as_str()).unwrap(),
                    };
                    let mut log = 0usize;
                    let cb = callbacks(&mut log);
                    let kind = if bad == 1 {
                        fmi_layer::fmi2::abi::FMI2_MODEL_EXCHANGE
                    } else {
                        1
                    };
                    let gp = if bad == 2 { null() } else { guid.as_ptr() };
                    let res = t.resources.as_deref().map(|r| CString::new(r).unwrap());
                    let c2 = (a.instantiate)(
                        c"bad".as_ptr(),
                        kind,
                        gp,
                        res.as_ref().map_or(null(), |r| r.as_ptr()),
                        &cb,
                        0,
                        1,
                    );
                    if !c2.is_null() {
                        (a.free_instance)(c2);
                        panic!("fmi2Instantiate with bad argument {bad} returned an instance");
                    }
                    (F::Other, OK)
                }
            }
        };
        assert!(
            (0..=3).contains(&r),
            "op {op}: status {r} (fmi2Fatal is a caught panic)"
        );
        assert!(
            r != DISCARD || f == F::Status,
            "op {op} ({f:?}): fmi2Discard"
        );
        h.current_into(&mut after_buf);
        let after = after_buf.take().expect("fmi2GetFMUstate outside Fatal");
        let ok = allowed(f, state);
        if !ok {
            assert_eq!(
                r, ERROR,
                "op {op} ({f:?}) in state {state:?} must be refused"
            );
        }
        if r == ERROR && (f != F::DoStep || !ok) {
            assert!(
                after == before,
                "op {op} ({f:?}) returned fmi2Error and changed the instance"
            );
        }
        let predicted = if !ok || r == ERROR && f != F::DoStep {
            state
        } else if f == F::DoStep && r == ERROR {
            // a refused argument (time, step size) changes nothing; a failed step is Error
            if after == before { state } else { S::Error }
        } else {
            match f {
                F::EnterInit => S::Init,
                F::ExitInit => S::StepComplete,
                F::Terminate => S::Terminated,
                F::Reset => S::Instantiated,
                F::Restore => {
                    restored.expect("fmi2SetFMUstate accepted a state of unknown FMI state")
                }
                _ => state,
            }
        };
        let code = state_code_offset(&after).map(|o| after[o]);
        assert_eq!(
            code.and_then(S::from_code),
            Some(predicted),
            "op {op} ({f:?}) status {r}"
        );
        state = predicted;
        after_buf = Some(std::mem::replace(&mut before, after));
    }
    let blob = h.snapshot().expect("fmi2GetFMUstate outside Fatal");
    assert!(
        blob.len() == before.len() + 4 && blob.starts_with(&before),
        "fmi2GetFMUstate and fmi2SerializeFMUstate give another state than current_state"
    );
    // SAFETY: live states of this instance.
    unsafe {
        for slot in &mut slots {
            if !slot.s.is_null() {
                assert_eq!((a.free_fmu_state)(h.c, &mut slot.s), OK);
            }
        }
    }
    Outcome {
        accepted: false,
        calls,
    }
}

// ------------------------------------------------------------------ seeds

/// Seed inputs for [`state_blob`]: the serialized state of an instance in each stage
/// (Instantiated, InitializationMode, StepComplete, Terminated, Error when a step can
/// be made to fail), received by an instance in each stage, with and without the
/// envelope fix-up bit.
pub fn state_seeds(t: &Target) -> Vec<Vec<u8>> {
    let mut blobs = vec![];
    for stage in 0..4 {
        let h = Host::new(t, false);
        h.drive(stage);
        blobs.push(h.snapshot().expect("a live state"));
    }
    let mut out = vec![];
    for (i, blob) in blobs.iter().enumerate() {
        for fix in [0u8, 1] {
            let mode = ((i as u8 + 2) % 4) << 1 | fix;
            let mut d = vec![mode];
            d.extend_from_slice(blob);
            out.push(d);
        }
    }
    out
}

/// Seed inputs for [`call_sequence`] (op codes as decoded there): a normal run with
/// state save/restore and serialization, and a run with refused calls and bad values.
pub fn call_seeds() -> Vec<Vec<u8>> {
    vec![
        // logging on; setup(0, start 0, stop 0), enter, set inputs, exit, step x3,
        // get state, step, restore, serialize round trip, get reals, terminate, reset
        vec![
            1, 0, 0, 0, 0, 0, 0, 1, 5, 1, 0, 1, 2, 15, 4, 0, 15, 4, 0, 15, 4, 0, 17, 0, 15, 4, 0,
            18, 0, 20, 0, 1, 0, 0, 0, 7, 4, 0, 1, 2, 3, 3, 4,
        ],
        // calls out of order, NULL arrays, non-finite values, wrong times, bad
        // instantiations, a corrupted state, debug logging with unknown categories
        vec![
            0, 2, 15, 4, 0, 14, 2, 0, 1, 0, 0, 1, 0, 5, 1, 0, 21, 6, 0, 2, 3, 7, 2, 1, 2, 16, 3, 4,
            0, 16, 1, 0, 0, 17, 1, 20, 1, 2, 9, 255, 0, 18, 2, 24, 25, 0, 25, 1, 25, 2, 22, 2, 23,
            1, 21, 1, 2, 0, 3, 1,
        ],
    ]
}
