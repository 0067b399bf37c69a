//! Issue 11 at the FMI 3.0 C ABI of the real controller (`export_fmi3!(ControllerFmu)` in
//! this test binary), the items that apply to FMI 3.0 as they do to FMI 2.0
//! (`tests/fmu_abi.rs`): divergence is an error with the last good state kept (item 2),
//! in Co-Simulation, Scheduled Execution and event mode; `k`, `u_min`, `u_max` tunable,
//! validated, refused with the instance untouched (item 5a); the resources folder as a
//! plain path, anything unusable refused naming it (item 7); a NULL logger and a NULL
//! instance environment (item 8: FMI 3.0 has no memory callbacks).

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::{Path, PathBuf};
use std::ptr::{null, null_mut};
use std::sync::Mutex;

use fmi_layer::Model;
use fmi_layer::fmi3::abi::{Fmi3Instance, FmuState3};
use fmi_layer::fmi3::variables::{Causality3, Fmi3Description};
use udesmc::config::Config;
use udesmc::fmu::ControllerFmu;

fmi_layer::export_fmi3!(udesmc::fmu::ControllerFmu);

const OK: c_int = 0;
const ERROR: c_int = 3;
const TS: f64 = 1e-3;

#[derive(Default)]
struct Sink(Mutex<Vec<String>>);

unsafe extern "C" fn logger(env: *mut c_void, _s: c_int, _c: *const c_char, m: *const c_char) {
    let sink = unsafe { &*(env as *const Sink) };
    let m = unsafe { CStr::from_ptr(m) }.to_string_lossy().into_owned();
    sink.0.lock().unwrap().push(m);
}

impl Sink {
    fn all(&self) -> String {
        self.0.lock().unwrap().join("\n")
    }
    fn expect(&self, needles: &[&str]) {
        let all = self.all();
        for n in needles {
            assert!(all.contains(n), "{n:?} not in the log:\n{all}");
        }
    }
    fn clear(&self) {
        self.0.lock().unwrap().clear();
    }
}

fn vars_of(cfg: &Config) -> Fmi3Description {
    let md = udesmc::fmu::description(cfg).unwrap();
    Fmi3Description::derive(&md, ControllerFmu::CLOCKS).unwrap()
}

fn vars() -> Fmi3Description {
    vars_of(&Config::default_quanser())
}

fn vr(name: &str) -> u32 {
    vars().by_name(name).unwrap().value_reference
}

fn repo_file(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap()
}

/// A fresh folder `tag` under the temporary directory, holding `config` as `config.toml`
/// (none when `config` is `None`); one per call, so that tests running in parallel never
/// share (or remove) each other's folders.
fn folder(tag: &str, config: Option<&str>) -> PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = N.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let d = std::env::temp_dir().join(format!(
        "udesmc-fmi3-edges-{}-{tag}-{k}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    if let Some(text) = config {
        std::fs::write(d.join("config.toml"), text).unwrap();
    }
    d
}

fn quanser_resources() -> String {
    let d = folder("quanser", Some(&repo_file("configs/quanser-2dsfj.toml")));
    format!("{}/", d.display())
}

/// `fmi3InstantiateCoSimulation` (`se`: Scheduled Execution) with this resource path and
/// token, logging into `sink` (or with a NULL logger and environment when `sink` is `None`).
unsafe fn instantiate(
    se: bool,
    resources: Option<&str>,
    token: &str,
    sink: Option<&Sink>,
) -> Fmi3Instance {
    let tok = CString::new(token).unwrap();
    let res = resources.map(|r| CString::new(r).unwrap());
    let res_ptr = res.as_ref().map_or(null(), |r| r.as_ptr());
    let (env, log) = match sink {
        Some(s) => (
            s as *const Sink as *mut c_void,
            Some(logger as unsafe extern "C" fn(_, _, _, _)),
        ),
        None => (null_mut(), None),
    };
    unsafe {
        if se {
            fmi3InstantiateScheduledExecution(
                c"ctrl".as_ptr(),
                tok.as_ptr(),
                res_ptr,
                0,
                1,
                env,
                log,
                null(),
                null(),
                null(),
            )
        } else {
            fmi3InstantiateCoSimulation(
                c"ctrl".as_ptr(),
                tok.as_ptr(),
                res_ptr,
                0,
                1,
                0,
                0,
                null(),
                0,
                env,
                log,
                null(),
            )
        }
    }
}

/// A Co-Simulation (or Scheduled Execution) instance of the quanser configuration, initialized.
unsafe fn started(se: bool, sink: Option<&Sink>) -> Fmi3Instance {
    unsafe {
        let c = instantiate(
            se,
            Some(&quanser_resources()),
            &vars().instantiation_token,
            sink,
        );
        assert!(!c.is_null(), "{:?}", sink.map(Sink::all));
        assert_eq!(fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi3ExitInitializationMode(c), OK);
        c
    }
}

unsafe fn get1(c: Fmi3Instance, vr: u32) -> f64 {
    let mut v = [f64::NAN];
    assert_eq!(
        unsafe { fmi3GetFloat64(c, [vr].as_ptr(), 1, v.as_mut_ptr(), 1) },
        OK
    );
    v[0]
}

unsafe fn set(c: Fmi3Instance, vrs: &[u32], vals: &[f64]) -> c_int {
    unsafe { fmi3SetFloat64(c, vrs.as_ptr(), vrs.len(), vals.as_ptr(), vals.len()) }
}

/// Every output as bits, in variable order.
unsafe fn outputs(c: Fmi3Instance) -> Vec<u64> {
    let d = vars();
    let outs: Vec<_> = d
        .variables
        .iter()
        .filter(|v| v.causality == Causality3::Output)
        .collect();
    let vrs: Vec<u32> = outs.iter().map(|v| v.value_reference).collect();
    let n: usize = outs.iter().map(|v| v.len()).sum();
    let mut vals = vec![f64::NAN; n];
    let s = unsafe { fmi3GetFloat64(c, vrs.as_ptr(), vrs.len(), vals.as_mut_ptr(), n) };
    assert_eq!(s, OK);
    vals.iter().map(|x| x.to_bits()).collect()
}

unsafe fn do_step(c: Fmi3Instance, t: f64, h: f64) -> c_int {
    let (mut a, mut b, mut e, mut last) = (9u8, 9u8, 9u8, -1.0);
    unsafe { fmi3DoStep(c, t, h, 0, &mut a, &mut b, &mut e, &mut last) }
}

/// The instance's serialized FMU state (everything it would restore).
unsafe fn serialized(c: Fmi3Instance) -> Vec<u8> {
    unsafe {
        let mut s: FmuState3 = null_mut();
        assert_eq!(fmi3GetFMUState(c, &mut s), OK);
        let mut n = 0usize;
        assert_eq!(fmi3SerializedFMUStateSize(c, s, &mut n), OK);
        let mut b = vec![0u8; n];
        assert_eq!(fmi3SerializeFMUState(c, s, b.as_mut_ptr(), n), OK);
        assert_eq!(fmi3FreeFMUState(c, &mut s), OK);
        b
    }
}

fn inputs(k: usize) -> (f64, f64) {
    let t = k as f64 * TS;
    (0.2 * (3.0 * t).sin(), if t > 0.01 { 0.5 } else { 0.0 })
}

/// Co-Simulation cycles `from..to` (set y, u_m, read u, step one period); the u read.
unsafe fn run_cs(c: Fmi3Instance, from: usize, to: usize) -> Vec<u64> {
    let (y, um, u) = (vr("y"), vr("u_m"), vr("u"));
    (from..to)
        .map(|k| unsafe {
            let (yk, umk) = inputs(k);
            assert_eq!(set(c, &[y, um], &[yk, umk]), OK);
            let uk = get1(c, u);
            assert_eq!(do_step(c, k as f64 * TS, TS), OK);
            uk.to_bits()
        })
        .collect()
}

// ------------------------------------------------------------------ item 2: divergence

/// `y = 1e300` in Co-Simulation: `fmi3DoStep` returns fmi3Error with the reason, every
/// output is what it was before the step (no made-up `u`), further steps are refused
/// (state Error) until `fmi3SetFMUState`, after which the instance continues exactly as
/// a twin that never diverged.
#[test]
fn a_diverging_co_simulation_step_is_an_error_with_the_last_good_state_kept() {
    let sink = Sink::default();
    unsafe {
        let c = started(false, Some(&sink));
        run_cs(c, 0, 50);
        let mut saved: FmuState3 = null_mut();
        assert_eq!(fmi3GetFMUState(c, &mut saved), OK);
        let good = outputs(c);
        assert_eq!(set(c, &[vr("y")], &[1e300]), OK);
        let after_set = outputs(c);
        sink.clear();
        assert_eq!(do_step(c, 50.0 * TS, TS), ERROR);
        sink.expect(&[
            "fmi3DoStep",
            "the controller diverged: the update would make ",
            "= inf",
            "the instance is now in state Error",
        ]);
        // the way back the message names is FMI 3.0's, not FMI 2.0's
        assert!(!sink.all().contains("fmi2"), "{}", sink.all());
        assert_eq!(outputs(c), after_set, "nothing made up");
        assert!(get1(c, vr("u")).is_finite());
        assert_eq!(do_step(c, 50.0 * TS, TS), ERROR, "state Error");
        assert_eq!(fmi3SetFMUState(c, saved), OK, "{}", sink.all());
        assert_eq!(outputs(c), good);
        let twin = started(false, None);
        run_cs(twin, 0, 50);
        assert_eq!(run_cs(c, 50, 100), run_cs(twin, 50, 100));
        assert_eq!(fmi3FreeFMUState(c, &mut saved), OK);
        fmi3FreeInstance(c);
        fmi3FreeInstance(twin);
    }
}

/// The same divergence in Scheduled Execution (one activation of `sample`) and in
/// Co-Simulation event mode (a tick through `fmi3UpdateDiscreteStates`): fmi3Error with
/// the reason and every output unchanged.
#[test]
fn a_diverging_activation_or_event_tick_is_an_error_and_changes_nothing() {
    let (y, um, sample) = (vr("y"), vr("u_m"), vr("sample"));
    unsafe {
        // Scheduled Execution
        let sink = Sink::default();
        let c = started(true, Some(&sink));
        for k in 0..20 {
            let (yk, umk) = inputs(k);
            assert_eq!(set(c, &[y, um], &[yk, umk]), OK);
            assert_eq!(fmi3ActivateModelPartition(c, sample, k as f64 * TS), OK);
        }
        assert_eq!(set(c, &[y], &[1e300]), OK);
        let before = outputs(c);
        let blob = serialized(c);
        sink.clear();
        assert_eq!(fmi3ActivateModelPartition(c, sample, 20.0 * TS), ERROR);
        sink.expect(&[
            "the controller diverged",
            "the controller is back at its state before this sample",
        ]);
        assert_eq!(outputs(c), before);
        fmi3FreeInstance(c);
        // the state it kept is the one before the activation (the blob of then restores
        // into a fresh instance with the same outputs)
        let fresh = started(true, None);
        let mut s: FmuState3 = null_mut();
        assert_eq!(
            fmi3DeserializeFMUState(fresh, blob.as_ptr(), blob.len(), &mut s),
            OK
        );
        assert_eq!(fmi3SetFMUState(fresh, s), OK);
        assert_eq!(outputs(fresh), before);
        assert_eq!(fmi3FreeFMUState(fresh, &mut s), OK);
        fmi3FreeInstance(fresh);

        // Co-Simulation, event mode used: the tick fails in fmi3UpdateDiscreteStates
        let sink = Sink::default();
        let tok = CString::new(vars().instantiation_token).unwrap();
        let res = CString::new(quanser_resources()).unwrap();
        let c = fmi3InstantiateCoSimulation(
            c"ev".as_ptr(),
            tok.as_ptr(),
            res.as_ptr(),
            0,
            1,
            1,
            0,
            null(),
            0,
            &sink as *const Sink as *mut c_void,
            Some(logger),
            null(),
        );
        assert!(!c.is_null(), "{}", sink.all());
        assert_eq!(fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi3ExitInitializationMode(c), OK);
        assert_eq!(set(c, &[y], &[1e300]), OK);
        let before = outputs(c);
        assert_eq!(fmi3SetClock(c, [sample].as_ptr(), 1, [1].as_ptr()), OK);
        let (mut a, mut b, mut cc, mut dd, mut def, mut next) = (9u8, 9u8, 9u8, 9u8, 9u8, 0.0);
        sink.clear();
        assert_eq!(
            fmi3UpdateDiscreteStates(c, &mut a, &mut b, &mut cc, &mut dd, &mut def, &mut next),
            ERROR
        );
        sink.expect(&["tick of clock 'sample'", "the controller diverged"]);
        assert_eq!(outputs(c), before);
        fmi3FreeInstance(c);
    }
}

// ------------------------------------------------------------------ item 5a: tunables

/// `u_min`, `u_max` set in step mode act from the next sample (the pending one: `u`
/// read there already uses them); an invalid pair is refused with the instance
/// untouched; `k` acts too, a refused `k` (0, or one the design refuses) changes nothing;
/// a fixed parameter stays fixed.
#[test]
fn tunables_in_co_simulation_step_mode() {
    let sink = Sink::default();
    let (y, um, u, lo, hi, k) = (
        vr("y"),
        vr("u_m"),
        vr("u"),
        vr("u_min"),
        vr("u_max"),
        vr("k"),
    );
    unsafe {
        let c = started(false, Some(&sink));
        let mut t = 0.0;
        for _ in 0..5 {
            assert_eq!(set(c, &[y, um], &[0.0, 5.0]), OK);
            assert_eq!(do_step(c, t, TS), OK);
            t += TS;
        }
        assert_eq!(get1(c, u), 0.94);
        assert_eq!(set(c, &[lo, hi], &[-0.3, 0.25]), OK, "{}", sink.all());
        assert_eq!(get1(c, u), 0.25, "the pending sample uses the new limit");
        assert_eq!(do_step(c, t, TS), OK);
        t += TS;
        assert_eq!(get1(c, u), 0.25);
        // refused values: the reason, and nothing changed
        let before = serialized(c);
        for (vrs, vals, msg) in [
            (
                vec![hi],
                vec![-1.0],
                "u_min[1] = -0.3 must be below u_max[1] = -1",
            ),
            (vec![k], vec![0.0], "k[1] must be > 0, got 0"),
            (vec![k], vec![1e9], "sampled-data closed loop is unstable"),
            (vec![vr("observer_bandwidth")], vec![40.0], "fixed"),
        ] {
            sink.clear();
            assert_eq!(set(c, &vrs, &vals), ERROR, "{vals:?}");
            sink.expect(&[msg]);
            assert_eq!(serialized(c), before, "{vals:?} changed the instance");
        }
        // k acts from the next sample: a retuned run differs from an untouched twin
        let twin = started(false, None);
        let mut s: FmuState3 = null_mut();
        assert_eq!(
            fmi3DeserializeFMUState(twin, before.as_ptr(), before.len(), &mut s),
            OK
        );
        assert_eq!(fmi3SetFMUState(twin, s), OK);
        assert_eq!(fmi3FreeFMUState(twin, &mut s), OK);
        assert_eq!(set(c, &[k, lo, hi], &[25.0, -0.94, 0.94]), OK);
        assert_eq!(set(twin, &[lo, hi], &[-0.94, 0.94]), OK);
        assert_eq!(get1(c, k), 25.0);
        let n = (t / TS).round() as usize;
        let (a, b) = (run_cs(c, n, n + 100), run_cs(twin, n, n + 100));
        assert_ne!(a[0], b[0], "k acts at the pending sample");
        fmi3FreeInstance(c);
        fmi3FreeInstance(twin);
    }
}

/// In Scheduled Execution a tunable set between activations acts at the next one.
#[test]
fn tunables_between_scheduled_activations() {
    let (y, um, u, hi, sample) = (vr("y"), vr("u_m"), vr("u"), vr("u_max"), vr("sample"));
    unsafe {
        let sink = Sink::default();
        let c = started(true, Some(&sink));
        for k in 0..5 {
            assert_eq!(set(c, &[y, um], &[0.0, 5.0]), OK);
            assert_eq!(fmi3ActivateModelPartition(c, sample, k as f64 * TS), OK);
        }
        assert_eq!(get1(c, u), 0.94);
        assert_eq!(set(c, &[hi], &[0.5]), OK, "{}", sink.all());
        assert_eq!(get1(c, u), 0.94, "the held u_k is not touched");
        assert_eq!(fmi3ActivateModelPartition(c, sample, 5.0 * TS), OK);
        assert_eq!(get1(c, u), 0.5, "the next activation uses the new limit");
        fmi3FreeInstance(c);
    }
}

// ------------------------------------------------------------------ item 7: resource path

/// A non-default configuration named by a plain absolute path (with or without the
/// trailing separator) is really read; a `file:` URI (FMI 2.0's form), a missing folder and
/// a folder without `config.toml` are refused with a message naming them, never the
/// built-in configuration; no path at all gives the built-in one with a warning.
#[test]
fn resource_path_forms() {
    let paper_text = repo_file("configs/paper-table1.toml");
    let paper_token = vars_of(&Config::from_toml_str(&paper_text).unwrap()).instantiation_token;
    let quanser_token = vars().instantiation_token;
    assert_ne!(paper_token, quanser_token);
    let paper = folder("paper", Some(&paper_text));
    unsafe {
        for res in [format!("{}/", paper.display()), paper.display().to_string()] {
            let sink = Sink::default();
            let c = instantiate(false, Some(&res), &paper_token, Some(&sink));
            assert!(!c.is_null(), "{res}: {}", sink.all());
            assert_eq!(get1(c, vr("observer_bandwidth")), 1000.0, "{res}");
            fmi3FreeInstance(c);
        }
        let empty = folder("empty", None);
        for (res, needles) in [
            (
                format!("file://{}/", paper.display()),
                vec![format!("resourcePath 'file://{}/'", paper.display())],
            ),
            (
                "/nonexistent/udesmc/resources/".to_string(),
                vec!["resourcePath '/nonexistent/udesmc/resources/'".to_string()],
            ),
            (
                format!("{}/", empty.display()),
                // the folder as given, joined with config.toml (Windows keeps the '/')
                vec![
                    Path::new(&format!("{}/", empty.display()))
                        .join("config.toml")
                        .display()
                        .to_string(),
                ],
            ),
        ] {
            let sink = Sink::default();
            let c = instantiate(false, Some(&res), &paper_token, Some(&sink));
            assert!(c.is_null(), "{res} accepted");
            for n in &needles {
                sink.expect(&[n]);
            }
            assert!(
                !sink.all().contains("instantiationToken mismatch"),
                "{res}: refused for the wrong reason: {}",
                sink.all()
            );
        }
        // NULL: the built-in configuration (quanser), with a warning
        let sink = Sink::default();
        let c = instantiate(false, None, &quanser_token, Some(&sink));
        assert!(!c.is_null(), "{}", sink.all());
        sink.expect(&["no resourcePath given", "built-in"]);
        fmi3FreeInstance(c);
    }
}

// ------------------------------------------------------------------ item 8: NULL logger

/// A NULL `logMessage` and a NULL `instanceEnvironment`: the instance runs, errors are
/// still reported by status (nothing is logged, nothing crashes), and the run is the
/// one with a logger bit for bit.
#[test]
fn null_logger_and_environment_are_accepted() {
    unsafe {
        let sink = Sink::default();
        let with = started(false, Some(&sink));
        let without = started(false, None);
        assert_eq!(run_cs(with, 0, 100), run_cs(without, 0, 100));
        // errors without a logger: status only
        assert_eq!(set(without, &[vr("observer_bandwidth")], &[1.0]), ERROR);
        assert_eq!(set(without, &[vr("y")], &[1e300]), OK);
        assert_eq!(do_step(without, 100.0 * TS, TS), ERROR);
        assert_eq!(fmi3Reset(without), OK);
        fmi3FreeInstance(without);
        fmi3FreeInstance(with);
        // a refused instantiation without a logger
        let c = instantiate(false, Some(&quanser_resources()), "{bad}", None);
        assert!(c.is_null());
    }
}
