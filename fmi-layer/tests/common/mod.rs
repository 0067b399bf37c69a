//! The toy model and the host-side helpers shared by the integration tests.
//! Each test file is its own binary and invokes `export_fmi2!` once, so the
//! `fmi2*` symbols are defined once per binary.

#![allow(dead_code)]

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::Path;
use std::sync::Mutex;

use fmi_layer::bytes::{Reader, put_bool, put_f64, put_i32, put_str};
use fmi_layer::fmi2::abi::{CallbackFunctions, CallbackLogger};
use fmi_layer::{
    Capabilities, Causality, DefaultExperiment, Log, Model, ModelDescription, ScalarVariable,
    VarKind, Variability,
};

// Value references.
pub const U: u32 = 0; // Real input
pub const Y: u32 = 1; // Real output
pub const K: u32 = 2; // Real fixed parameter, must be > 0 (model check)
pub const BIAS: u32 = 3; // Real tunable parameter, bias <= 10 k (checked per call)
pub const X: u32 = 4; // Real local
pub const C: u32 = 5; // Real constant
pub const KC: u32 = 6; // Real calculated parameter (2 k)
pub const N_SUB: u32 = 0; // Integer fixed parameter, >= 1
pub const MODE: u32 = 1; // Integer input
pub const ENABLE: u32 = 0; // Boolean tunable parameter
pub const LABEL: u32 = 0; // String fixed parameter; "bad" fails exitInitialization
pub const TAG: u32 = 1; // String tunable parameter
pub const RES: u32 = 2; // String local: the resources path the model got

/// `u` values with special effects in `do_step`.
pub const U_PANIC: f64 = 666.0;
pub const U_FAIL: f64 = 999.0;

fn var(name: &str, vr: u32, c: Causality, v: Variability, kind: VarKind) -> ScalarVariable {
    ScalarVariable {
        name: name.into(),
        value_reference: vr,
        description: String::new(),
        causality: c,
        variability: v,
        initial: None,
        kind,
    }
}

fn real(start: Option<f64>) -> VarKind {
    VarKind::Real {
        start,
        unit: None,
        min: None,
        max: None,
    }
}

pub fn description() -> ModelDescription {
    use Causality as Ca;
    use Variability as Va;
    let mut d = ModelDescription {
        model_name: "Toy".into(),
        model_identifier: "Toy".into(),
        guid: String::new(),
        description: "integrator for the layer tests".into(),
        version: "1".into(),
        generation_tool: "test".into(),
        log_categories: fmi_layer::with_standard_log_categories(&[("logEvents", "steps")]),
        units: vec![],
        default_experiment: Some(DefaultExperiment {
            start_time: 0.0,
            stop_time: 1.0,
            step_size: 0.01,
        }),
        capabilities: Capabilities {
            can_handle_variable_communication_step_size: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            can_be_instantiated_only_once_per_process: false,
        },
        variables: vec![
            var("u", U, Ca::Input, Va::Continuous, real(Some(0.0))),
            var("y", Y, Ca::Output, Va::Continuous, real(None)),
            var("k", K, Ca::Parameter, Va::Fixed, real(Some(1.0))),
            var("bias", BIAS, Ca::Parameter, Va::Tunable, real(Some(0.0))),
            var("x", X, Ca::Local, Va::Continuous, real(None)),
            var("c", C, Ca::Parameter, Va::Constant, real(Some(3.0))),
            var("kc", KC, Ca::CalculatedParameter, Va::Fixed, real(None)),
            var(
                "n_sub",
                N_SUB,
                Ca::Parameter,
                Va::Fixed,
                VarKind::Integer {
                    start: Some(1),
                    min: Some(1),
                    max: None,
                },
            ),
            var(
                "mode",
                MODE,
                Ca::Input,
                Va::Discrete,
                VarKind::Integer {
                    start: Some(0),
                    min: None,
                    max: None,
                },
            ),
            var(
                "enable",
                ENABLE,
                Ca::Parameter,
                Va::Tunable,
                VarKind::Boolean { start: Some(true) },
            ),
            var(
                "label",
                LABEL,
                Ca::Parameter,
                Va::Fixed,
                VarKind::String {
                    start: Some("toy".into()),
                },
            ),
            var(
                "tag",
                TAG,
                Ca::Parameter,
                Va::Tunable,
                VarKind::String {
                    start: Some(String::new()),
                },
            ),
            var(
                "resources",
                RES,
                Ca::Local,
                Va::Fixed,
                VarKind::String { start: None },
            ),
        ],
        outputs: vec![],
        initial_unknowns: vec![],
    };
    d.guid = d.compute_guid();
    d
}

pub fn guid() -> CString {
    CString::new(description().guid).unwrap()
}

#[derive(Clone)]
pub struct Toy {
    desc: std::sync::Arc<ModelDescription>,
    u: f64,
    x: f64,
    k: f64,
    bias: f64,
    n_sub: i32,
    mode: i32,
    enable: bool,
    label: String,
    tag: String,
    resources: String,
    t: f64,
}

/// What [`Toy::real_key`] mixes into a value reference.
const TOY_KEY: u32 = 0x00a5_0000;

impl Model for Toy {
    const MODEL_IDENTIFIER: &'static str = "Toy";

    fn instantiate(resources: Option<&Path>, log: &dyn Log) -> Result<Self, String> {
        if resources.and_then(Path::file_name) == Some("fail".as_ref()) {
            return Err("resources folder 'fail' requested a failure".into());
        }
        let resources = resources
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        log.info("logEvents", "instantiated");
        Ok(Toy {
            desc: std::sync::Arc::new(description()),
            u: 0.0,
            x: 0.0,
            k: 1.0,
            bias: 0.0,
            n_sub: 1,
            mode: 0,
            enable: true,
            label: "toy".into(),
            tag: String::new(),
            resources,
            t: 0.0,
        })
    }

    fn description(&self) -> &ModelDescription {
        &self.desc
    }

    fn get_real(&self, vr: u32) -> f64 {
        match vr {
            U => self.u,
            Y | X => self.x,
            K => self.k,
            BIAS => self.bias,
            C => 3.0,
            KC => 2.0 * self.k,
            _ => unreachable!("layer checked vr {vr}"),
        }
    }

    fn check_real(&self, vr: u32, value: f64) -> Result<(), String> {
        if vr == K && value <= 0.0 {
            return Err("k must be > 0".into());
        }
        Ok(())
    }

    /// A constraint between two values: `bias <= 10 k`, with the values of the call
    /// where it sets them (so `k` and `bias` may be raised together in one call).
    fn check_reals(&self, vr: &[u32], values: &[f64]) -> Result<(), String> {
        // the FMI 2 layer calls it only for calls that set a marked variable
        // (`real_in_check_reals`)
        assert!(
            vr.iter().any(|&r| r == K || r == BIAS),
            "check_reals called for a call that sets neither k nor bias: {vr:?}"
        );
        let (mut k, mut bias) = (self.k, self.bias);
        for (&r, &v) in vr.iter().zip(values) {
            match r {
                K => k = v,
                BIAS => bias = v,
                _ => {}
            }
        }
        if bias > 10.0 * k {
            return Err(format!("bias = {bias} must be <= 10 k = {}", 10.0 * k));
        }
        Ok(())
    }

    /// A key that is not the value reference, so that a layer passing the wrong one is
    /// caught by the `_at` methods below.
    fn real_key(&self, vr: u32) -> u32 {
        vr ^ TOY_KEY
    }

    /// Only `k` and `bias` take part in the whole-call rule.
    fn real_in_check_reals(&self, vr: u32) -> bool {
        vr == K || vr == BIAS
    }

    fn get_real_at(&self, key: u32, vr: u32) -> f64 {
        assert_eq!(
            key,
            vr ^ TOY_KEY,
            "the layer passed the key of another variable"
        );
        self.get_real(vr)
    }

    fn check_real_at(&self, key: u32, vr: u32, value: f64) -> Result<(), String> {
        assert_eq!(
            key,
            vr ^ TOY_KEY,
            "the layer passed the key of another variable"
        );
        self.check_real(vr, value)
    }

    fn set_real_at(&mut self, key: u32, vr: u32, value: f64) {
        assert_eq!(
            key,
            vr ^ TOY_KEY,
            "the layer passed the key of another variable"
        );
        self.set_real(vr, value)
    }

    fn set_real(&mut self, vr: u32, value: f64) {
        match vr {
            U => self.u = value,
            K => self.k = value,
            BIAS => self.bias = value,
            _ => unreachable!("layer checked settable vr {vr}"),
        }
    }

    fn get_integer(&self, vr: u32) -> i32 {
        if vr == N_SUB { self.n_sub } else { self.mode }
    }

    fn check_integer(&self, vr: u32, value: i32) -> Result<(), String> {
        if vr == N_SUB && value < 1 {
            return Err("n_sub must be >= 1".into());
        }
        Ok(())
    }

    fn set_integer(&mut self, vr: u32, value: i32) {
        if vr == N_SUB {
            self.n_sub = value
        } else {
            self.mode = value
        }
    }

    fn get_boolean(&self, _vr: u32) -> bool {
        self.enable
    }

    fn set_boolean(&mut self, _vr: u32, value: bool) {
        self.enable = value;
    }

    fn get_string(&self, vr: u32) -> &str {
        match vr {
            LABEL => &self.label,
            TAG => &self.tag,
            _ => &self.resources,
        }
    }

    fn set_string(&mut self, vr: u32, value: &str) {
        match vr {
            LABEL => self.label = value.to_string(),
            _ => self.tag = value.to_string(),
        }
    }

    fn enter_initialization(&mut self, start_time: f64, _stop: Option<f64>) -> Result<(), String> {
        self.t = start_time;
        Ok(())
    }

    fn exit_initialization(&mut self, log: &dyn Log) -> Result<(), String> {
        if self.label == "bad" {
            return Err("label 'bad' is refused".into());
        }
        if self.bias != 0.0 {
            log.warning("bias is not zero");
        }
        self.x = 0.0;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, log: &dyn Log) -> Result<(), String> {
        if self.u == U_PANIC {
            panic!("toy model asked to panic");
        }
        if self.u == U_FAIL {
            return Err("toy model asked to fail".into());
        }
        log.info("logEvents", "step");
        if self.enable {
            let hs = h / f64::from(self.n_sub);
            for _ in 0..self.n_sub {
                self.x += hs * (self.k * self.u + self.bias);
            }
        }
        self.t = t + h;
        Ok(())
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn serialize(&self, out: &mut Vec<u8>) {
        for v in [self.u, self.x, self.k, self.bias, self.t] {
            put_f64(out, v);
        }
        put_i32(out, self.n_sub);
        put_i32(out, self.mode);
        put_bool(out, self.enable);
        put_str(out, &self.label);
        put_str(out, &self.tag);
        put_str(out, &self.resources);
    }

    fn deserialize(&self, bytes: &[u8]) -> Result<Self, String> {
        let mut r = Reader::new(bytes);
        let mut t = self.clone();
        t.u = r.f64("u")?;
        t.x = r.f64("x")?;
        t.k = r.f64("k")?;
        t.bias = r.f64("bias")?;
        t.t = r.f64("t")?;
        t.n_sub = r.i32("n_sub")?;
        t.mode = r.i32("mode")?;
        t.enable = r.bool("enable")?;
        t.label = r.str("label")?.to_string();
        t.tag = r.str("tag")?.to_string();
        t.resources = r.str("resources")?.to_string();
        r.finish()?;
        Ok(t)
    }
}

// ------------------------------------------------------------------ host side

/// One captured logger call.
#[derive(Debug, Clone)]
pub struct Record {
    pub instance: String,
    pub status: c_int,
    pub category: String,
    pub format: String,
    pub message: String,
}

/// Where the test logger writes; its address is the `componentEnvironment`.
#[derive(Default)]
pub struct Sink {
    pub records: Mutex<Vec<Record>>,
}

impl Sink {
    pub fn take(&self) -> Vec<Record> {
        std::mem::take(&mut *self.records.lock().unwrap())
    }
    pub fn messages(&self) -> Vec<String> {
        self.records
            .lock()
            .unwrap()
            .iter()
            .map(|r| r.message.clone())
            .collect()
    }
    pub fn clear(&self) {
        self.records.lock().unwrap().clear();
    }
    pub fn has(&self, needle: &str) -> bool {
        self.messages().iter().any(|m| m.contains(needle))
    }
}

/// The test logger. `fmi2CallbackLogger` is C-variadic, and stable Rust cannot
/// *define* a variadic function; so it is defined with the one extra pointer
/// argument the layer always passes (format `"%s"` + the message). Calling a
/// non-variadic function through a variadic pointer type with only integer /
/// pointer arguments in registers is ABI-compatible on x86_64 (SysV and
/// Windows) and aarch64 Linux, not on aarch64 Apple (variadic arguments go on
/// the stack there); hence the compile error below.
#[cfg(all(target_arch = "aarch64", target_vendor = "apple"))]
compile_error!("the test logger is not ABI-compatible with a variadic call on aarch64 Apple");

extern "C" fn test_logger(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    format: *const c_char,
    message: *const c_char,
) {
    let s = |p: *const c_char| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    let sink = unsafe { &*(env as *const Sink) };
    sink.records.lock().unwrap().push(Record {
        instance: s(instance),
        status,
        category: s(category),
        format: s(format),
        message: s(message),
    });
}

unsafe extern "C" fn test_alloc(n: usize, size: usize) -> *mut c_void {
    let _ = (n, size);
    std::ptr::null_mut()
}

unsafe extern "C" fn test_free(_p: *mut c_void) {}

/// Callback functions logging into `sink`.
pub fn callbacks(sink: &Sink) -> CallbackFunctions {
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

pub const OK: c_int = 0;
pub const WARNING: c_int = 1;
pub const DISCARD: c_int = 2;
pub const ERROR: c_int = 3;
pub const FATAL: c_int = 4;
