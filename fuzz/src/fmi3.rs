//! Fuzz bodies that drive one FMU through its exported `fmi3*` C symbols (FMI 3.0):
//! FMU-state blobs through `fmi3DeserializeFMUState` ([`state_blob`]) and arbitrary
//! call sequences ([`call_sequence`]), the FMI 3.0 twins of `fuzz/src/fmi2.rs`.
//!
//! Both FMUs export the same `fmi3*` names, so a binary may export only one of them
//! (`fuzz/src/controller3.rs` or `plant3.rs` invoke `export_fmi3!`): this module never
//! names either crate. The binary builds an [`Api`] with [`linked_fmi3!`] and describes
//! the FMU in a [`Target`].
//!
//! Shared, through `#[path]`, by `fuzz/fuzz_targets/*3_*.rs` (nightly, libFuzzer) and by
//! the stable corpus replay tests (`tests/fuzz_corpus_fmi3.rs`,
//! `plant/tests/fuzz_corpus_fmi3.rs`).
#![allow(dead_code)]

#[path = "param_sets.rs"]
mod param_sets;

use std::ffi::CString;
use std::ptr::{null, null_mut};

use fmi_layer::fmi3::abi::{
    Boolean3, Fmi3Instance, FmuState3, InstanceEnvironment, LogMessageCallback, StatusCode3,
    String3, UnusedCallback, ValueReference3,
};
use fmi_layer::fmi3::variables::{Causality3, Fmi3Description, Start, Type3};

const OK: StatusCode3 = 0;
const WARNING: StatusCode3 = 1;
const DISCARD: StatusCode3 = 2;
const ERROR: StatusCode3 = 3;
const FATAL: StatusCode3 = 4;

type Get<T> =
    unsafe extern "C" fn(Fmi3Instance, *const ValueReference3, usize, *mut T, usize) -> StatusCode3;
type Set<T> = unsafe extern "C" fn(
    Fmi3Instance,
    *const ValueReference3,
    usize,
    *const T,
    usize,
) -> StatusCode3;
type Simple = unsafe extern "C" fn(Fmi3Instance) -> StatusCode3;

/// The `fmi3*` functions of one linked FMU, as plain function pointers.
#[allow(missing_docs)]
pub struct Api {
    pub instantiate_cs: unsafe extern "C" fn(
        String3,
        String3,
        String3,
        Boolean3,
        Boolean3,
        Boolean3,
        Boolean3,
        *const ValueReference3,
        usize,
        InstanceEnvironment,
        Option<LogMessageCallback>,
        UnusedCallback,
    ) -> Fmi3Instance,
    pub instantiate_se: unsafe extern "C" fn(
        String3,
        String3,
        String3,
        Boolean3,
        Boolean3,
        InstanceEnvironment,
        Option<LogMessageCallback>,
        UnusedCallback,
        UnusedCallback,
        UnusedCallback,
    ) -> Fmi3Instance,
    pub free_instance: unsafe extern "C" fn(Fmi3Instance),
    pub enter_init:
        unsafe extern "C" fn(Fmi3Instance, Boolean3, f64, f64, Boolean3, f64) -> StatusCode3,
    pub exit_init: Simple,
    pub enter_event_mode: Simple,
    pub enter_step_mode: Simple,
    pub terminate: Simple,
    pub reset: Simple,
    pub set_debug_logging:
        unsafe extern "C" fn(Fmi3Instance, Boolean3, usize, *const String3) -> StatusCode3,
    pub get_float64: Get<f64>,
    pub set_float64: Set<f64>,
    pub get_int32: Get<i32>,
    pub set_int32: Set<i32>,
    pub set_clock: unsafe extern "C" fn(
        Fmi3Instance,
        *const ValueReference3,
        usize,
        *const Boolean3,
    ) -> StatusCode3,
    pub update_discrete_states: unsafe extern "C" fn(
        Fmi3Instance,
        *mut Boolean3,
        *mut Boolean3,
        *mut Boolean3,
        *mut Boolean3,
        *mut Boolean3,
        *mut f64,
    ) -> StatusCode3,
    pub do_step: unsafe extern "C" fn(
        Fmi3Instance,
        f64,
        f64,
        Boolean3,
        *mut Boolean3,
        *mut Boolean3,
        *mut Boolean3,
        *mut f64,
    ) -> StatusCode3,
    pub activate_model_partition:
        unsafe extern "C" fn(Fmi3Instance, ValueReference3, f64) -> StatusCode3,
    pub get_fmu_state: unsafe extern "C" fn(Fmi3Instance, *mut FmuState3) -> StatusCode3,
    pub set_fmu_state: unsafe extern "C" fn(Fmi3Instance, FmuState3) -> StatusCode3,
    pub free_fmu_state: unsafe extern "C" fn(Fmi3Instance, *mut FmuState3) -> StatusCode3,
    pub serialized_size: unsafe extern "C" fn(Fmi3Instance, FmuState3, *mut usize) -> StatusCode3,
    pub serialize: unsafe extern "C" fn(Fmi3Instance, FmuState3, *mut u8, usize) -> StatusCode3,
    pub deserialize:
        unsafe extern "C" fn(Fmi3Instance, *const u8, usize, *mut FmuState3) -> StatusCode3,
}

/// An [`Api`] of the `fmi3*` symbols `export_fmi3!` defined in the calling module.
#[macro_export]
macro_rules! linked_fmi3 {
    () => {
        $crate::fmi3::Api {
            instantiate_cs: fmi3InstantiateCoSimulation,
            instantiate_se: fmi3InstantiateScheduledExecution,
            free_instance: fmi3FreeInstance,
            enter_init: fmi3EnterInitializationMode,
            exit_init: fmi3ExitInitializationMode,
            enter_event_mode: fmi3EnterEventMode,
            enter_step_mode: fmi3EnterStepMode,
            terminate: fmi3Terminate,
            reset: fmi3Reset,
            set_debug_logging: fmi3SetDebugLogging,
            get_float64: fmi3GetFloat64,
            set_float64: fmi3SetFloat64,
            get_int32: fmi3GetInt32,
            set_int32: fmi3SetInt32,
            set_clock: fmi3SetClock,
            update_discrete_states: fmi3UpdateDiscreteStates,
            do_step: fmi3DoStep,
            activate_model_partition: fmi3ActivateModelPartition,
            get_fmu_state: fmi3GetFMUState,
            set_fmu_state: fmi3SetFMUState,
            free_fmu_state: fmi3FreeFMUState,
            serialized_size: fmi3SerializedFMUStateSize,
            serialize: fmi3SerializeFMUState,
            deserialize: fmi3DeserializeFMUState,
        }
    };
}

/// One FMU to fuzz through FMI 3.0.
pub struct Target {
    /// The linked `fmi3*` functions.
    pub api: Api,
    /// The FMI 3.0 variable list (token, value references, types).
    pub vars: Fmi3Description,
    /// The `resourcePath` (a plain folder path), or `None`.
    pub resources: Option<String>,
    /// Whether the FMU has Scheduled Execution and event mode (the controller).
    pub scheduled: bool,
    /// Whether the FMU promises finite outputs whenever it returns fmi3OK (the
    /// controller does since issue 11 item 2, the plant since its divergence check),
    /// asserted by the bodies when set.
    pub finite_outputs: bool,
    /// Inner steps (controller samples, plant substeps) of a step of size `h`, from the
    /// current values read by name; steps above [`Target::max_inner_steps`] are not made.
    pub inner_steps: InnerSteps,
    /// The most inner steps of a step the bodies make (a step's time grows with them;
    /// the controller's are samples, whose code is the same for each; the FMUs refuse
    /// steps above 1e7 themselves).
    pub max_inner_steps: f64,
    /// Whether [`call_sequence`] sets parameters only to the fixed parameter sets of
    /// `param_sets.rs` (the controller, whose designs of new random parameter sets took
    /// most of the target's time).
    pub fixed_designs: bool,
    /// `fmi_layer::fmi3::abi::current_state` of the FMU's model: the instance's serialized
    /// state without creating an FMU state, the oracle's fingerprint after every call.
    pub current_state: CurrentState,
}

/// [`Target::inner_steps`]: `(read a Float64 by name, h) -> inner steps`.
pub type InnerSteps = fn(&dyn Fn(&str) -> f64, f64) -> f64;

/// [`Target::current_state`].
pub type CurrentState = unsafe fn(Fmi3Instance, &mut Vec<u8>) -> StatusCode3;

/// The most calls [`call_sequence`] makes of one input: the oracle serializes the
/// instance after every call, and an FMI 3.0 call does more than an FMI 2.0 one (whole
/// arrays set, each checked by a design); with 32 calls the target runs above 1000
/// inputs a CPU-second (docs/fuzzing.md, "Issue 19, item 5, again").
pub const MAX_CALLS: usize = 32;

/// Value references by type, and the number of values of each.
struct Vrs {
    float: Vec<u32>,
    n_float: usize,
    int: Vec<u32>,
    n_int: usize,
    clocks: Vec<u32>,
    outputs: Vec<u32>,
    n_outputs: usize,
    /// The Float64 parameters and their start values.
    params: Vec<param_sets::Param>,
}

impl Vrs {
    fn of(d: &Fmi3Description) -> Vrs {
        let of = |ty: Type3| -> (Vec<u32>, usize) {
            let v: Vec<_> = d.variables.iter().filter(|v| v.ty == ty).collect();
            (
                v.iter().map(|v| v.value_reference).collect(),
                v.iter().map(|v| v.len()).sum(),
            )
        };
        let (float, n_float) = of(Type3::Float64);
        let (int, n_int) = of(Type3::Int32);
        let (clocks, _) = of(Type3::Clock);
        let outs: Vec<_> = d
            .variables
            .iter()
            .filter(|v| v.ty == Type3::Float64 && v.causality == Causality3::Output)
            .collect();
        Vrs {
            float,
            n_float,
            int,
            n_int,
            clocks,
            outputs: outs.iter().map(|v| v.value_reference).collect(),
            n_outputs: outs.iter().map(|v| v.len()).sum(),
            params: d
                .variables
                .iter()
                .filter(|v| v.causality == Causality3::Parameter)
                .filter_map(|v| match &v.start {
                    Some(Start::Float64(s)) => Some(param_sets::Param {
                        vrs: vec![v.value_reference],
                        start: s.clone(),
                    }),
                    _ => None,
                })
                .collect(),
        }
    }
}

/// A live instance (freed on drop).
struct Host<'t> {
    t: &'t Target,
    c: Fmi3Instance,
    /// The interface: Scheduled Execution, event mode used.
    kind: (bool, bool),
    /// The FMU state [`Host::snapshot`] gets into (NULL until the first snapshot),
    /// freed with the instance.
    snap: std::cell::Cell<FmuState3>,
}

impl<'t> Host<'t> {
    /// Instantiate: Co-Simulation (`event_mode` used or not) or, for `se`, Scheduled
    /// Execution; logging on or off; no logger (FMI 3.0 allows a NULL one).
    fn new(t: &'t Target, se: bool, event_mode: bool, logging_on: bool) -> Option<Host<'t>> {
        let tok = CString::new(t.vars.instantiation_token.as_str()).unwrap();
        let res = t.resources.as_deref().map(|r| CString::new(r).unwrap());
        let res = res.as_ref().map_or(null(), |r| r.as_ptr());
        let on = Boolean3::from(logging_on);
        // SAFETY: valid strings; no callbacks.
        let c = unsafe {
            if se {
                (t.api.instantiate_se)(
                    c"fuzz".as_ptr(),
                    tok.as_ptr(),
                    res,
                    0,
                    on,
                    null_mut(),
                    None,
                    null(),
                    null(),
                    null(),
                )
            } else {
                (t.api.instantiate_cs)(
                    c"fuzz".as_ptr(),
                    tok.as_ptr(),
                    res,
                    0,
                    on,
                    Boolean3::from(event_mode),
                    0,
                    null(),
                    0,
                    null_mut(),
                    None,
                    null(),
                )
            }
        };
        if c.is_null() {
            // only an interface the FMU does not have is refused (the plant has neither
            // Scheduled Execution nor event mode)
            assert!(
                (se || event_mode) && !t.scheduled,
                "fmi3Instantiate with valid arguments returned NULL"
            );
            return None;
        }
        Some(Host {
            t,
            c,
            kind: (se, event_mode),
            snap: std::cell::Cell::new(null_mut()),
        })
    }

    fn api(&self) -> &Api {
        &self.t.api
    }

    /// The instance's serialized FMU state (`None` when it cannot give one now), got
    /// into the one FMU state this host keeps for it (`fmi3GetFMUState` with a non-NULL
    /// state overwrites that state), so a snapshot allocates no state handle.
    fn snapshot(&self) -> Option<Vec<u8>> {
        let mut s = self.snap.get();
        // SAFETY: live instance, `s` NULL or a live state of this instance.
        unsafe {
            if (self.api().get_fmu_state)(self.c, &mut s) != OK {
                assert_eq!(
                    s,
                    self.snap.get(),
                    "a refused fmi3GetFMUState changed the state"
                );
                return None;
            }
            assert!(!s.is_null());
            self.snap.set(s);
            Some(self.serialize(s))
        }
    }

    /// [`Host::snapshot`] as `fmi_layer::fmi3::abi::current_state` gives it (the same
    /// bytes and status, without creating an FMU state: what the call-sequence oracle
    /// takes after every call), into `out`, reusing its buffer.
    fn current_into(&self, out: &mut Option<Vec<u8>>) {
        let mut buf = out.take().unwrap_or_default();
        // SAFETY: live instance.
        if unsafe { (self.t.current_state)(self.c, &mut buf) } == OK {
            *out = Some(buf);
        }
    }

    /// # Safety
    /// `s` is a live state of this instance.
    unsafe fn serialize(&self, s: FmuState3) -> Vec<u8> {
        let mut n = usize::MAX;
        unsafe {
            assert_eq!((self.api().serialized_size)(self.c, s, &mut n), OK);
            assert!(n < 1 << 20, "serialized FMU state of {n} bytes");
            let mut b = vec![0u8; n];
            assert_eq!((self.api().serialize)(self.c, s, b.as_mut_ptr(), n), OK);
            b
        }
    }

    fn real(&self, name: &str) -> f64 {
        let Some(v) = self.t.vars.by_name(name) else {
            return f64::NAN;
        };
        if v.len() != 1 {
            return f64::NAN;
        }
        let mut x = f64::NAN;
        // SAFETY: live instance, one value.
        let r = unsafe { (self.api().get_float64)(self.c, &v.value_reference, 1, &mut x, 1) };
        if r == OK { x } else { f64::NAN }
    }

    fn step_ok(&self, h: f64) -> bool {
        let n = (self.t.inner_steps)(&|name| self.real(name), h);
        !n.is_nan() && n <= self.t.max_inner_steps
    }

    /// # Safety
    /// live instance.
    unsafe fn do_step(&self, t: f64, h: f64) -> StatusCode3 {
        let (mut a, mut b, mut e, mut last) = (9u8, 9u8, 9u8, f64::NAN);
        let r = unsafe { (self.api().do_step)(self.c, t, h, 0, &mut a, &mut b, &mut e, &mut last) };
        assert!(r != FATAL, "fmi3DoStep returned fmi3Fatal");
        if r == OK {
            assert_eq!((a, b, e), (0, 0, 0), "fmi3DoStep flags");
            assert!(last.is_finite(), "lastSuccessfulTime {last}");
        }
        r
    }

    /// Drive a fresh instance to `stage`: 0 Instantiated, 1 InitializationMode,
    /// 2 after initialization and one sample, 3 Terminated.
    fn drive(&self, stage: u8, se: bool) {
        let a = self.api();
        // SAFETY: live instance.
        unsafe {
            if stage == 0 {
                return;
            }
            assert_eq!((a.enter_init)(self.c, 0, 0.0, 0.0, 0, 0.0), OK);
            if stage == 1 {
                return;
            }
            assert!((a.exit_init)(self.c) <= WARNING);
            if se {
                let clock = Vrs::of(&self.t.vars).clocks[0];
                assert_eq!((a.activate_model_partition)(self.c, clock, 0.0), OK);
            } else {
                assert_eq!(self.do_step(0.0, 1e-3), OK);
            }
            if stage == 3 {
                assert_eq!((a.terminate)(self.c), OK);
            }
        }
    }

    /// Read every Float64 and Int32 (a read with fmi3OK of an output gives finite values).
    fn read_all(&self) {
        let v = Vrs::of(&self.t.vars);
        let a = self.api();
        let mut f = vec![0.0; v.n_float];
        let mut i = vec![0; v.n_int];
        let mut o = vec![0.0; v.n_outputs];
        // SAFETY: live instance; buffers of the declared sizes.
        unsafe {
            let r = (a.get_float64)(
                self.c,
                v.float.as_ptr(),
                v.float.len(),
                f.as_mut_ptr(),
                f.len(),
            );
            assert!(r != FATAL);
            let r = (a.get_int32)(self.c, v.int.as_ptr(), v.int.len(), i.as_mut_ptr(), i.len());
            assert!(r != FATAL);
            let r = (a.get_float64)(
                self.c,
                v.outputs.as_ptr(),
                v.outputs.len(),
                o.as_mut_ptr(),
                o.len(),
            );
            assert!(r != FATAL);
            if r == OK && self.t.finite_outputs {
                assert!(
                    o.iter().all(|x| x.is_finite()),
                    "fmi3OK with non-finite outputs {o:?}"
                );
            }
        }
    }
}

thread_local! {
    /// Instances kept between inputs (this thread's, one per target and interface), see
    /// [`Host::reused`].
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
    /// Back to the pool after `fmi3Reset` (dropped if refused): what the input allocated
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
    /// An instance of this interface as freshly instantiated with `logging_on`: one this
    /// thread used for an earlier input (reset when it came back, see [`Pooled`]), after
    /// `fmi3SetDebugLogging` of every category (what `fmi3Reset` keeps), or a new one (`None`: the FMU does not
    /// have the interface). Instantiating for every input would dominate the fuzzer's time.
    fn reused(t: &'static Target, se: bool, event_mode: bool, logging_on: bool) -> Option<Pooled> {
        let kept = POOL.with(|p| {
            let mut p = p.borrow_mut();
            let i = p
                .iter()
                .position(|h| std::ptr::eq(h.t, t) && h.kind == (se, event_mode))?;
            Some(p.swap_remove(i))
        });
        if let Some(h) = kept {
            let on = Boolean3::from(logging_on);
            // SAFETY: a live instance of this thread.
            let ok = unsafe { (h.api().set_debug_logging)(h.c, on, 0, null()) == OK };
            if ok {
                return Some(Pooled(Some(h)));
            }
        }
        Host::new(t, se, event_mode, logging_on).map(|h| Pooled(Some(h)))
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

/// Make a blob's length and checksum fields consistent with its bytes (the envelope is
/// `fmi_layer::envelope`'s, as in FMI 2.0), so that mutations reach the payload decoders.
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
    /// `fmi3DeserializeFMUState` accepted the blob.
    pub accepted: bool,
    /// Calls made.
    pub calls: usize,
}

/// Fuzz body: `data[0]` picks the receiving instance (bit 0: fix the envelope's length
/// and CRC; bits 1-2: stage; bit 3: Scheduled Execution; bit 7: logging on); the rest
/// is the blob.
///
/// Asserts: no panic, no fmi3Fatal; a refused blob returns fmi3Error, no state, and
/// leaves the instance bit-identical (its own serialized state unchanged); an accepted
/// blob serializes back to the same bytes and, once set with fmi3SetFMUState, is what
/// the instance serializes to; reading, stepping and resetting it then never crash, and
/// outputs read with fmi3OK are finite.
pub fn state_blob(t: &'static Target, data: &[u8]) -> Outcome {
    let Some((&mode, rest)) = data.split_first() else {
        return Outcome::default();
    };
    let mut blob = rest.to_vec();
    if mode & 1 != 0 {
        fix_envelope(&mut blob);
    }
    let se = mode & 8 != 0 && t.scheduled;
    let Some(h) = Host::reused(t, se, false, mode & 0x80 != 0) else {
        return Outcome::default();
    };
    h.drive((mode >> 1) & 3, se);
    let a = h.api();
    let before = h.snapshot().expect("fmi3GetFMUState in a live state");
    let mut s: FmuState3 = null_mut();
    // SAFETY: live instance, valid buffer and out-pointer.
    let r = unsafe { (a.deserialize)(h.c, blob.as_ptr(), blob.len(), &mut s) };
    assert!(r != FATAL, "fmi3DeserializeFMUState returned fmi3Fatal");
    if r != OK {
        assert_eq!(r, ERROR, "a refused blob: fmi3Error");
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
        assert!(
            back == blob,
            "an accepted blob does not serialize back to itself"
        );
        let r = (a.set_fmu_state)(h.c, s);
        assert!(r == OK || r == ERROR, "fmi3SetFMUState: {r}");
        if r == OK {
            assert!(
                h.snapshot().as_deref() == Some(&blob[..]),
                "the instance is not the state set"
            );
        } else {
            assert!(
                h.snapshot() == Some(before),
                "a refused fmi3SetFMUState changed the instance"
            );
        }
        assert_eq!((a.free_fmu_state)(h.c, &mut s), OK);
        h.read_all();
        let v = Vrs::of(&t.vars);
        for k in 0..3 {
            if !h.step_ok(1e-3) {
                break;
            }
            let time = h.real("time");
            let time = if time.is_finite() { time } else { 0.0 };
            if se {
                let _ = (a.activate_model_partition)(h.c, v.clocks[0], time + k as f64 * 1e-3);
            } else {
                h.do_step(time, 1e-3);
            }
            h.read_all();
        }
        assert!((a.terminate)(h.c) != FATAL);
        assert_eq!((a.reset)(h.c), OK, "fmi3Reset after a restored state");
    }
    Outcome {
        accepted: true,
        calls: 1,
    }
}

/// Seeds for [`state_blob`]: the serialized state of an instance in every stage, in
/// Co-Simulation and (where the FMU has it) Scheduled Execution, each with the
/// envelope-fixing bit set and not.
pub fn state_seeds(t: &Target) -> Vec<Vec<u8>> {
    let mut seeds = vec![];
    for se in [false, true] {
        if se && !t.scheduled {
            continue;
        }
        for stage in 0..4u8 {
            let h = Host::new(t, se, false, false).expect("instance");
            h.drive(stage, se);
            if stage == 2 {
                // a few more samples, so the estimate is not the initial one
                let v = Vrs::of(&t.vars);
                for k in 1..20 {
                    // SAFETY: live instance
                    unsafe {
                        let x = (k as f64 * 0.05).sin();
                        if let Some(&vr) = v.float.get(1) {
                            let _ = (h.api().set_float64)(h.c, &vr, 1, &x, 1);
                        }
                        if se {
                            let _ = (h.api().activate_model_partition)(
                                h.c,
                                v.clocks[0],
                                k as f64 * 1e-3,
                            );
                        } else {
                            h.do_step(k as f64 * 1e-3, 1e-3);
                        }
                    }
                }
            }
            let b = h.snapshot().expect("state");
            let se_bit = if se { 8 } else { 0 };
            for fix in [0u8, 1] {
                let mut s = vec![fix | (stage << 1) | se_bit];
                s.extend_from_slice(&b);
                seeds.push(s);
            }
        }
    }
    seeds
}

// ------------------------------------------------------------------ call sequences

/// Reads bytes as a stream of small numbers (zero once exhausted).
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, r)) => {
                self.0 = r;
                b
            }
            None => 0,
        }
    }
    fn done(&self) -> bool {
        self.0.is_empty()
    }
    /// A value from a table of interesting reals (or raw bits).
    fn real(&mut self) -> f64 {
        const TABLE: [f64; 16] = [
            0.0,
            1e-3,
            0.5,
            -0.5,
            1.0,
            -1.0,
            5.0,
            35.0,
            1e300,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            1e-300,
            2.5e-4,
            100.0,
            0.94,
        ];
        let b = self.u8();
        if b < 0xf0 {
            TABLE[(b & 15) as usize] * if b & 16 != 0 { 3.0 } else { 1.0 }
        } else {
            let mut x = [0u8; 8];
            for v in &mut x {
                *v = self.u8();
            }
            f64::from_le_bytes(x)
        }
    }
}

/// The Error-returning calls that may change the instance (a model failure puts it into
/// the state Error after its own rollback); every other fmi3Error must change nothing.
fn may_change_on_error(op: u8) -> bool {
    matches!(op, 2 | 6 | 7 | 8 | 9 | 13)
}

/// Fuzz body: `data[0]` picks the interface (bit 0: Scheduled Execution where the FMU has
/// it, bit 1: event mode used, bit 7: logging on); then up to 200 calls, each an op code
/// byte and its arguments.
///
/// Asserts: no panic, no fmi3Fatal; every fmi3Error of a call that does not run the
/// model (setters, getters, state transitions refused by the state machine, corrupted
/// blobs) leaves the instance bit-identical (its serialized state unchanged); outputs
/// read with fmi3OK are finite; fmi3DoStep's flags stay false.
pub fn call_sequence(t: &'static Target, data: &[u8]) -> Outcome {
    let mut b = Bytes(data);
    let mode = b.u8();
    let se = mode & 1 != 0 && t.scheduled;
    let Some(h) = Host::reused(t, se, mode & 2 != 0, mode & 0x80 != 0) else {
        return Outcome::default();
    };
    let a = h.api();
    let v = Vrs::of(&t.vars);
    let mut now = 0.0f64;
    let mut saved: Vec<FmuState3> = vec![];
    // the state the table predicts for each saved FMU state
    let mut saved_states: Vec<S3> = vec![];
    let interface = Interface {
        se,
        event_mode: !se && mode & 2 != 0,
    };
    let mut state = S3::Instantiated;
    let mut calls = 0;
    // The instance's serialized state before the next call: the state after the last one
    // (nothing but a call changes the instance, and a skipped call makes none), so each
    // call costs one serialization, not two. Taken by `current_state` (no FMU state
    // created, no CRC), checked against the FMI calls at the end.
    let mut before = None;
    h.current_into(&mut before);
    let mut after = None;
    while !b.done() && calls < MAX_CALLS {
        calls += 1;
        let op = b.u8() % 16;
        // what op 12, 13 and 15 did: the state restored, reset rather than terminate
        let mut restored: Option<S3> = None;
        let mut reset = false;
        // SAFETY: live instance; every pointer below is valid for the counts passed
        // (or NULL with a count of 0).
        let r = unsafe {
            match op {
                0 => {
                    now = b.real();
                    let s = if now.is_finite() { now } else { 0.0 };
                    (a.enter_init)(h.c, 0, 0.0, s, 0, 0.0)
                }
                1 => {
                    // a Float64 (element or whole array) set to interesting values
                    let vr = *v
                        .float
                        .get(b.u8() as usize % v.float.len().max(1))
                        .unwrap_or(&0);
                    let n = t
                        .vars
                        .variables
                        .iter()
                        .find(|x| x.value_reference == vr)
                        .map_or(1, |x| x.len());
                    let param = v.params.iter().position(|p| p.vrs[0] == vr);
                    match param.filter(|_| t.fixed_designs) {
                        // a parameter of the controller: one of the fixed parameter sets
                        Some(i) => {
                            let (vrs, vals) = param_sets::call(&v.params, i, b.u8());
                            (a.set_float64)(h.c, vrs.as_ptr(), vrs.len(), vals.as_ptr(), vals.len())
                        }
                        None => {
                            let mut vals: Vec<f64> = (0..n).map(|_| b.real()).collect();
                            let nv = if b.u8() & 7 == 0 { n + 1 } else { n };
                            vals.resize(nv, 0.0);
                            (a.set_float64)(h.c, &vr, 1, vals.as_ptr(), nv)
                        }
                    }
                }
                2 => (a.exit_init)(h.c),
                3 => {
                    let vr = *v
                        .int
                        .get(b.u8() as usize % v.int.len().max(1))
                        .unwrap_or(&0);
                    let x = if t.fixed_designs {
                        // the controller's Int32 variables are parameters of its design:
                        // the start value or two that are refused (at the set or the design)
                        let start = t
                            .vars
                            .variables
                            .iter()
                            .find(|x| x.value_reference == vr)
                            .and_then(|x| match &x.start {
                                Some(Start::Int32(s)) => s.first().copied(),
                                _ => None,
                            })
                            .unwrap_or(0);
                        param_sets::integer(start, b.u8())
                    } else {
                        i32::from(b.u8() as i8)
                    };
                    (a.set_int32)(h.c, &vr, 1, &x, 1)
                }
                4 => (a.enter_event_mode)(h.c),
                5 => (a.enter_step_mode)(h.c),
                6 | 7 => {
                    let hh = if op == 6 {
                        1e-3 * f64::from(b.u8() % 8 + 1) / 2.0
                    } else {
                        b.real()
                    };
                    if !h.step_ok(hh) {
                        continue;
                    }
                    let r = h.do_step(now, hh);
                    if r == OK {
                        now += hh;
                    }
                    r
                }
                8 => {
                    let Some(&c) = v.clocks.first() else { continue };
                    let k = f64::from(b.u8() % 4);
                    let tt = now + if k == 3.0 { 0.5e-3 } else { k * 1e-3 };
                    let r = (a.activate_model_partition)(h.c, c, tt);
                    if r == OK {
                        now = tt;
                    }
                    r
                }
                9 => {
                    let (mut x1, mut x2, mut x3, mut x4, mut x5, mut next) = (9, 9, 9, 9, 9, 0.0);
                    (a.update_discrete_states)(
                        h.c, &mut x1, &mut x2, &mut x3, &mut x4, &mut x5, &mut next,
                    )
                }
                10 => {
                    let Some(&c) = v.clocks.first() else { continue };
                    (a.set_clock)(h.c, &c, 1, &1)
                }
                11 => {
                    let mut s = null_mut();
                    let r = (a.get_fmu_state)(h.c, &mut s);
                    if r == OK {
                        saved.push(s);
                        saved_states.push(state);
                    }
                    r
                }
                12 => {
                    let i = b.u8() as usize % saved.len().max(1);
                    let Some(&s) = saved.get(i) else {
                        continue;
                    };
                    restored = Some(saved_states[i]);
                    (a.set_fmu_state)(h.c, s)
                }
                13 => {
                    // a state blob of this instance (its serialized state now), corrupted at
                    // one byte (or not)
                    let Some(mut blob) = before.clone() else {
                        continue;
                    };
                    let crc = fmi_layer::envelope::crc32(&blob);
                    blob.extend_from_slice(&crc.to_le_bytes());
                    let i = b.u8() as usize;
                    let x = b.u8();
                    if i < blob.len() {
                        blob[i] ^= x;
                    }
                    let mut s = null_mut();
                    let r = (a.deserialize)(h.c, blob.as_ptr(), blob.len(), &mut s);
                    if r == OK {
                        restored = state_code(&blob).and_then(S3::from_code);
                        let r = (a.set_fmu_state)(h.c, s);
                        assert_eq!((a.free_fmu_state)(h.c, &mut s), OK);
                        r
                    } else {
                        assert!(s.is_null());
                        r
                    }
                }
                14 => {
                    h.read_all();
                    // NULL arrays with a count are refused
                    let r = (a.get_float64)(h.c, null(), 1, null_mut(), 1);
                    assert!(r == ERROR, "NULL arrays accepted: {r}");
                    r
                }
                _ => match b.u8() % 2 {
                    0 => (a.terminate)(h.c),
                    _ => {
                        reset = true;
                        let r = (a.reset)(h.c);
                        if r == OK {
                            now = 0.0;
                        }
                        r
                    }
                },
            }
        };
        assert!(r != FATAL, "op {op}: fmi3Fatal");
        assert!(
            matches!(r, OK | WARNING | DISCARD | ERROR),
            "op {op}: status {r}"
        );
        h.current_into(&mut after);
        if r == ERROR && !may_change_on_error(op) {
            assert!(
                after == before,
                "op {op}: a refused call changed the instance"
            );
        }
        // the independent state table: a call it does not allow is refused and changes
        // nothing; the state the instance reports is the one it predicts
        let call = Call3::of(op, reset);
        let ok = call.allowed(state, interface);
        if !ok {
            assert_eq!(
                r, ERROR,
                "op {op} ({call:?}) in state {state:?} must be refused"
            );
            assert!(
                after == before,
                "op {op} ({call:?}) refused, yet changed the instance"
            );
        }
        let predicted = if !ok {
            state
        } else if r == ERROR {
            // the model's own refusal (a design, a step, a tick): nothing changed, or the
            // model failed and the instance is in Error
            match call {
                Call3::Step | Call3::Activate | Call3::UpdateDiscrete if after != before => {
                    S3::Error
                }
                _ => state,
            }
        } else {
            call.next(state, interface, restored)
        };
        let reported = after
            .as_deref()
            .and_then(state_code)
            .and_then(S3::from_code);
        assert_eq!(
            reported,
            Some(predicted),
            "op {op} ({call:?}) status {r} from state {state:?}"
        );
        state = predicted;
        std::mem::swap(&mut before, &mut after);
    }
    let blob = h.snapshot();
    assert!(
        blob.as_deref().map(|b| &b[..b.len().saturating_sub(4)]) == before.as_deref(),
        "fmi3GetFMUState and fmi3SerializeFMUState give another state than current_state"
    );
    for mut s in saved {
        // SAFETY: states of this instance.
        unsafe {
            assert_eq!((a.free_fmu_state)(h.c, &mut s), OK);
        }
    }
    Outcome {
        accepted: false,
        calls,
    }
}

// ------------------------------------------------------------------ the state table

/// The FMI 3.0 state of the instance as the host sees it (standard sections 2.3, 4.2 and
/// 5.2, restricted to what a synchronous FMU without structural parameters reaches), with
/// the layer's Error after a failed model computation. Written here independently of
/// `fmi_layer::fmi3::state`: the codes are those of the serialized FMU state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum S3 {
    Instantiated,
    Init,
    Event,
    Step,
    ClockActivation,
    Terminated,
    Error,
}

impl S3 {
    fn from_code(c: u8) -> Option<S3> {
        Some(match c {
            0 => S3::Instantiated,
            1 => S3::Init,
            2 => S3::Event,
            3 => S3::Step,
            4 => S3::ClockActivation,
            5 => S3::Terminated,
            6 => S3::Error,
            _ => return None,
        })
    }
}

/// The FMI 3.0 state code in a serialized FMU state: after the envelope's header
/// (`fmi_layer::envelope`, 42 bytes and the token) and the layer magic `FMI3`.
fn state_code(blob: &[u8]) -> Option<u8> {
    let g = u32::from_le_bytes(blob.get(12..16)?.try_into().ok()?) as usize;
    blob.get(46usize.checked_add(g)?).copied()
}

/// The interface an instance was created for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Interface {
    /// Scheduled Execution.
    se: bool,
    /// Co-Simulation with `eventModeUsed = true`.
    event_mode: bool,
}

/// The calls of [`call_sequence`], by the state table's rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Call3 {
    EnterInit,
    /// fmi3SetFloat64 / fmi3SetInt32.
    Set,
    ExitInit,
    EnterEventMode,
    EnterStepMode,
    Step,
    Activate,
    UpdateDiscrete,
    SetClock,
    /// fmi3GetFMUState (and the reads of op 14).
    Get,
    /// fmi3SetFMUState of a saved or a deserialized state.
    Restore,
    Terminate,
    Reset,
}

impl Call3 {
    fn of(op: u8, reset: bool) -> Call3 {
        match op {
            0 => Call3::EnterInit,
            1 | 3 => Call3::Set,
            2 => Call3::ExitInit,
            4 => Call3::EnterEventMode,
            5 => Call3::EnterStepMode,
            6 | 7 => Call3::Step,
            8 => Call3::Activate,
            9 => Call3::UpdateDiscrete,
            10 => Call3::SetClock,
            11 | 14 => Call3::Get,
            12 | 13 => Call3::Restore,
            _ if reset => Call3::Reset,
            _ => Call3::Terminate,
        }
    }

    /// Whether the standard allows the call in `s` for this interface.
    fn allowed(self, s: S3, i: Interface) -> bool {
        use S3::*;
        match self {
            Call3::EnterInit => s == Instantiated,
            Call3::Set => matches!(s, Instantiated | Init | Event | Step | ClockActivation),
            Call3::ExitInit => s == Init,
            Call3::EnterEventMode => s == Step && i.event_mode,
            Call3::EnterStepMode | Call3::UpdateDiscrete | Call3::SetClock => s == Event,
            Call3::Step => s == Step,
            Call3::Activate => s == ClockActivation,
            Call3::Terminate => matches!(s, Event | Step | ClockActivation),
            Call3::Get | Call3::Restore | Call3::Reset => true,
        }
    }

    /// The state after the call returned fmi3OK in `s` (`restored`: the state of the FMU
    /// state set by a restore).
    fn next(self, s: S3, i: Interface, restored: Option<S3>) -> S3 {
        match self {
            Call3::EnterInit => S3::Init,
            Call3::ExitInit if i.se => S3::ClockActivation,
            Call3::ExitInit if i.event_mode => S3::Event,
            Call3::ExitInit => S3::Step,
            Call3::EnterEventMode => S3::Event,
            Call3::EnterStepMode => S3::Step,
            Call3::Terminate => S3::Terminated,
            Call3::Reset => S3::Instantiated,
            Call3::Restore => restored.expect("a restore of a state of known FMI 3.0 state"),
            Call3::Set
            | Call3::Step
            | Call3::Activate
            | Call3::UpdateDiscrete
            | Call3::SetClock
            | Call3::Get => s,
        }
    }
}

/// Seeds for [`call_sequence`]: a Co-Simulation run, an event-mode run, a Scheduled
/// Execution run, each with a state save/restore and a divergence.
pub fn call_seeds() -> Vec<Vec<u8>> {
    let mut cs = vec![0u8, 0, 0, 2];
    for _ in 0..20 {
        cs.extend_from_slice(&[1, 1, 2, 6, 1, 14]);
    }
    cs.extend_from_slice(&[11, 1, 1, 8, 6, 1, 12, 0, 13, 5, 1, 15, 1]);
    let mut ev = vec![2u8, 0, 0, 2];
    for _ in 0..10 {
        ev.extend_from_slice(&[10, 9, 5, 6, 1, 4]);
    }
    let mut se = vec![1u8, 0, 0, 2];
    for k in 0..20u8 {
        se.extend_from_slice(&[1, 1, 2, 8, u8::from(k > 0)]);
    }
    se.extend_from_slice(&[11, 1, 1, 8, 8, 1, 12, 0, 14, 15, 0]);
    // calls out of order, a bad step size, a huge and a non-finite value, a restored state
    let bad = vec![
        0x80u8, 6, 1, 2, 5, 4, 9, 12, 0, 13, 3, 1, 0, 0, 1, 0, 8, 2, 7, 9, 1, 3, 10, 6, 1, 14, 3,
        5, 3, 11, 15, 1, 14, 12, 0,
    ];
    vec![cs, ev, se, bad]
}
