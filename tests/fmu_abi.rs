//! The controller FMU `UdeSmcController` through its exported C ABI.
//!
//! The `fmi2*` functions come from `tests/common/fmi_c.rs`, which expands the shipped
//! binary's one line (`fmi_layer::export_fmi2!(udesmc::fmu::ControllerFmu)`, as in
//! `fmus/controller-fmi2`); every call goes through the real `extern "C"` shims, with a
//! logger that captures every message.
//!
//! Covered: instantiation (resources folder as a file: URI or a plain path, none, an
//! unusable location, a folder without config.toml, wrong GUID, a foreign config, NULL
//! memory callbacks and logger),
//! state-machine basics, every controller-specific refusal with its message, design
//! failures at `fmi2ExitInitializationMode` and their roll-back, time mismatch at
//! `fmi2DoStep`, non-finite inputs, FMU state get/set and (de)serialization (bit-exact,
//! truncated / corrupted blobs), `fmi2Reset`, interleaved instances, and the sample
//! timing documented at the top of `src/fmu/mod.rs`.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::{Path, PathBuf};
use std::ptr::{null, null_mut};
use std::sync::{Mutex, OnceLock};

use fmi_layer::fmi2::abi::{
    CallbackFunctions, CallbackLogger, Component, FMI2_CO_SIMULATION, FmuState,
};
use fmi_layer::{Causality, ModelDescription};
use udesmc::config::Config;

#[path = "common/fmi_c.rs"]
mod fmi_c;
use fmi_c::*;

const OK: c_int = 0;
const WARNING: c_int = 1;
const ERROR: c_int = 3;

/// The sample period of the default configuration.
const TS: f64 = 1e-3;

// ------------------------------------------------------------------ logger

/// One captured logger call.
#[derive(Debug, Clone)]
struct Record {
    status: c_int,
    message: String,
}

#[derive(Default)]
struct Sink {
    records: Mutex<Vec<Record>>,
}

// `fmi2CallbackLogger` is C-variadic; stable Rust cannot define a variadic function, so
// the logger takes the one extra pointer the layer always passes (format "%s" + message).
// Calling it through the variadic pointer type is ABI-compatible on x86_64 and aarch64
// Linux, not on aarch64 Apple (see fmi-layer/tests/common/mod.rs).
#[cfg(all(target_arch = "aarch64", target_vendor = "apple"))]
compile_error!("the test logger is not ABI-compatible with a variadic call on aarch64 Apple");

extern "C" fn test_logger(
    env: *mut c_void,
    _instance: *const c_char,
    status: c_int,
    _category: *const c_char,
    _format: *const c_char,
    message: *const c_char,
) {
    // SAFETY: the layer passes valid NUL-terminated strings and our own Sink as env.
    let message = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    let sink = unsafe { &*(env as *const Sink) };
    sink.records
        .lock()
        .unwrap()
        .push(Record { status, message });
}

fn callbacks(sink: &Sink) -> CallbackFunctions {
    // SAFETY: see `test_logger`.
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
        >(test_logger)
    };
    CallbackFunctions {
        logger: Some(logger),
        allocate_memory: Some(test_alloc),
        free_memory: Some(test_free),
        step_finished: None,
        component_environment: sink as *const Sink as *mut c_void,
    }
}

// ------------------------------------------------------------------ the model's table

fn desc() -> &'static ModelDescription {
    static D: OnceLock<ModelDescription> = OnceLock::new();
    D.get_or_init(|| udesmc::fmu::description(&Config::default_quanser()).unwrap())
}

fn guid() -> String {
    desc().guid.clone()
}

/// The Real value reference of a variable, by name.
fn vr(name: &str) -> u32 {
    let v = desc()
        .variables
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"));
    v.value_reference
}

/// Every output's value reference, in table order.
fn outputs() -> Vec<u32> {
    desc()
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.value_reference)
        .collect()
}

const FILTER_ORDER: u32 = udesmc::fmu::int_vr::FILTER_ORDER;
const OBSERVER_DESIGN: u32 = udesmc::fmu::int_vr::OBSERVER_DESIGN;

// ------------------------------------------------------------------ resources folders

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("udesmc-fmu-abi-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn uri(p: &Path) -> String {
    let s = p.display().to_string();
    assert!(!s.contains(['%', ' ', '?', '#']), "{s}");
    // file:///path on Unix, file:///C:/path on Windows
    if cfg!(windows) {
        format!("file:///{}", s.replace('\\', "/"))
    } else {
        assert!(s.starts_with('/'), "{s}");
        format!("file://{s}")
    }
}

fn repo_file(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap()
}

/// A resources folder holding `configs/quanser-2dsfj.toml` as `config.toml` (made once).
fn quanser_resources() -> &'static str {
    static R: OnceLock<String> = OnceLock::new();
    R.get_or_init(|| {
        let d = temp_dir("quanser");
        std::fs::write(
            d.join("config.toml"),
            repo_file("configs/quanser-2dsfj.toml"),
        )
        .unwrap();
        uri(&d)
    })
}

// ------------------------------------------------------------------ host side

/// One instance plus its log.
struct Fmu {
    c: Component,
    sink: Box<Sink>,
}

/// `fmi2Instantiate`; the sink is returned even when the instance is NULL.
fn instantiate(resources: Option<&str>, guid: &str, logging_on: bool) -> (Component, Box<Sink>) {
    let sink = Box::new(Sink::default());
    let cb = callbacks(&sink);
    let name = CString::new("ctrl").unwrap();
    let guid = CString::new(guid).unwrap();
    let res = resources.map(|r| CString::new(r).unwrap());
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            res.as_ref().map_or(null(), |r| r.as_ptr()),
            &cb,
            0,
            c_int::from(logging_on),
        )
    };
    (c, sink)
}

impl Fmu {
    /// An instance from the quanser resources folder, every log category on.
    fn new() -> Fmu {
        let (c, sink) = instantiate(Some(quanser_resources()), &guid(), true);
        assert!(!c.is_null(), "{:?}", sink.records.lock().unwrap());
        let f = Fmu { c, sink };
        assert!(f.errors().is_empty() && f.warnings().is_empty());
        f
    }

    fn messages(&self, status: c_int) -> Vec<String> {
        self.sink
            .records
            .lock()
            .unwrap()
            .iter()
            .filter(|r| r.status == status)
            .map(|r| r.message.clone())
            .collect()
    }
    fn errors(&self) -> Vec<String> {
        self.messages(ERROR)
    }
    fn warnings(&self) -> Vec<String> {
        self.messages(WARNING)
    }
    fn clear(&self) {
        self.sink.records.lock().unwrap().clear();
    }
    /// Exactly one error was logged since the last `clear`, and it contains every needle.
    fn expect_error(&self, needles: &[&str]) {
        let e = self.errors();
        assert_eq!(e.len(), 1, "expected one error, got {e:?}");
        for n in needles {
            assert!(e[0].contains(n), "error {:?} does not contain {n:?}", e[0]);
        }
        self.clear();
    }

    fn set(&self, vrs: &[u32], vals: &[f64]) -> c_int {
        assert_eq!(vrs.len(), vals.len());
        unsafe { fmi2SetReal(self.c, vrs.as_ptr(), vrs.len(), vals.as_ptr()) }
    }
    fn set1(&self, vr: u32, v: f64) -> c_int {
        self.set(&[vr], &[v])
    }
    fn set_int(&self, vr: u32, v: i32) -> c_int {
        unsafe { fmi2SetInteger(self.c, &vr, 1, &v) }
    }
    fn get(&self, vr: u32) -> f64 {
        let mut v = f64::NAN;
        assert_eq!(unsafe { fmi2GetReal(self.c, &vr, 1, &mut v) }, OK);
        v
    }
    fn get_int(&self, vr: u32) -> i32 {
        let mut v = -99;
        assert_eq!(unsafe { fmi2GetInteger(self.c, &vr, 1, &mut v) }, OK);
        v
    }
    /// Every output, as bit patterns.
    fn output_bits(&self) -> Vec<u64> {
        let vrs = outputs();
        let mut v = vec![0.0; vrs.len()];
        assert_eq!(
            unsafe { fmi2GetReal(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) },
            OK
        );
        v.iter().map(|x| x.to_bits()).collect()
    }
    fn setup(&self, start: f64) -> c_int {
        unsafe { fmi2SetupExperiment(self.c, 0, 0.0, start, 0, 0.0) }
    }
    fn enter(&self) -> c_int {
        unsafe { fmi2EnterInitializationMode(self.c) }
    }
    fn exit(&self) -> c_int {
        unsafe { fmi2ExitInitializationMode(self.c) }
    }
    /// Setup (start 0), enter and exit initialization mode.
    fn init(&self) {
        assert_eq!(self.setup(0.0), OK);
        assert_eq!(self.enter(), OK);
        assert_eq!(self.exit(), OK, "{:?}", self.errors());
    }
    fn step(&self, t: f64, h: f64) -> c_int {
        unsafe { fmi2DoStep(self.c, t, h, 1) }
    }
    fn get_state(&self) -> FmuState {
        let mut s: FmuState = null_mut();
        assert_eq!(unsafe { fmi2GetFMUstate(self.c, &mut s) }, OK);
        assert!(!s.is_null());
        s
    }
    fn set_state(&self, s: FmuState) {
        assert_eq!(unsafe { fmi2SetFMUstate(self.c, s) }, OK);
    }
    fn free_state(&self, mut s: FmuState) {
        assert_eq!(unsafe { fmi2FreeFMUstate(self.c, &mut s) }, OK);
    }
    fn serialize_state(&self, s: FmuState) -> Vec<u8> {
        let mut n = 0usize;
        assert_eq!(unsafe { fmi2SerializedFMUstateSize(self.c, s, &mut n) }, OK);
        let mut b = vec![0u8; n];
        assert_eq!(
            unsafe { fmi2SerializeFMUstate(self.c, s, b.as_mut_ptr().cast(), n) },
            OK
        );
        b
    }
    /// The serialized current state (through a temporary FMU state).
    fn serialize(&self) -> Vec<u8> {
        let s = self.get_state();
        let b = self.serialize_state(s);
        self.free_state(s);
        b
    }
    /// `fmi2DeSerializeFMUstate` into a new FMU state (NULL on refusal).
    fn deserialize(&self, b: &[u8]) -> (c_int, FmuState) {
        let mut s: FmuState = null_mut();
        let st = unsafe { fmi2DeSerializeFMUstate(self.c, b.as_ptr().cast(), b.len(), &mut s) };
        (st, s)
    }
    /// Deserialize and set, then free the FMU state.
    fn restore(&self, b: &[u8]) {
        let (st, s) = self.deserialize(b);
        assert_eq!(st, OK, "{:?}", self.errors());
        self.set_state(s);
        self.free_state(s);
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) }
    }
}

/// A deterministic, non-trivial input sequence (y in rad, u_m in rad).
fn inputs(k: usize) -> (f64, f64) {
    let t = k as f64 * TS;
    (
        0.02 * (7.0 * t).sin() + 1e-3 * (0.7 * k as f64).cos(),
        0.05 * (2.0 * t).sin() + 0.01,
    )
}

/// `n` control cycles at h = T_s starting at sample `k0` and time `*t`: set y and u_m,
/// record every output, `fmi2DoStep`. Returns the recorded outputs per cycle.
fn run_cycles(
    f: &Fmu,
    k0: usize,
    n: usize,
    t: &mut f64,
    inp: impl Fn(usize) -> (f64, f64),
) -> Vec<Vec<u64>> {
    let (y, um) = (vr("y"), vr("u_m"));
    (k0..k0 + n)
        .map(|k| {
            let (yk, umk) = inp(k);
            assert_eq!(f.set(&[y, um], &[yk, umk]), OK);
            let out = f.output_bits();
            assert_eq!(f.step(*t, TS), OK, "{:?}", f.errors());
            *t += TS;
            out
        })
        .collect()
}

// ------------------------------------------------------------------ instantiation

#[test]
fn instantiate_with_and_without_resources() {
    let g = guid();
    // the real resources folder: no warning, the configuration's values
    let (c, sink) = instantiate(Some(quanser_resources()), &g, true);
    let with = Fmu { c, sink };
    assert!(!with.c.is_null());
    assert!(with.warnings().is_empty() && with.errors().is_empty());
    assert_eq!(with.enter(), OK);
    assert_eq!(with.get(vr("sample_period")), 1e-3);
    assert_eq!(with.get(vr("observer_bandwidth")), 35.0);
    assert_eq!(with.get(vr("k")), 10.0);
    assert_eq!(with.get_int(FILTER_ORDER), 2);
    assert_eq!(with.get_int(OBSERVER_DESIGN), 0);
    assert_eq!(with.exit(), OK);

    // no resource location: the built-in default, with a warning
    let (c, sink) = instantiate(None, &g, true);
    let without = Fmu { c, sink };
    assert!(!without.c.is_null());
    let w = without.warnings();
    assert!(
        w.iter().any(|m| m.contains("no fmuResourceLocation given")),
        "{w:?}"
    );
    assert!(
        w.iter().any(|m| m.contains(
            "no config.toml in the resources (no resource location); using the built-in quanser-2dsfj configuration"
        )),
        "{w:?}"
    );
    assert!(without.errors().is_empty());
    without.init();

    // a resources folder without config.toml: refused, naming the path (no fallback to
    // the built-in configuration; see unusable_resource_location_is_refused_and_named)
    let empty = temp_dir("empty");
    let (c, sink) = instantiate(Some(&uri(&empty)), &g, true);
    assert!(c.is_null());
    Fmu { c, sink }.expect_error(&[&format!(
        "cannot read the configuration {}",
        empty.join("config.toml").display()
    )]);

    // both run identically
    let mut t = [0.0; 2];
    let a = run_cycles(&with, 0, 50, &mut t[0], inputs);
    let b = run_cycles(&without, 0, 50, &mut t[1], inputs);
    assert_eq!(a, b);

    // with logging off the warnings are not forwarded
    let (c, sink) = instantiate(None, &g, false);
    let quiet = Fmu { c, sink };
    assert!(!quiet.c.is_null());
    assert!(quiet.sink.records.lock().unwrap().is_empty());
}

#[test]
fn wrong_guid_or_foreign_configuration_is_refused() {
    let (c, sink) = instantiate(
        Some(quanser_resources()),
        "{00000000-0000-0000-0000-000000000000}",
        true,
    );
    assert!(c.is_null());
    let f = Fmu { c, sink }; // FreeInstance(NULL) is a no-op
    f.expect_error(&[
        "fmi2Instantiate: GUID mismatch",
        "{00000000-0000-0000-0000-000000000000}",
        &guid(),
    ]);

    // the resources' config.toml is really used: the paper's configuration has another GUID
    let paper = temp_dir("paper");
    std::fs::write(
        paper.join("config.toml"),
        repo_file("configs/paper-table1.toml"),
    )
    .unwrap();
    let paper_guid = udesmc::fmu::description(
        &Config::from_toml_str(&repo_file("configs/paper-table1.toml")).unwrap(),
    )
    .unwrap()
    .guid;
    assert_ne!(paper_guid, guid());
    let (c, sink) = instantiate(Some(&uri(&paper)), &guid(), true);
    assert!(c.is_null());
    Fmu { c, sink }.expect_error(&["GUID mismatch"]);
    let (c, sink) = instantiate(Some(&uri(&paper)), &paper_guid, true);
    assert!(!c.is_null());
    drop(Fmu { c, sink });

    // an unreadable configuration: NULL with the parser's reason
    let broken = temp_dir("broken");
    std::fs::write(broken.join("config.toml"), "sample_period = [").unwrap();
    let (c, sink) = instantiate(Some(&uri(&broken)), &guid(), true);
    assert!(c.is_null());
    Fmu { c, sink }.expect_error(&[
        "fmi2Instantiate: UdeSmcController could not be instantiated: configuration:",
    ]);
}

// ------------------------------------------------------------------ state machine

#[test]
fn state_machine_basics() {
    let f = Fmu::new();
    let (y, u, k) = (vr("y"), vr("u"), vr("k"));
    // Instantiated
    assert_eq!(f.step(0.0, TS), ERROR);
    f.expect_error(&["fmi2DoStep: illegal call sequence: called in state Instantiated"]);
    assert_eq!(f.exit(), ERROR);
    f.expect_error(&[
        "fmi2ExitInitializationMode: illegal call sequence: called in state Instantiated",
    ]);
    let mut v = 0.0;
    assert_eq!(unsafe { fmi2GetReal(f.c, &u, 1, &mut v) }, ERROR);
    f.expect_error(&["fmi2GetReal: illegal call sequence: called in state Instantiated"]);
    assert_eq!(unsafe { fmi2Terminate(f.c) }, ERROR);
    f.expect_error(&["fmi2Terminate: illegal call sequence: called in state Instantiated"]);
    // parameters and inputs may be set
    assert_eq!(f.set1(k, 12.0), OK);
    assert_eq!(f.set1(y, 0.1), OK);

    // InitializationMode
    assert_eq!(f.setup(0.0), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.setup(0.0), ERROR);
    f.expect_error(&[
        "fmi2SetupExperiment: illegal call sequence: called in state InitializationMode",
    ]);
    assert_eq!(f.enter(), ERROR);
    f.expect_error(&["fmi2EnterInitializationMode: illegal call sequence"]);
    assert_eq!(f.step(0.0, TS), ERROR);
    f.expect_error(&["fmi2DoStep: illegal call sequence: called in state InitializationMode"]);
    assert_eq!(f.get(k), 12.0);
    assert_eq!(f.get(y), 0.1);
    assert_eq!(f.get(u), 0.0, "no controller yet: u is 0");

    // StepComplete
    assert_eq!(f.exit(), OK);
    // k is tunable (tests below); observer_bandwidth needs a new design: fixed
    assert_eq!(f.set1(vr("observer_bandwidth"), 13.0), ERROR);
    f.expect_error(&[
        "'observer_bandwidth'",
        "is a fixed parameter and can only be set before fmi2ExitInitializationMode",
    ]);
    assert_eq!(f.set_int(FILTER_ORDER, 1), ERROR);
    f.expect_error(&["'filter_order'", "is a fixed parameter"]);
    assert_eq!(f.set1(u, 0.5), ERROR);
    f.expect_error(&["'u'", "is an output and can never be set"]);
    assert_eq!(f.set1(vr("x_hat[1]"), 0.5), ERROR);
    f.expect_error(&["'x_hat[1]'", "is an output and can never be set"]);
    assert_eq!(f.get(k), 12.0);
    assert_eq!(f.set1(y, 0.2), OK);
    assert_eq!(f.step(0.0, TS), OK);
    assert_eq!(f.step(TS, -TS), ERROR);
    f.expect_error(&["communicationStepSize = -0.001 finite and > 0"]);
    assert_eq!(f.exit(), ERROR);
    f.expect_error(&[
        "fmi2ExitInitializationMode: illegal call sequence: called in state StepComplete",
    ]);

    // Terminated
    assert_eq!(unsafe { fmi2Terminate(f.c) }, OK);
    assert_eq!(f.step(TS, TS), ERROR);
    f.expect_error(&["fmi2DoStep: illegal call sequence: called in state Terminated"]);
    assert_eq!(f.set1(y, 0.3), ERROR);
    f.expect_error(&["fmi2SetReal: illegal call sequence: called in state Terminated"]);
    let _ = f.get(u); // reading is allowed

    // Reset: Instantiated again, usable
    assert_eq!(unsafe { fmi2Reset(f.c) }, OK);
    assert_eq!(f.step(0.0, TS), ERROR);
    f.expect_error(&["called in state Instantiated"]);
    f.init();
    assert_eq!(f.step(0.0, TS), OK);
    assert!(f.errors().is_empty());
}

// ------------------------------------------------------------------ refusals

#[test]
fn controller_specific_refusals_at_set_leave_the_value() {
    let f = Fmu::new();
    let (k, ts, bw, y) = (
        vr("k"),
        vr("sample_period"),
        vr("observer_bandwidth"),
        vr("y"),
    );
    assert_eq!(f.setup(0.0), OK);
    assert_eq!(f.enter(), OK);
    for (vr_, name, bad, msg) in [
        (k, "k", 0.0, "k[1] must be > 0, got 0"),
        (k, "k", -1.5, "k[1] must be > 0, got -1.5"),
        (ts, "sample_period", 0.0, "sample_period must be > 0, got 0"),
        (
            ts,
            "sample_period",
            -1e-3,
            "sample_period must be > 0, got -0.001",
        ),
        (
            bw,
            "observer_bandwidth",
            0.0,
            "observer_bandwidth must be > 0, got 0",
        ),
        (
            bw,
            "observer_bandwidth",
            -35.0,
            "observer_bandwidth must be > 0, got -35",
        ),
    ] {
        let before = f.get(vr_);
        assert_eq!(f.set1(vr_, bad), ERROR);
        f.expect_error(&[
            "fmi2SetReal: value",
            &format!("for variable '{name}' (vr {vr_}) refused: {msg}; nothing was set"),
        ]);
        assert_eq!(f.get(vr_).to_bits(), before.to_bits());
    }
    // two-phase: a valid first element is not applied when the second is refused
    assert_eq!(f.set(&[y, k], &[0.7, 0.0]), ERROR);
    f.expect_error(&["k[1] must be > 0"]);
    assert_eq!(f.get(y), 0.0);

    for (vr_, name, bad, msg) in [
        (
            FILTER_ORDER,
            "filter_order",
            5,
            "filter_order must be 0..=4, got 5",
        ),
        (
            FILTER_ORDER,
            "filter_order",
            -1,
            "filter_order must be 0..=4, got -1",
        ),
        (
            OBSERVER_DESIGN,
            "observer_design",
            3,
            "observer_design must be 0, 1 or 2, got 3",
        ),
        (
            OBSERVER_DESIGN,
            "observer_design",
            -1,
            "observer_design must be 0, 1 or 2, got -1",
        ),
    ] {
        let before = f.get_int(vr_);
        assert_eq!(f.set_int(vr_, bad), ERROR);
        f.expect_error(&[
            "fmi2SetInteger: value",
            &format!("for variable '{name}' (vr {vr_}) refused: {msg}; nothing was set"),
        ]);
        assert_eq!(f.get_int(vr_), before);
    }
    // the same refusals in Instantiated (before any experiment)
    let g = Fmu::new();
    assert_eq!(g.set1(k, 0.0), ERROR);
    g.expect_error(&["k[1] must be > 0, got 0"]);
    assert_eq!(g.set_int(FILTER_ORDER, 5), ERROR);
    g.expect_error(&["filter_order must be 0..=4, got 5"]);

    // nothing of it stuck: the instance runs exactly as a fresh one
    assert_eq!(f.exit(), OK);
    let twin = Fmu::new();
    twin.init();
    let (mut t1, mut t2) = (0.0, 0.0);
    assert_eq!(
        run_cycles(&f, 0, 100, &mut t1, inputs),
        run_cycles(&twin, 0, 100, &mut t2, inputs)
    );
}

/// The index (0-based) of a row of B that is zero (the companion form has three).
fn zero_row_of_b(f: &Fmu) -> usize {
    (1..=4)
        .find(|&i| f.get(vr(&format!("B[{i},1]"))) == 0.0)
        .expect("a zero row of B")
}

#[test]
fn design_failure_at_exit_is_logged_and_rolled_back() {
    let twin = Fmu::new();
    twin.init();
    let (mut t_twin, mut t) = (0.0, 0.0);
    let reference = run_cycles(&twin, 0, 100, &mut t_twin, inputs);

    let f = Fmu::new();
    assert_eq!(f.setup(0.0), OK);
    assert_eq!(f.enter(), OK);
    let u_min = vr("u_min");

    // u_min >= u_max
    assert_eq!(f.set1(u_min, 1.0), OK);
    assert_eq!(f.exit(), ERROR);
    f.expect_error(&[
        "fmi2ExitInitializationMode: invalid design specification: u_min[1] = 1 must be below u_max[1] = 0.94",
    ]);
    // still in InitializationMode: no step, but the parameters can be fixed
    assert_eq!(f.step(0.0, TS), ERROR);
    f.expect_error(&["called in state InitializationMode"]);
    assert_eq!(f.set1(u_min, 0.94), OK);
    assert_eq!(f.exit(), ERROR);
    f.expect_error(&["u_min[1] = 0.94 must be below u_max[1] = 0.94"]);
    assert_eq!(f.set1(u_min, -0.94), OK);

    // A_m off the range of B: matching condition (9)
    let i = zero_row_of_b(&f);
    let am = vr(&format!("A_m[{i},{i}]"));
    let am0 = f.get(am);
    assert_eq!(f.set1(am, am0 + 1.0), OK);
    assert_eq!(f.exit(), ERROR);
    f.expect_error(&[
        "fmi2ExitInitializationMode: matching condition (9) A_m - A = B M does not hold: relative residual",
    ]);
    assert_eq!(f.set1(am, am0), OK);

    // B_m off the range of B: matching condition (10)
    let bm = vr(&format!("B_m[{i},1]"));
    assert_eq!(f.set1(bm, 1.0), OK);
    assert_eq!(f.exit(), ERROR);
    f.expect_error(&["matching condition (10) B_m = B N does not hold"]);
    assert_eq!(f.set1(bm, 0.0), OK);

    // fixed: the instance initializes and runs exactly as one that never failed
    assert_eq!(f.exit(), OK, "{:?}", f.errors());
    assert_eq!(run_cycles(&f, 0, 100, &mut t, inputs), reference);
    assert!(f.errors().is_empty());
}

#[test]
fn do_step_at_the_wrong_time_names_both_times() {
    let f = Fmu::new();
    f.init();
    assert_eq!(f.step(0.0, TS), OK);
    assert_eq!(f.step(0.5, TS), ERROR);
    f.expect_error(&[
        "fmi2DoStep: step [0.5, 0.5 + 0.001) failed",
        "currentCommunicationPoint 0.5 does not match the controller time 0.001",
        "the instance is now in state Error",
    ]);
    // in Error: no step, reading allowed, reset recovers
    assert_eq!(f.step(TS, TS), ERROR);
    f.expect_error(&["fmi2DoStep: illegal call sequence: called in state Error"]);
    let _ = f.output_bits();
    assert_eq!(unsafe { fmi2Reset(f.c) }, OK);
    f.init();
    // repeating a step (t behind the controller time) is refused as well
    assert_eq!(f.step(0.0, TS), OK);
    assert_eq!(f.step(0.0, TS), ERROR);
    f.expect_error(&["currentCommunicationPoint 0 does not match the controller time 0.001"]);
}

/// A step spanning more samples than one call runs (h = 1e300 looped for ever, found by
/// the controller_calls fuzz target) is refused at once, the instance as it was; the
/// largest allowed step runs.
#[test]
fn a_step_of_too_many_samples_is_refused_and_changes_nothing() {
    let (a, b) = (Fmu::new(), Fmu::new());
    a.init();
    b.init();
    let (mut ta, mut tb) = (0.0, 0.0);
    run_cycles(&a, 0, 10, &mut ta, inputs);
    run_cycles(&b, 0, 10, &mut tb, inputs);
    let (before, outputs_before) = (a.serialize(), a.output_bits());
    for h in [
        (udesmc::fmu::MAX_SAMPLES_PER_STEP + 2.0) * TS,
        1e300,
        f64::MAX,
    ] {
        a.clear();
        let start = std::time::Instant::now();
        assert_eq!(a.step(ta, h), ERROR, "h = {h}");
        assert!(
            start.elapsed().as_secs() < 5,
            "h = {h}: the refusal took {:?}",
            start.elapsed()
        );
        a.expect_error(&["samples of 0.001 s, more than the 1e7 one fmi2DoStep runs; split it"]);
        // every output (u, sigma, x_hat, e_hat, ...) as before: nothing ran
        assert_eq!(
            a.output_bits(),
            outputs_before,
            "h = {h}: a refused step changed the outputs"
        );
        assert_eq!(unsafe { fmi2Reset(a.c) }, OK);
        a.init();
        run_cycles(&a, 0, 10, &mut 0.0, inputs);
        assert_eq!(a.serialize(), before);
    }
    // a long step within the bound runs (1e5 samples)
    assert_eq!(a.step(ta, 1e5 * TS), OK, "{:?}", a.errors());
    assert_eq!(b.step(tb, 1e5 * TS), OK);
    assert_eq!(a.serialize(), b.serialize());
}

#[test]
fn non_finite_input_is_refused_and_changes_nothing() {
    let (a, b) = (Fmu::new(), Fmu::new());
    a.init();
    b.init();
    let (y, um) = (vr("y"), vr("u_m"));
    let (mut ta, mut tb) = (0.0, 0.0);
    assert_eq!(
        run_cycles(&a, 0, 50, &mut ta, inputs),
        run_cycles(&b, 0, 50, &mut tb, inputs)
    );
    let before = a.serialize();
    for (vals, what) in [
        ([f64::NAN, 0.3], "value NaN for variable 'y'"),
        ([f64::INFINITY, 0.3], "value inf for variable 'y'"),
        ([0.3, f64::NEG_INFINITY], "value -inf for variable 'u_m'"),
    ] {
        assert_eq!(a.set(&[y, um], &vals), ERROR);
        a.expect_error(&[what, "refused: not finite; nothing was set"]);
        assert_eq!(a.serialize(), before, "a refused value changed the state");
    }
    // the next valid cycles continue exactly as the twin that never saw the bad values
    assert_eq!(
        run_cycles(&a, 50, 100, &mut ta, inputs),
        run_cycles(&b, 50, 100, &mut tb, inputs)
    );
    assert!(a.errors().is_empty());
}

// ------------------------------------------------------------------ FMU state

#[test]
fn fmu_state_get_set_and_serialization_round_trips_are_bit_exact() {
    let a = Fmu::new();
    a.init();
    let mut t = 0.0;
    run_cycles(&a, 0, 150, &mut t, inputs);
    // snapshot at a pending sample with this sample's inputs already set
    let (yk, umk) = inputs(150);
    assert_eq!(a.set(&[vr("y"), vr("u_m")], &[yk, umk]), OK);
    let t_snap = t;
    let s = a.get_state();
    let blob = a.serialize_state(s);
    let original = run_cycles(&a, 150, 200, &mut t, inputs);

    // fmi2SetFMUstate on the same instance
    a.set_state(s);
    let mut t2 = t_snap;
    assert_eq!(run_cycles(&a, 150, 200, &mut t2, inputs), original);
    a.free_state(s);

    // DeSerialize into the same instance
    a.restore(&blob);
    let mut t3 = t_snap;
    assert_eq!(run_cycles(&a, 150, 200, &mut t3, inputs), original);

    // DeSerialize into a fresh instance (never initialized)
    let b = Fmu::new();
    b.restore(&blob);
    assert_eq!(b.serialize(), blob, "re-serializing gives the same bytes");
    let mut t4 = t_snap;
    assert_eq!(run_cycles(&b, 150, 200, &mut t4, inputs), original);
    assert!(a.errors().is_empty() && b.errors().is_empty());

    // between samples (h = 0.4 ms): the held u and the sample phase survive the trip
    let c = Fmu::new();
    c.init();
    let mut tc = 0.0;
    run_cycles(&c, 0, 10, &mut tc, inputs);
    assert_eq!(c.step(tc, 0.4e-3), OK);
    tc += 0.4e-3;
    let mid = c.serialize();
    let d = Fmu::new();
    d.restore(&mid);
    for f in [&c, &d] {
        assert_eq!(f.step(tc, 0.6e-3), OK);
    }
    let mut t_next = [tc + 0.6e-3; 2];
    assert_eq!(
        run_cycles(&c, 11, 200, &mut t_next[0], inputs),
        run_cycles(&d, 11, 200, &mut t_next[1], inputs)
    );
}

#[test]
fn fmu_state_of_an_uninitialized_instance_keeps_its_parameters() {
    let a = Fmu::new();
    assert_eq!(a.set1(vr("k"), 20.0), OK);
    assert_eq!(a.set_int(FILTER_ORDER, 1), OK);
    let blob = a.serialize();
    let b = Fmu::new();
    b.restore(&blob);
    for f in [&a, &b] {
        f.init();
        assert_eq!(f.get(vr("k")), 20.0);
        assert_eq!(f.get_int(FILTER_ORDER), 1);
    }
    let (mut ta, mut tb) = (0.0, 0.0);
    assert_eq!(
        run_cycles(&a, 0, 200, &mut ta, inputs),
        run_cycles(&b, 0, 200, &mut tb, inputs)
    );
}

#[test]
fn truncated_or_corrupted_blobs_are_refused() {
    let a = Fmu::new();
    a.init();
    let mut t = 0.0;
    run_cycles(&a, 0, 20, &mut t, inputs);
    let blob = a.serialize();
    let check = |bytes: &[u8], needle: &str| {
        let (st, s) = a.deserialize(bytes);
        assert_eq!(st, ERROR);
        assert!(s.is_null(), "nothing is allocated on refusal");
        a.expect_error(&["fmi2DeSerializeFMUstate", needle]);
        assert_eq!(a.serialize(), blob, "a refused blob changed the instance");
    };
    check(&[], "truncated FMU state: 0 bytes");
    check(&blob[..10], "truncated FMU state: 10 bytes");
    check(&blob[..blob.len() / 2], "truncated");
    check(
        &blob[..blob.len() - 1],
        "truncated FMU state: header announces",
    );
    let mut longer = blob.clone();
    longer.push(0);
    check(&longer, "1 trailing bytes");
    let mut flipped = blob.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x10;
    check(&flipped, "corrupted FMU state: checksum mismatch");
    let mut magic = blob.clone();
    magic[0] = b'X';
    check(&magic, "bad magic bytes");

    // a well-formed envelope (valid checksum) whose payload does not design: u_max = -0.94
    let recrc = |mut b: Vec<u8>| {
        let n = b.len() - 4;
        let crc = fmi_layer::envelope::crc32(&b[..n]);
        b[n..].copy_from_slice(&crc.to_le_bytes());
        b
    };
    let pat = 0.94f64.to_bits().to_le_bytes();
    let hits: Vec<usize> = (0..blob.len() - 8)
        .filter(|&i| blob[i..i + 8] == pat)
        .collect();
    assert_eq!(hits.len(), 1, "u_max appears once in the blob");
    let mut bad = blob.clone();
    bad[hits[0]..hits[0] + 8].copy_from_slice(&(-0.94f64).to_bits().to_le_bytes());
    check(
        &recrc(bad),
        "the model refused the FMU state payload: serialized parameters no longer design: invalid design specification: u_min[1] = -0.94 must be below u_max[1] = -0.94",
    );
    // a payload cut short inside a well-formed envelope
    let mut short = blob[..blob.len() - 4 - 8].to_vec();
    let g = guid().len();
    let len_at = 8 + 4 + 4 + g;
    let plen = u64::from_le_bytes(short[len_at..len_at + 8].try_into().unwrap());
    short[len_at..len_at + 8].copy_from_slice(&(plen - 8).to_le_bytes());
    short.extend_from_slice(&[0; 4]);
    check(&recrc(short), "the model refused the FMU state payload");

    // the untouched blob is still accepted
    a.restore(&blob);
    let mut t2 = t;
    let b = Fmu::new();
    b.restore(&blob);
    let mut t3 = t;
    assert_eq!(
        run_cycles(&a, 20, 50, &mut t2, inputs),
        run_cycles(&b, 20, 50, &mut t3, inputs)
    );
}

// ------------------------------------------------------------------ reset, instances

#[test]
fn reset_returns_to_a_fresh_instance() {
    let a = Fmu::new();
    assert_eq!(a.set1(vr("k"), 20.0), OK);
    assert_eq!(a.set_int(FILTER_ORDER, 1), OK);
    assert_eq!(a.setup(0.5), OK);
    assert_eq!(a.enter(), OK);
    assert_eq!(a.exit(), OK);
    let mut t = 0.5;
    run_cycles(&a, 0, 100, &mut t, |k| (inputs(k).0 * 3.0, 0.2));
    assert_eq!(unsafe { fmi2Reset(a.c) }, OK);
    // parameters back to their start values, and the start time back to 0
    assert_eq!(a.enter(), OK);
    assert_eq!(a.get(vr("k")), 10.0);
    assert_eq!(a.get_int(FILTER_ORDER), 2);
    assert_eq!(a.get(vr("y")), 0.0);
    assert_eq!(a.get(vr("u_m")), 0.0);
    assert_eq!(a.exit(), OK);
    let fresh = Fmu::new();
    fresh.init();
    let (mut ta, mut tb) = (0.0, 0.0);
    assert_eq!(
        run_cycles(&a, 0, 200, &mut ta, inputs),
        run_cycles(&fresh, 0, 200, &mut tb, inputs)
    );
    assert_eq!(a.serialize(), fresh.serialize());
}

#[test]
fn interleaved_instances_are_independent() {
    let other = |k: usize| {
        let (y, um) = inputs(k + 17);
        (-2.0 * y, 0.5 * um - 0.02)
    };
    // solo runs
    let solo_a = Fmu::new();
    solo_a.init();
    let solo_b = Fmu::new();
    assert_eq!(solo_b.set1(vr("k"), 25.0), OK);
    solo_b.init();
    let (mut t1, mut t2) = (0.0, 0.0);
    let ra = run_cycles(&solo_a, 0, 200, &mut t1, inputs);
    let rb = run_cycles(&solo_b, 0, 200, &mut t2, other);
    drop((solo_a, solo_b));

    // interleaved, call by call
    let a = Fmu::new();
    let b = Fmu::new();
    assert_eq!(b.set1(vr("k"), 25.0), OK);
    a.init();
    b.init();
    let (y, um) = (vr("y"), vr("u_m"));
    let mut t = 0.0;
    for k in 0..200 {
        let (ya, uma) = inputs(k);
        let (yb, umb) = other(k);
        assert_eq!(a.set1(y, ya), OK);
        assert_eq!(b.set1(y, yb), OK);
        assert_eq!(b.set1(um, umb), OK);
        assert_eq!(a.set1(um, uma), OK);
        let (oa, ob) = (a.output_bits(), b.output_bits());
        assert_eq!(oa, ra[k], "instance a, cycle {k}");
        assert_eq!(ob, rb[k], "instance b, cycle {k}");
        assert_eq!(b.step(t, TS), OK);
        assert_eq!(a.step(t, TS), OK);
        t += TS;
    }
    assert_ne!(ra, rb);
}

// ------------------------------------------------------------------ timing semantics

#[test]
fn u_at_a_pending_sample_depends_on_u_m_but_not_on_y() {
    let f = Fmu::new();
    f.init();
    let (y, um, u) = (vr("y"), vr("u_m"), vr("u"));
    let mut t = 0.0;
    run_cycles(&f, 0, 20, &mut t, inputs);
    // t = 20 ms: a pending sample
    let (yk, umk) = inputs(20);
    assert_eq!(f.set(&[y, um], &[yk, umk]), OK);
    let u0 = f.get(u);
    assert!(u0.abs() < 0.94, "u is not saturated here: {u0}");
    assert_eq!(f.set1(y, 1e3), OK);
    assert_eq!(
        f.get(u).to_bits(),
        u0.to_bits(),
        "u depends on the y just set"
    );
    assert_eq!(f.set1(y, -1e3), OK);
    assert_eq!(
        f.get(u).to_bits(),
        u0.to_bits(),
        "u depends on the y just set"
    );
    assert_eq!(f.set1(um, umk + 1e-4), OK);
    let u1 = f.get(u);
    assert_ne!(
        u1.to_bits(),
        u0.to_bits(),
        "u does not follow the u_m just set"
    );
    // and back
    assert_eq!(f.set1(um, umk), OK);
    assert_eq!(f.get(u).to_bits(), u0.to_bits());
    assert_eq!(f.set1(y, yk), OK);

    // the doStep latches u_k and then consumes y: y(t_k) shows in u at t_(k+1)
    let g = Fmu::new();
    g.init();
    let mut tg = 0.0;
    run_cycles(&g, 0, 20, &mut tg, inputs);
    assert_eq!(g.set(&[y, um], &[yk + 0.01, umk]), OK);
    assert_eq!(g.get(u).to_bits(), u0.to_bits());
    for x in [&f, &g] {
        assert_eq!(x.step(t, TS), OK);
        assert_eq!(x.set(&[y, um], &[inputs(21).0, inputs(21).1]), OK);
    }
    assert_ne!(
        f.get(u).to_bits(),
        g.get(u).to_bits(),
        "y(t_k) reaches u_(k+1)"
    );

    // between samples u is held: neither u_m nor y changes it
    let t_now = t + TS;
    assert_eq!(f.step(t_now, 0.5e-3), OK);
    let held = f.get(u);
    assert_eq!(f.set(&[y, um], &[0.3, 0.4]), OK);
    assert_eq!(
        f.get(u).to_bits(),
        held.to_bits(),
        "u changed between samples"
    );
}

/// Outputs at the sample instants of a run at h = T_s with the inputs of `inputs`.
fn reference_run(n: usize) -> Vec<Vec<u64>> {
    let f = Fmu::new();
    f.init();
    let mut t = 0.0;
    run_cycles(&f, 0, n, &mut t, inputs)
}

#[test]
fn quarter_sample_steps_match_whole_sample_steps() {
    let n = 100;
    let reference = reference_run(n);
    let f = Fmu::new();
    f.init();
    let (y, um, u) = (vr("y"), vr("u_m"), vr("u"));
    let h = TS / 4.0;
    let mut t = 0.0;
    let mut us = Vec::new();
    for (k, expected) in reference.iter().enumerate() {
        let (yk, umk) = inputs(k);
        for j in 0..4 {
            // the inputs are held constant within each ms
            assert_eq!(f.set(&[y, um], &[yk, umk]), OK);
            if j == 0 {
                assert_eq!(&f.output_bits(), expected, "sample {k}");
            }
            us.push(f.get(u).to_bits());
            assert_eq!(f.step(t, h), OK, "{:?}", f.errors());
            t += h;
        }
    }
    // u changes only at every 4th communication point
    let changes: Vec<usize> = (1..us.len()).filter(|&i| us[i] != us[i - 1]).collect();
    assert!(changes.iter().all(|i| i % 4 == 0), "{changes:?}");
    assert!(changes.len() > n / 2, "u hardly changes: {changes:?}");
}

#[test]
fn five_samples_per_step_match_five_single_steps() {
    let (y, um) = (vr("y"), vr("u_m"));
    let a = Fmu::new();
    let b = Fmu::new();
    a.init();
    b.init();
    let (mut ta, mut tb) = (0.0, 0.0);
    for j in 0..40 {
        // inputs held over each 5 ms
        let (yj, umj) = inputs(5 * j);
        for f in [&a, &b] {
            assert_eq!(f.set(&[y, um], &[yj, umj]), OK);
        }
        assert_eq!(a.output_bits(), b.output_bits(), "at {j} x 5 ms");
        assert_eq!(a.step(ta, 5.0 * TS), OK, "{:?}", a.errors());
        ta += 5.0 * TS;
        for _ in 0..5 {
            assert_eq!(b.step(tb, TS), OK);
            tb += TS;
        }
    }
    // the outputs cover the whole controller state (x_hat, e_hat, sigma, x_m)
    assert_eq!(a.output_bits(), b.output_bits());
}

#[test]
fn communication_points_between_samples_land_back_on_the_grid() {
    let n = 100;
    let reference = reference_run(n);
    let f = Fmu::new();
    f.init();
    let (y, um, u) = (vr("y"), vr("u_m"), vr("u"));
    let mut t = 0.0;
    for (k, expected) in reference.iter().enumerate() {
        let (yk, umk) = inputs(k);
        assert_eq!(f.set(&[y, um], &[yk, umk]), OK);
        assert_eq!(&f.output_bits(), expected, "sample {k}");
        let uk = f.get(u);
        assert_eq!(f.step(t, 0.4e-3), OK, "{:?}", f.errors());
        t += 0.4e-3;
        // off the grid: wild inputs change nothing, u is held
        assert_eq!(f.set(&[y, um], &[50.0 + k as f64, -7.0]), OK);
        assert_eq!(f.get(u).to_bits(), uk.to_bits(), "u not held at {t}");
        assert_eq!(f.step(t, 0.6e-3), OK, "{:?}", f.errors());
        t += 0.6e-3;
    }
    // also with a start time off zero: the grid is start + k T_s
    let g = Fmu::new();
    assert_eq!(g.setup(2.5), OK);
    assert_eq!(g.enter(), OK);
    assert_eq!(g.exit(), OK);
    let mut tg = 2.5;
    assert_eq!(run_cycles(&g, 0, n, &mut tg, inputs), reference);
}

#[test]
fn model_structure_u_depends_on_u_m_only() {
    let d = desc();
    let idx = |name: &str| d.index_of(name).unwrap();
    let out_idx: Vec<usize> = d
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i)
        .collect();
    let listed: Vec<usize> = d.outputs.iter().map(|o| o.variable).collect();
    assert_eq!(listed, out_idx, "every output listed once, in order");
    assert!(out_idx.len() > 10);
    for o in &d.outputs {
        let name = &d.variables[o.variable].name;
        if name == "u" {
            assert_eq!(o.depends_on, Some(vec![idx("u_m")]), "{name}");
        } else {
            assert_eq!(o.depends_on, Some(vec![]), "{name}");
        }
    }
    // the GUID the binary checks is the one of this description
    let (c, sink) = instantiate(None, &d.guid, false);
    assert!(!c.is_null());
    drop(Fmu { c, sink });
}

/// The nominal plant, discretized exactly (ZOH) at T_s, to close the loop around the
/// FMU in the long-run tests (an open loop drives u into saturation, where a timing
/// slip would not show).
struct NominalPlant {
    phi: Vec<f64>,
    gamma: Vec<f64>,
    c: Vec<f64>,
    x: Vec<f64>,
}

impl NominalPlant {
    fn new() -> Self {
        let plant = Config::default_quanser().spec().unwrap().plant;
        let (phi, gamma) = udesmc::design::linalg::c2d_zoh(&plant.a, &plant.b, TS);
        let n = plant.n();
        assert_eq!((plant.m(), plant.p()), (1, 1));
        NominalPlant {
            phi: (0..n * n).map(|i| phi[(i / n, i % n)]).collect(),
            gamma: (0..n).map(|i| gamma[(i, 0)]).collect(),
            c: (0..n).map(|j| plant.c[(0, j)]).collect(),
            x: vec![0.0; n],
        }
    }
    fn y(&self) -> f64 {
        self.c.iter().zip(&self.x).map(|(c, x)| c * x).sum()
    }
    fn step(&mut self, u: f64) {
        let n = self.x.len();
        self.x = (0..n)
            .map(|i| {
                (0..n).map(|j| self.phi[i * n + j] * self.x[j]).sum::<f64>() + self.gamma[i] * u
            })
            .collect();
    }
}

/// A reference that keeps u inside the saturation limits.
fn reference(k: usize) -> f64 {
    0.1 * (2.0 * std::f64::consts::PI * k as f64 / 4000.0).sin()
}

/// Closed loop at h = T_s; `time(k)` is the host's communication point of cycle k, or
/// `None` to accumulate `t += T_s` from `start`. Returns u of every cycle.
fn closed_loop(f: &Fmu, start: f64, n: usize, accumulate: bool) -> Vec<f64> {
    let (y, um, u) = (vr("y"), vr("u_m"), vr("u"));
    let mut plant = NominalPlant::new();
    let mut t = start;
    (0..n)
        .map(|k| {
            let tk = if accumulate { t } else { start + k as f64 * TS };
            assert_eq!(f.set(&[y, um], &[plant.y(), reference(k)]), OK);
            let uk = f.get(u);
            plant.step(uk);
            assert_eq!(f.step(tk, TS), OK, "{:?}", f.errors());
            t += TS;
            uk
        })
        .collect()
}

fn started(start: f64) -> Fmu {
    let f = Fmu::new();
    assert_eq!(f.setup(start), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.exit(), OK);
    f
}

/// The first cycle where two runs differ bit-wise, if any.
fn first_difference(a: &[f64], b: &[f64]) -> Option<(usize, f64, f64)> {
    assert_eq!(a.len(), b.len());
    (0..a.len())
        .find(|&k| a[k].to_bits() != b[k].to_bits())
        .map(|k| (k, a[k], b[k]))
}

/// A large start time (100 days and one year in seconds, as building and energy-system
/// co-simulations use; above 2^22 s one unit of roundoff of t exceeds 1e-9 s): samples
/// are still recognised at the communication points that carry them.
#[test]
fn sample_timing_survives_large_start_times() {
    let n = 3000;
    let base = closed_loop(&started(0.0), 0.0, n, false);
    let max_u = base.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    assert!(
        max_u > 1e-3 && max_u < 0.9,
        "u is not in the linear range: {max_u}"
    );
    for start in [8.64e6, 3.1536e7] {
        let run = closed_loop(&started(start), start, n, false);
        assert_eq!(first_difference(&run, &base), None, "start time {start}");
    }
    // Not covered: a host accumulating t += h at such times. From 8.64e6 s its clock
    // loses about 1.6e-10 s per 1 ms step (1e-4 T_s after about 600 steps): a host there
    // must compute t = start + k h, as integer-time masters (libcosim) do.
}

/// 1.1e6 cycles (over 18 minutes of simulated time) with `t += h` accumulated by the
/// host (the drift passes 1e-9 s at cycle 334586 and reaches 1.9e-8 s), against a host
/// computing `t = k T_s`: identical u at every communication point.
#[test]
fn accumulated_host_time_does_not_delay_u() {
    let n = 1_100_000;
    let exact = closed_loop(&started(0.0), 0.0, n, false);
    let accumulated = closed_loop(&started(0.0), 0.0, n, true);
    assert_eq!(first_difference(&accumulated, &exact), None);
    let changes = (1..n).filter(|&k| exact[k] != exact[k - 1]).count();
    assert!(changes > n - 100, "u hardly changes ({changes} of {n})");
}

// ------------------------------------------------------------------ divergence (issue 11, item 2)

/// `y = 1e300` drives the observer to infinity: the step that would leave a state
/// non-finite returns fmi2Error with the reason, the instance keeps its last good state
/// (outputs bit-identical to before the step), and a host holding an FMU state can go
/// back to it and continue.
#[test]
fn a_diverging_step_is_an_error_with_the_last_good_state_kept() {
    let f = Fmu::new();
    f.init();
    let mut t = 0.0;
    run_cycles(&f, 0, 50, &mut t, inputs);
    let saved = f.get_state();
    let good = f.output_bits();
    let (y, u) = (vr("y"), vr("u"));
    assert_eq!(f.set1(y, 1e300), OK);
    let after_set = f.output_bits();
    // the first sample with y = 1e300 overflows (G_y y ~ 1e310)
    f.clear();
    assert_eq!(f.step(t, TS), ERROR);
    f.expect_error(&[
        "fmi2DoStep: step [",
        "the controller diverged: the update would make ",
        "= inf",
        "the controller is back at its state of t = ",
        "the instance is now in state Error",
    ]);
    // nothing made up: every output is what it was before the failing step
    assert_eq!(f.output_bits(), after_set);
    assert!(f.get(u).is_finite());
    // further steps are refused (state Error) ...
    assert_eq!(f.step(t, TS), ERROR);
    f.expect_error(&["illegal call sequence: called in state Error"]);
    // ... until the host restores its FMU state, after which it continues as a twin
    f.set_state(saved);
    f.free_state(saved);
    assert_eq!(f.output_bits(), good);
    let twin = Fmu::new();
    twin.init();
    let mut t2 = 0.0;
    run_cycles(&twin, 0, 50, &mut t2, inputs);
    let mut t1 = t;
    assert_eq!(
        run_cycles(&f, 50, 100, &mut t1, inputs),
        run_cycles(&twin, 50, 100, &mut t2, inputs)
    );
}

/// A measurement that grows by a factor 2 per sample (1e250 .. below f64::MAX): the
/// state overflows after several samples, before `y` itself does. fmi2OK while every
/// state is finite, then fmi2Error with the state of the last good step; never fmi2OK
/// with a non-finite or made-up `u`.
#[test]
fn divergence_over_many_samples_is_reported_at_the_first_non_finite_state() {
    let f = Fmu::new();
    f.init();
    let (y, u) = (vr("y"), vr("u"));
    let mut t = 0.0;
    let mut failed_at = None;
    let mut yk: f64 = 1e250;
    for k in 0..200 {
        assert!(yk.is_finite());
        assert_eq!(f.set1(y, yk), OK);
        let uk = f.get(u);
        assert!(uk.is_finite() && uk.abs() <= 0.94, "cycle {k}: u = {uk}");
        let before = f.output_bits();
        match f.step(t, TS) {
            OK => t += TS,
            ERROR => {
                assert_eq!(f.output_bits(), before, "state restored");
                failed_at = Some(k);
                break;
            }
            other => panic!("status {other}"),
        }
        yk *= 2.0;
    }
    let k = failed_at.expect("the state overflows before y does");
    assert!(k > 0, "not at the first sample");
    f.expect_error(&["the controller diverged"]);
    println!("y = 1e250 2^k: fmi2Error at sample {k}");
}

/// One `fmi2DoStep` over ten samples whose state overflows at a later sample than the
/// first: fmi2Error, and every output (the pending `u` included) bit-identical to before
/// the step, so the samples that had succeeded within the step were undone too (the
/// runtime saves the state only once a step reaches its second sample).
#[test]
fn a_step_of_many_samples_failing_at_a_later_one_is_undone_entirely() {
    let y = vr("y");
    let mut later = 0;
    for e in 960..1024 {
        let f = Fmu::new();
        f.init();
        let mut t = 0.0;
        run_cycles(&f, 0, 50, &mut t, inputs);
        let yk = 2f64.powi(e);
        assert_eq!(f.set1(y, yk), OK);
        let before = f.output_bits();
        f.clear();
        match f.step(t, 10.0 * TS) {
            OK => continue,
            ERROR => {}
            other => panic!("y = {yk:e}: status {other}"),
        }
        assert_eq!(f.output_bits(), before, "y = {yk:e}: the whole step undone");
        let msg = f.errors().concat();
        let at: f64 = msg
            .split("at the sample t = ")
            .nth(1)
            .and_then(|r| r.split(';').next())
            .and_then(|x| x.parse().ok())
            .unwrap_or_else(|| panic!("y = {yk:e}: no sample time in {msg:?}"));
        println!("y = 2^{e}: fmi2Error at the sample t = {at} of the step from t = {t}");
        if at > t + 0.5 * TS {
            later += 1;
        }
    }
    assert!(
        later > 0,
        "no y = 2^960..2^1023 fails at a later sample than the first"
    );
}

// ------------------------------------------------------------------ tunable k, u_min, u_max (item 5a)

/// `k`, `u_min`, `u_max` are tunable: set in StepComplete, they act from the next
/// sample on (a pending sample is the next one: reading `u` there already uses them).
#[test]
fn tunable_saturation_applies_at_the_next_sample() {
    let f = Fmu::new();
    f.init();
    let (y, um, u, lo, hi) = (vr("y"), vr("u_m"), vr("u"), vr("u_min"), vr("u_max"));
    // a large reference step saturates u at 0.94 (N u_m alone is 0.307 x 5 A)
    let mut t = 0.0;
    for _ in 0..5 {
        assert_eq!(f.set(&[y, um], &[0.0, 5.0]), OK);
        assert_eq!(f.step(t, TS), OK);
        t += TS;
    }
    assert_eq!(f.get(u), 0.94);
    assert_eq!(f.set(&[lo, hi], &[-0.3, 0.25]), OK, "{:?}", f.errors());
    assert_eq!(f.get(hi), 0.25);
    assert_eq!(f.get(u), 0.25, "the pending sample uses the new limit");
    assert_eq!(f.step(t, TS), OK);
    t += TS;
    // between samples the held value stays, at the next sample the limit holds
    assert_eq!(f.step(t, TS / 2.0), OK);
    assert_eq!(f.get(u), 0.25);
    // moving the whole range at once is one call (u_max = -1 alone would cross u_min)
    assert_eq!(f.set1(hi, -1.0), ERROR);
    f.expect_error(&["u_min[1] = -0.3 must be below u_max[1] = -1"]);
    assert_eq!(f.set(&[lo, hi], &[-2.0, -1.0]), OK, "{:?}", f.errors());
    assert_eq!(f.step(t + TS / 2.0, TS / 2.0), OK);
    assert_eq!(f.get(u), -1.0);
}

/// Invalid tunable values are refused with the reason and the instance untouched.
#[test]
fn invalid_tunable_values_are_refused_and_change_nothing() {
    let f = Fmu::new();
    f.init();
    let mut t = 0.0;
    run_cycles(&f, 0, 20, &mut t, inputs);
    let (k, lo, hi, y) = (vr("k"), vr("u_min"), vr("u_max"), vr("y"));
    let before = f.serialize();
    for (vrs, vals, msg) in [
        (
            vec![lo],
            vec![0.94],
            "u_min[1] = 0.94 must be below u_max[1] = 0.94",
        ),
        (
            vec![hi],
            vec![-1.0],
            "u_min[1] = -0.94 must be below u_max[1] = -1",
        ),
        (
            vec![y, lo, hi],
            vec![0.3, 0.5, 0.4],
            "u_min[1] = 0.5 must be below u_max[1] = 0.4",
        ),
        (vec![k], vec![0.0], "k[1] must be > 0, got 0"),
        (vec![k], vec![-3.0], "k[1] must be > 0, got -3"),
    ] {
        assert_eq!(f.set(&vrs, &vals), ERROR, "{vals:?}");
        f.expect_error(&[msg, "nothing was set"]);
        assert_eq!(f.serialize(), before, "{vals:?}");
    }
    assert_eq!(f.set1(k, f64::INFINITY), ERROR);
    f.expect_error(&["not finite"]);
    // a k the design refuses (the sampled-data closed loop turns unstable) is refused
    // here with the design's reason, as it would be at fmi2ExitInitializationMode
    let huge = 1e9;
    let probe = Fmu::new();
    assert_eq!(probe.setup(0.0), OK);
    assert_eq!(probe.enter(), OK);
    assert_eq!(probe.set1(k, huge), OK);
    assert_eq!(probe.exit(), ERROR);
    let at_init = probe.errors()[0].clone();
    assert!(
        at_init.contains("sampled-data closed loop is unstable"),
        "{at_init}"
    );
    assert_eq!(f.set1(k, huge), ERROR);
    f.expect_error(&[
        "the design refuses k = [1000000000.0]",
        "sampled-data closed loop is unstable",
    ]);
    assert_eq!(f.serialize(), before);
    // fixed parameters stay fixed
    for name in [
        "observer_bandwidth",
        "sample_period",
        "A[1,1]",
        "x_hat_0[1]",
    ] {
        assert_eq!(f.set1(vr(name), 1.0), ERROR, "{name}");
        f.expect_error(&["is a fixed parameter"]);
    }
    assert_eq!(f.serialize(), before);
}

/// A new `k` mid-run changes `u` from the next sample exactly as an instance designed
/// with that `k` from the start would compute it from the same estimate; the FMU state
/// of a retuned instance round-trips bit-exactly (its design is redone from the
/// parameters, and gives the retuned gains bit for bit).
#[test]
fn tuning_k_mid_run_matches_a_design_with_that_k() {
    let f = Fmu::new();
    f.init();
    let mut t = 0.0;
    run_cycles(&f, 0, 200, &mut t, inputs);
    let k = vr("k");
    let state = f.serialize();
    assert_eq!(f.set1(k, 25.0), OK, "{:?}", f.errors());
    assert_eq!(f.get(k), 25.0);
    // the same estimate under a design with k = 25: restore the state into an instance
    // whose k was 25 before initialization (the blob carries k = 10, so patch it in)
    let g = Fmu::new();
    assert_eq!(g.setup(0.0), OK);
    assert_eq!(g.enter(), OK);
    assert_eq!(g.set1(k, 25.0), OK);
    assert_eq!(g.exit(), OK);
    let tuned_blob = f.serialize();
    g.restore(&tuned_blob);
    assert_eq!(g.get(k), 25.0);
    let mut t1 = t;
    let mut t2 = t;
    let a = run_cycles(&f, 200, 300, &mut t1, inputs);
    let b = run_cycles(&g, 200, 300, &mut t2, inputs);
    assert_eq!(a, b, "retuned instance and restored copy agree bit for bit");
    // and the retuned run differs from the untouched one (k acts)
    let h = Fmu::new();
    h.init();
    h.restore(&state);
    let mut t3 = t;
    let c = run_cycles(&h, 200, 300, &mut t3, inputs);
    assert_ne!(a, c, "k = 25 must change the run");
    // u at the first sample after the change already differs: applied at the next sample
    assert_ne!(a[0], c[0]);
}

// ------------------------------------------------------------------ fmuResourceLocation forms

/// A folder holding the paper's configuration as `config.toml`, and its GUID.
fn paper_resources(tag: &str) -> (PathBuf, String) {
    let d = temp_dir(tag);
    let text = repo_file("configs/paper-table1.toml");
    std::fs::write(d.join("config.toml"), &text).unwrap();
    let g = udesmc::fmu::description(&Config::from_toml_str(&text).unwrap())
        .unwrap()
        .guid;
    assert_ne!(g, guid());
    (d, g)
}

#[test]
fn plain_absolute_path_resource_location_is_read() {
    // a non-default configuration named by a plain path (no file: scheme) is really read
    let (paper, paper_guid) = paper_resources("paper-plain");
    let (c, sink) = instantiate(Some(paper.to_str().unwrap()), &paper_guid, true);
    let f = Fmu { c, sink };
    assert!(!f.c.is_null(), "{:?}", f.errors());
    assert!(f.warnings().is_empty(), "{:?}", f.warnings());
    assert_eq!(f.enter(), OK);
    assert_eq!(f.get(vr("observer_bandwidth")), 1000.0);
}

#[test]
fn unusable_resource_location_is_refused_and_named() {
    for loc in ["relative/resources", "http://example.com/resources", ""] {
        let (c, sink) = instantiate(Some(loc), &guid(), false);
        assert!(c.is_null(), "{loc:?} accepted");
        Fmu { c, sink }.expect_error(&["fmi2Instantiate", &format!("fmuResourceLocation '{loc}'")]);
    }
    // a usable location whose folder has no config.toml: refused, never the built-in one
    let empty = temp_dir("no-config");
    let loc = uri(&empty);
    let (c, sink) = instantiate(Some(&loc), &guid(), false);
    assert!(c.is_null(), "a folder without config.toml was accepted");
    Fmu { c, sink }.expect_error(&[
        &format!("fmuResourceLocation '{loc}'"),
        &empty.join("config.toml").display().to_string(),
    ]);
    // NULL (no location at all): the built-in configuration with a warning, and a
    // foreign GUID then says that no location was given
    let (_, paper_guid) = paper_resources("paper-null");
    let (c, sink) = instantiate(None, &paper_guid, false);
    assert!(c.is_null());
    Fmu { c, sink }.expect_error(&["GUID mismatch", "no fmuResourceLocation was given"]);
}

// ------------------------------------------------------------------ memory callbacks, logger

/// `allocateMemory` that counts its calls (and allocates nothing).
unsafe extern "C" fn counting_alloc(_n: usize, _size: usize) -> *mut c_void {
    ALLOC_CALLS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    null_mut()
}

unsafe extern "C" fn counting_free(_p: *mut c_void) {
    ALLOC_CALLS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
}

static ALLOC_CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Instantiate with these callbacks, initialize, run `n` cycles, round-trip the FMU state
/// through a serialized blob, reset, and free; returns the outputs of the cycles.
fn run_with_callbacks(cb: &CallbackFunctions, n: usize) -> Vec<Vec<u64>> {
    let name = CString::new("ctrl").unwrap();
    let g = CString::new(guid()).unwrap();
    let res = CString::new(quanser_resources()).unwrap();
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            g.as_ptr(),
            res.as_ptr(),
            cb,
            0,
            1,
        )
    };
    assert!(!c.is_null());
    let f = Fmu {
        c,
        sink: Box::default(),
    };
    f.init();
    let mut t = 0.0;
    let out = run_cycles(&f, 0, n, &mut t, inputs);
    let b = f.serialize();
    f.restore(&b);
    assert_eq!(f.step(t, 0.5 * TS), OK);
    assert_eq!(unsafe { fmi2Reset(f.c) }, OK);
    out
}

#[test]
fn null_memory_callbacks_and_null_logger_are_accepted() {
    let reference = reference_run(50);
    let sink = Sink::default();
    let mut cb = callbacks(&sink);
    cb.allocate_memory = Some(counting_alloc);
    cb.free_memory = Some(counting_free);
    assert_eq!(run_with_callbacks(&cb, 50), reference);
    assert_eq!(
        ALLOC_CALLS.load(std::sync::atomic::Ordering::SeqCst),
        0,
        "allocateMemory/freeMemory were called"
    );
    cb.allocate_memory = None;
    cb.free_memory = None;
    assert_eq!(run_with_callbacks(&cb, 50), reference);
    assert!(sink.records.lock().unwrap().iter().all(|r| r.status == OK));
    // no logger either: nothing is logged (and nothing crashes), even on an error
    cb.logger = None;
    assert_eq!(run_with_callbacks(&cb, 50), reference);
    let (name, g) = (
        CString::new("ctrl").unwrap(),
        CString::new("{bad}").unwrap(),
    );
    let res = CString::new(quanser_resources()).unwrap();
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            g.as_ptr(),
            res.as_ptr(),
            &cb,
            0,
            1,
        )
    };
    assert!(c.is_null());
}

/// The design report goes to the host at `fmi2ExitInitializationMode` exactly when
/// `logDesign` (or `logAll`) is enabled, as the rendered report, once: the FMU skips
/// rendering it otherwise, which must not change what an enabling host sees.
#[test]
fn the_design_report_is_logged_exactly_when_log_design_is_enabled() {
    let spec = Config::default_quanser().spec().unwrap();
    let report = udesmc::design::report::render(&udesmc::design::design(&spec).unwrap());
    let reports = |f: &Fmu| f.messages(OK).iter().filter(|m| **m == report).count();
    let set_logging = |f: &Fmu, on: c_int, cats: &[&CStr]| {
        let p: Vec<_> = cats.iter().map(|c| c.as_ptr()).collect();
        assert_eq!(
            unsafe { fmi2SetDebugLogging(f.c, on, p.len(), p.as_ptr()) },
            OK
        );
    };
    // every category on (instantiated with loggingOn)
    let f = Fmu::new();
    f.init();
    assert_eq!(reports(&f), 1, "{:?}", f.messages(OK));
    // after fmi2Reset, with logDesign and logAll off (logAll enables every category), the
    // others on: no report
    assert_eq!(unsafe { fmi2Reset(f.c) }, OK);
    f.clear();
    set_logging(&f, 0, &[c"logDesign", c"logAll"]);
    f.init();
    assert_eq!(reports(&f), 0);
    // everything off, then logDesign alone on: the report
    assert_eq!(unsafe { fmi2Reset(f.c) }, OK);
    f.clear();
    set_logging(&f, 0, &[]);
    set_logging(&f, 1, &[c"logDesign"]);
    f.init();
    assert_eq!(reports(&f), 1);
    // logAll alone: the report
    assert_eq!(unsafe { fmi2Reset(f.c) }, OK);
    f.clear();
    set_logging(&f, 0, &[]);
    set_logging(&f, 1, &[c"logAll"]);
    f.init();
    assert_eq!(reports(&f), 1);
    // loggingOn = false: nothing
    let (c, sink) = instantiate(Some(quanser_resources()), &guid(), false);
    let f = Fmu { c, sink };
    f.init();
    assert!(f.messages(OK).is_empty());
}
