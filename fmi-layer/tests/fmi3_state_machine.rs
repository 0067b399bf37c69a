//! FMI 3.0: every instance function in every state, through the exported C symbols.
//! The expected table is written out here from the FMI 3.0 standard (sections 2.3, 4.2,
//! 5.2 and the clock table of 2.2.8), independently of the layer's masks.

mod fmi3_common;
#[macro_use]
mod fmu_state_calls;
use fmi3_common::*;
use std::ffi::{CString, c_int};
use std::ptr::{null, null_mut};

use fmi_layer::fmi3::abi::{Fmi3Instance, FmuState3};

fmi_layer::export_fmi3!(fmi3_common::Clocked);

type M = Clocked;

const STATES: [&str; 8] = [
    "Instantiated",
    "InitializationMode",
    "EventMode",
    "StepMode",
    "ClockActivationMode",
    "Terminated",
    "Error",
    "Fatal",
];

const ALL_BUT_FATAL: [u8; 8] = [1, 1, 1, 1, 1, 1, 1, 0];
const SETTERS: [u8; 8] = [1, 1, 1, 1, 1, 0, 0, 0];
const NEVER: [u8; 8] = [0; 8];

/// (function, allowed in STATES order). Rows of never-served functions are NEVER and
/// listed in NOT_SERVED with the reason they must log.
const TABLE: &[(&str, [u8; 8])] = &[
    ("fmi3SetDebugLogging", ALL_BUT_FATAL),
    ("fmi3EnterInitializationMode", [1, 0, 0, 0, 0, 0, 0, 0]),
    ("fmi3ExitInitializationMode", [0, 1, 0, 0, 0, 0, 0, 0]),
    ("fmi3EnterEventMode", [0, 0, 0, 1, 0, 0, 0, 0]),
    ("fmi3Terminate", [0, 0, 1, 1, 1, 0, 0, 0]),
    ("fmi3Reset", ALL_BUT_FATAL),
    ("fmi3GetFloat32", ALL_BUT_FATAL),
    ("fmi3GetFloat64", ALL_BUT_FATAL),
    ("fmi3GetInt8", ALL_BUT_FATAL),
    ("fmi3GetUInt8", ALL_BUT_FATAL),
    ("fmi3GetInt16", ALL_BUT_FATAL),
    ("fmi3GetUInt16", ALL_BUT_FATAL),
    ("fmi3GetInt32", ALL_BUT_FATAL),
    ("fmi3GetUInt32", ALL_BUT_FATAL),
    ("fmi3GetInt64", ALL_BUT_FATAL),
    ("fmi3GetUInt64", ALL_BUT_FATAL),
    ("fmi3GetBoolean", ALL_BUT_FATAL),
    ("fmi3GetString", ALL_BUT_FATAL),
    ("fmi3GetBinary", ALL_BUT_FATAL),
    ("fmi3GetClock", [0, 0, 1, 0, 0, 0, 0, 0]),
    ("fmi3SetFloat32", SETTERS),
    ("fmi3SetFloat64", SETTERS),
    ("fmi3SetInt8", SETTERS),
    ("fmi3SetUInt8", SETTERS),
    ("fmi3SetInt16", SETTERS),
    ("fmi3SetUInt16", SETTERS),
    ("fmi3SetInt32", SETTERS),
    ("fmi3SetUInt32", SETTERS),
    ("fmi3SetInt64", SETTERS),
    ("fmi3SetUInt64", SETTERS),
    ("fmi3SetBoolean", SETTERS),
    ("fmi3SetString", SETTERS),
    ("fmi3SetBinary", SETTERS),
    ("fmi3SetClock", [0, 0, 1, 0, 0, 0, 0, 0]),
    ("fmi3GetNumberOfVariableDependencies", NEVER),
    ("fmi3GetVariableDependencies", NEVER),
    ("fmi3GetFMUState", ALL_BUT_FATAL),
    ("fmi3SetFMUState", ALL_BUT_FATAL),
    ("fmi3FreeFMUState", ALL_BUT_FATAL),
    ("fmi3SerializedFMUStateSize", ALL_BUT_FATAL),
    ("fmi3SerializeFMUState", ALL_BUT_FATAL),
    ("fmi3DeserializeFMUState", ALL_BUT_FATAL),
    ("fmi3GetDirectionalDerivative", NEVER),
    ("fmi3GetAdjointDerivative", NEVER),
    ("fmi3EnterConfigurationMode", NEVER),
    ("fmi3ExitConfigurationMode", NEVER),
    ("fmi3GetIntervalDecimal", [0, 1, 1, 0, 0, 0, 0, 0]),
    ("fmi3GetIntervalFraction", NEVER),
    ("fmi3GetShiftDecimal", [0, 1, 0, 0, 0, 0, 0, 0]),
    ("fmi3GetShiftFraction", NEVER),
    ("fmi3SetIntervalDecimal", [0, 1, 0, 0, 0, 0, 0, 0]),
    ("fmi3SetIntervalFraction", NEVER),
    ("fmi3SetShiftDecimal", [0, 1, 0, 0, 0, 0, 0, 0]),
    ("fmi3SetShiftFraction", NEVER),
    ("fmi3EvaluateDiscreteStates", NEVER),
    ("fmi3UpdateDiscreteStates", [0, 0, 1, 0, 0, 0, 0, 0]),
    ("fmi3EnterContinuousTimeMode", NEVER),
    ("fmi3CompletedIntegratorStep", NEVER),
    ("fmi3SetTime", NEVER),
    ("fmi3SetContinuousStates", NEVER),
    ("fmi3GetContinuousStateDerivatives", NEVER),
    ("fmi3GetEventIndicators", NEVER),
    ("fmi3GetContinuousStates", NEVER),
    ("fmi3GetNominalsOfContinuousStates", NEVER),
    ("fmi3GetNumberOfEventIndicators", NEVER),
    ("fmi3GetNumberOfContinuousStates", NEVER),
    ("fmi3EnterStepMode", [0, 0, 1, 0, 0, 0, 0, 0]),
    ("fmi3GetOutputDerivatives", NEVER),
    ("fmi3DoStep", [0, 0, 0, 1, 0, 0, 0, 0]),
    ("fmi3ActivateModelPartition", [0, 0, 0, 0, 1, 0, 0, 0]),
];

/// Functions the FMU never serves, and a word their refusal must log (in every state).
const NOT_SERVED: &[(&str, &str)] = &[
    (
        "fmi3GetNumberOfVariableDependencies",
        "providesPerElementDependencies",
    ),
    (
        "fmi3GetVariableDependencies",
        "providesPerElementDependencies",
    ),
    (
        "fmi3GetDirectionalDerivative",
        "providesDirectionalDerivatives",
    ),
    ("fmi3GetAdjointDerivative", "providesAdjointDerivatives"),
    ("fmi3EnterConfigurationMode", "structural parameters"),
    ("fmi3ExitConfigurationMode", "structural parameters"),
    (
        "fmi3EvaluateDiscreteStates",
        "providesEvaluateDiscreteStates",
    ),
    ("fmi3EnterContinuousTimeMode", "Model Exchange"),
    ("fmi3CompletedIntegratorStep", "Model Exchange"),
    ("fmi3SetTime", "Model Exchange"),
    ("fmi3SetContinuousStates", "Model Exchange"),
    ("fmi3GetContinuousStateDerivatives", "Model Exchange"),
    ("fmi3GetEventIndicators", "Model Exchange"),
    ("fmi3GetContinuousStates", "Model Exchange"),
    ("fmi3GetNominalsOfContinuousStates", "Model Exchange"),
    ("fmi3GetNumberOfEventIndicators", "Model Exchange"),
    ("fmi3GetNumberOfContinuousStates", "Model Exchange"),
    ("fmi3GetOutputDerivatives", "maxOutputDerivativeOrder"),
];

/// Allowed by the state machine, but refused because the clocks declare
/// `supportsFraction = false` (in the states where the Decimal variant is allowed).
const FRACTIONS: [&str; 4] = [
    "fmi3GetIntervalFraction",
    "fmi3GetShiftFraction",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftFraction",
];

unsafe fn new_cs(sink: &Sink, event_mode: bool) -> Fmi3Instance {
    let name = CString::new("sm").unwrap();
    let t = token::<M>();
    let c = unsafe {
        fmi3InstantiateCoSimulation(
            name.as_ptr(),
            t.as_ptr(),
            null(),
            0,
            1,
            u8::from(event_mode),
            0,
            null(),
            0,
            env(sink),
            Some(test_logger),
            null(),
        )
    };
    assert!(!c.is_null(), "{:?}", sink.messages());
    c
}

unsafe fn new_se(sink: &Sink) -> Fmi3Instance {
    let name = CString::new("se").unwrap();
    let t = token::<M>();
    let c = unsafe {
        fmi3InstantiateScheduledExecution(
            name.as_ptr(),
            t.as_ptr(),
            null(),
            0,
            1,
            env(sink),
            Some(test_logger),
            null(),
            null(),
            null(),
        )
    };
    assert!(!c.is_null(), "{:?}", sink.messages());
    c
}

unsafe fn do_step(c: Fmi3Instance, t: f64, h: f64) -> c_int {
    let (mut a, mut b, mut e, mut last) = (9u8, 9u8, 9u8, -1.0);
    unsafe { fmi3DoStep(c, t, h, 0, &mut a, &mut b, &mut e, &mut last) }
}

/// A fresh instance driven into `STATES[s]`.
unsafe fn in_state(sink: &Sink, s: usize) -> Fmi3Instance {
    let x = vr::<M>("x");
    unsafe {
        let c = if s == 4 {
            new_se(sink)
        } else {
            new_cs(sink, true)
        };
        if s >= 1 {
            assert_eq!(fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 1, 10.0), OK);
        }
        if s >= 2 {
            assert_eq!(fmi3ExitInitializationMode(c), OK);
        }
        if matches!(s, 3 | 5 | 6 | 7) {
            assert_eq!(fmi3EnterStepMode(c), OK);
        }
        match s {
            5 => assert_eq!(fmi3Terminate(c), OK),
            6 => {
                assert_eq!(fmi3SetFloat64(c, [x].as_ptr(), 1, [2e6].as_ptr(), 1), OK);
                assert_eq!(do_step(c, 0.0, 0.1), ERROR);
            }
            7 => {
                assert_eq!(fmi3SetFloat64(c, [x].as_ptr(), 1, [666.0].as_ptr(), 1), OK);
                assert_eq!(do_step(c, 0.0, 0.1), FATAL);
            }
            _ => {}
        }
        sink.clear();
        c
    }
}

/// Call `f` on the instance with arguments valid for this toy; FMU states needed as
/// inputs are taken first when `fmi3GetFMUState` is allowed, else NULL is passed (the
/// state check comes before any argument check).
unsafe fn call(c: Fmi3Instance, f: &str, can_get_state: bool) -> c_int {
    let v = |n: &str| vr::<M>(n);
    let (x, ki, bi, si, tick) = (v("x"), v("ki"), v("bi"), v("si"), v("tick"));
    unsafe {
        let mut st: FmuState3 = null_mut();
        let mut size = 0usize;
        if can_get_state {
            assert_eq!(fmi3GetFMUState(c, &mut st), OK);
            assert_eq!(fmi3SerializedFMUStateSize(c, st, &mut size), OK);
        }
        let mut blob = vec![0u8; size.max(1)];
        if can_get_state {
            assert_eq!(fmi3SerializeFMUState(c, st, blob.as_mut_ptr(), size), OK);
        }
        let mut r = [0.0f64; 4];
        let mut i = [0i32; 4];
        let mut b = [9u8; 4];
        let mut s = [null(); 4];
        let mut q = [0 as c_int; 4];
        let mut u64s = [0u64; 4];
        let mut sizes = [0usize; 4];
        let mut n = 0usize;
        let txt = CString::new("a").unwrap();
        let status = match f {
            "fmi3SetDebugLogging" => fmi3SetDebugLogging(c, 1, 0, null()),
            "fmi3EnterInitializationMode" => fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0),
            "fmi3ExitInitializationMode" => fmi3ExitInitializationMode(c),
            "fmi3EnterEventMode" => fmi3EnterEventMode(c),
            "fmi3Terminate" => fmi3Terminate(c),
            "fmi3Reset" => fmi3Reset(c),
            "fmi3GetFloat32" => fmi3GetFloat32(c, null(), 0, null_mut(), 0),
            "fmi3GetFloat64" => fmi3GetFloat64(c, [x].as_ptr(), 1, r.as_mut_ptr(), 1),
            "fmi3GetInt8" => fmi3GetInt8(c, null(), 0, null_mut(), 0),
            "fmi3GetUInt8" => fmi3GetUInt8(c, null(), 0, null_mut(), 0),
            "fmi3GetInt16" => fmi3GetInt16(c, null(), 0, null_mut(), 0),
            "fmi3GetUInt16" => fmi3GetUInt16(c, null(), 0, null_mut(), 0),
            "fmi3GetInt32" => fmi3GetInt32(c, [ki].as_ptr(), 1, i.as_mut_ptr(), 1),
            "fmi3GetUInt32" => fmi3GetUInt32(c, null(), 0, null_mut(), 0),
            "fmi3GetInt64" => fmi3GetInt64(c, null(), 0, null_mut(), 0),
            "fmi3GetUInt64" => fmi3GetUInt64(c, null(), 0, null_mut(), 0),
            "fmi3GetBoolean" => fmi3GetBoolean(c, [bi].as_ptr(), 1, b.as_mut_ptr(), 1),
            "fmi3GetString" => fmi3GetString(c, [si].as_ptr(), 1, s.as_mut_ptr(), 1),
            "fmi3GetBinary" => fmi3GetBinary(c, null(), 0, sizes.as_mut_ptr(), null_mut(), 0),
            "fmi3GetClock" => fmi3GetClock(c, [tick].as_ptr(), 1, b.as_mut_ptr()),
            "fmi3SetFloat32" => fmi3SetFloat32(c, null(), 0, null(), 0),
            "fmi3SetFloat64" => fmi3SetFloat64(c, [x].as_ptr(), 1, [0.5].as_ptr(), 1),
            "fmi3SetInt8" => fmi3SetInt8(c, null(), 0, null(), 0),
            "fmi3SetUInt8" => fmi3SetUInt8(c, null(), 0, null(), 0),
            "fmi3SetInt16" => fmi3SetInt16(c, null(), 0, null(), 0),
            "fmi3SetUInt16" => fmi3SetUInt16(c, null(), 0, null(), 0),
            "fmi3SetInt32" => fmi3SetInt32(c, [ki].as_ptr(), 1, [1].as_ptr(), 1),
            "fmi3SetUInt32" => fmi3SetUInt32(c, null(), 0, null(), 0),
            "fmi3SetInt64" => fmi3SetInt64(c, null(), 0, null(), 0),
            "fmi3SetUInt64" => fmi3SetUInt64(c, null(), 0, null(), 0),
            "fmi3SetBoolean" => fmi3SetBoolean(c, [bi].as_ptr(), 1, [1].as_ptr(), 1),
            "fmi3SetString" => fmi3SetString(c, [si].as_ptr(), 1, [txt.as_ptr()].as_ptr(), 1),
            "fmi3SetBinary" => fmi3SetBinary(c, null(), 0, null(), null(), 0),
            "fmi3SetClock" => fmi3SetClock(c, [tick].as_ptr(), 1, [1].as_ptr()),
            "fmi3GetNumberOfVariableDependencies" => {
                fmi3GetNumberOfVariableDependencies(c, x, &mut n)
            }
            "fmi3GetVariableDependencies" => fmi3GetVariableDependencies(
                c,
                x,
                sizes.as_mut_ptr(),
                u64s.as_mut_ptr().cast(),
                sizes.as_mut_ptr(),
                q.as_mut_ptr(),
                0,
            ),
            "fmi3GetFMUState" => fmi3_state_fns!().get_and_free(c),
            "fmi3SetFMUState" => fmi3SetFMUState(c, st),
            "fmi3FreeFMUState" => {
                let mut s2: FmuState3 = null_mut();
                fmi3FreeFMUState(c, &mut s2)
            }
            "fmi3SerializedFMUStateSize" => fmi3SerializedFMUStateSize(c, st, &mut size),
            "fmi3SerializeFMUState" => fmi3SerializeFMUState(c, st, blob.as_mut_ptr(), size),
            "fmi3DeserializeFMUState" => fmi3_state_fns!().deserialize_and_free(c, &blob[..size]),
            "fmi3GetDirectionalDerivative" | "fmi3GetAdjointDerivative" => {
                let g = if f == "fmi3GetDirectionalDerivative" {
                    fmi3GetDirectionalDerivative
                } else {
                    fmi3GetAdjointDerivative
                };
                let y = v("y");
                g(
                    c,
                    [y].as_ptr(),
                    1,
                    [x].as_ptr(),
                    1,
                    [1.0].as_ptr(),
                    1,
                    r.as_mut_ptr(),
                    1,
                )
            }
            "fmi3EnterConfigurationMode" => fmi3EnterConfigurationMode(c),
            "fmi3ExitConfigurationMode" => fmi3ExitConfigurationMode(c),
            "fmi3GetIntervalDecimal" => {
                fmi3GetIntervalDecimal(c, [tick].as_ptr(), 1, r.as_mut_ptr(), q.as_mut_ptr())
            }
            "fmi3GetIntervalFraction" => fmi3GetIntervalFraction(
                c,
                [tick].as_ptr(),
                1,
                u64s.as_mut_ptr(),
                u64s.as_mut_ptr(),
                q.as_mut_ptr(),
            ),
            "fmi3GetShiftDecimal" => fmi3GetShiftDecimal(c, [tick].as_ptr(), 1, r.as_mut_ptr()),
            "fmi3GetShiftFraction" => {
                fmi3GetShiftFraction(c, [tick].as_ptr(), 1, u64s.as_mut_ptr(), u64s.as_mut_ptr())
            }
            "fmi3SetIntervalDecimal" => {
                fmi3SetIntervalDecimal(c, [tick].as_ptr(), 1, [0.25].as_ptr())
            }
            "fmi3SetIntervalFraction" => {
                fmi3SetIntervalFraction(c, [tick].as_ptr(), 1, [1].as_ptr(), [4].as_ptr())
            }
            "fmi3SetShiftDecimal" => fmi3SetShiftDecimal(c, [tick].as_ptr(), 1, [0.0].as_ptr()),
            "fmi3SetShiftFraction" => {
                fmi3SetShiftFraction(c, [tick].as_ptr(), 1, [0].as_ptr(), [1].as_ptr())
            }
            "fmi3EvaluateDiscreteStates" => fmi3EvaluateDiscreteStates(c),
            "fmi3UpdateDiscreteStates" => {
                let mut t = 0.0;
                let [a, b2, c2, d] = &mut b;
                let mut e = 0u8;
                fmi3UpdateDiscreteStates(c, a, b2, c2, d, &mut e, &mut t)
            }
            "fmi3EnterContinuousTimeMode" => fmi3EnterContinuousTimeMode(c),
            "fmi3CompletedIntegratorStep" => {
                let [a, b2, ..] = &mut b;
                fmi3CompletedIntegratorStep(c, 0, a, b2)
            }
            "fmi3SetTime" => fmi3SetTime(c, 0.0),
            "fmi3SetContinuousStates" => fmi3SetContinuousStates(c, r.as_ptr(), 1),
            "fmi3GetContinuousStateDerivatives" => {
                fmi3GetContinuousStateDerivatives(c, r.as_mut_ptr(), 1)
            }
            "fmi3GetEventIndicators" => fmi3GetEventIndicators(c, r.as_mut_ptr(), 1),
            "fmi3GetContinuousStates" => fmi3GetContinuousStates(c, r.as_mut_ptr(), 1),
            "fmi3GetNominalsOfContinuousStates" => {
                fmi3GetNominalsOfContinuousStates(c, r.as_mut_ptr(), 1)
            }
            "fmi3GetNumberOfEventIndicators" => fmi3GetNumberOfEventIndicators(c, &mut n),
            "fmi3GetNumberOfContinuousStates" => fmi3GetNumberOfContinuousStates(c, &mut n),
            "fmi3EnterStepMode" => fmi3EnterStepMode(c),
            "fmi3GetOutputDerivatives" => {
                fmi3GetOutputDerivatives(c, [x].as_ptr(), 1, [1].as_ptr(), r.as_mut_ptr(), 1)
            }
            "fmi3DoStep" => do_step(c, 0.0, 0.1),
            "fmi3ActivateModelPartition" => fmi3ActivateModelPartition(c, tick, 0.0),
            other => panic!("untested function {other}"),
        };
        if !st.is_null() {
            // after a reset too, the instance still owns its states
            assert_eq!(fmi3FreeFMUState(c, &mut st), OK, "{f}");
        }
        status
    }
}

#[test]
fn the_table_covers_every_function_of_the_header() {
    // fmi3Functions.h declares 75 functions; fmi3GetVersion and the three
    // fmi3Instantiate* take no instance, fmi3FreeInstance returns void.
    assert_eq!(TABLE.len(), 75 - 4 - 1);
    let names: Vec<&str> = TABLE.iter().map(|r| r.0).collect();
    for f in fmi_layer::fmi3::state::Func3::ALL {
        if f.name() != "fmi3FreeInstance" {
            assert!(names.contains(&f.name()), "{f} missing from the table");
        }
    }
}

#[test]
fn every_function_in_every_state() {
    let mut checked = 0;
    for (f, allowed) in TABLE {
        for (s, state) in STATES.iter().enumerate() {
            let sink = Sink::default();
            unsafe {
                let c = in_state(&sink, s);
                let status = call(c, f, s != 7);
                let msgs = sink.messages();
                let illegal = msgs.iter().any(|m| {
                    m.contains(f) && m.contains("illegal call sequence") && m.contains(state)
                });
                if let Some((_, why)) = NOT_SERVED.iter().find(|(n, _)| n == f) {
                    assert_eq!(status, ERROR, "{f} in {state}");
                    assert!(
                        msgs.iter().any(|m| m.contains(f) && m.contains(why)),
                        "{f} in {state}: {msgs:?}"
                    );
                } else if FRACTIONS.contains(f) {
                    assert_eq!(status, ERROR, "{f} in {state}");
                    let fraction = msgs.iter().any(|m| m.contains("supportsFraction = false"));
                    assert!(fraction || illegal, "{f} in {state}: {msgs:?}");
                } else if allowed[s] == 1 {
                    assert_eq!(status, OK, "{f} in {state}: log {msgs:?}");
                    assert!(!illegal, "{f} in {state} wrongly refused: {msgs:?}");
                } else {
                    assert_eq!(status, ERROR, "{f} in {state} must be refused");
                    assert!(
                        illegal,
                        "{f} in {state}: no message naming function and state: {msgs:?}"
                    );
                    let rec = sink.take();
                    assert!(
                        rec.iter()
                            .all(|r| r.status == ERROR && r.category == "logStatusError"),
                        "{rec:?}"
                    );
                }
                fmi3FreeInstance(c);
            }
            checked += 1;
        }
    }
    assert_eq!(checked, TABLE.len() * STATES.len());
}

#[test]
fn interface_rules_on_top_of_the_states() {
    let sink = Sink::default();
    unsafe {
        // eventModeUsed = false: no event mode from step mode; the FMU with clocks warns
        let c = new_cs(&sink, false);
        assert!(sink.has("eventModeUsed = false although the FMU has clocks"));
        assert_eq!(fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi3ExitInitializationMode(c), OK);
        // straight to step mode: DoStep is allowed, EnterStepMode is not
        assert_eq!(do_step(c, 0.0, 0.1), OK);
        assert_eq!(fmi3EnterStepMode(c), ERROR);
        sink.clear();
        assert_eq!(fmi3EnterEventMode(c), ERROR);
        assert!(sink.has("eventModeUsed = false"), "{:?}", sink.messages());
        fmi3FreeInstance(c);
        // Scheduled Execution: exit initialization goes to clock activation mode
        let c = new_se(&sink);
        assert_eq!(fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi3ExitInitializationMode(c), OK);
        assert_eq!(do_step(c, 0.0, 0.1), ERROR);
        assert_eq!(fmi3ActivateModelPartition(c, vr::<M>("tick"), 0.0), OK);
        fmi3FreeInstance(c);
    }
}

#[test]
fn null_instance_is_refused_without_touching_memory() {
    let c: Fmi3Instance = null_mut();
    let mut r = [0.0];
    let x = vr::<M>("x");
    unsafe {
        assert_eq!(do_step(c, 0.0, 0.1), ERROR);
        assert_eq!(fmi3GetFloat64(c, [x].as_ptr(), 1, r.as_mut_ptr(), 1), ERROR);
        assert_eq!(fmi3SetFloat64(c, [x].as_ptr(), 1, [1.0].as_ptr(), 1), ERROR);
        assert_eq!(fmi3Reset(c), ERROR);
        assert_eq!(fmi3Terminate(c), ERROR);
        assert_eq!(fmi3SetDebugLogging(c, 1, 0, null()), ERROR);
        assert_eq!(fmi3GetFMUState(c, null_mut()), ERROR);
        assert_eq!(fmi3ActivateModelPartition(c, 0, 0.0), ERROR);
        assert_eq!(fmi3SetTime(c, 0.0), ERROR);
        fmi3FreeInstance(c); // no-op
        let mut junk = [0u64; 64];
        let j = junk.as_mut_ptr().cast();
        assert_eq!(do_step(j, 0.0, 0.1), ERROR);
        fmi3FreeInstance(j);
        assert_eq!(junk, [0u64; 64]);
    }
}

#[test]
fn version() {
    unsafe {
        assert_eq!(
            std::ffi::CStr::from_ptr(fmi3GetVersion()).to_str(),
            Ok("3.0")
        );
    }
}
