//! Every instance function in every state, through the exported C symbols.
//! The expected table is written out here from the FMI 2.0 standard
//! (co-simulation state table, section 4.2.4), independently of the layer's masks.

mod common;
#[macro_use]
mod fmu_state_calls;
use common::*;
use std::ffi::{CString, c_int};
use std::ptr::{null, null_mut};

use fmi_layer::fmi2::abi::{Component, FmuState};

fmi_layer::export_fmi2!(common::Toy);

const STATES: [&str; 6] = [
    "Instantiated",
    "InitializationMode",
    "StepComplete",
    "Error",
    "Terminated",
    "Fatal",
];

/// (function, allowed in [Instantiated, Init, StepComplete, Error, Terminated, Fatal]).
const TABLE: &[(&str, [u8; 6])] = &[
    ("fmi2SetDebugLogging", [1, 1, 1, 1, 1, 0]),
    ("fmi2SetupExperiment", [1, 0, 0, 0, 0, 0]),
    ("fmi2EnterInitializationMode", [1, 0, 0, 0, 0, 0]),
    ("fmi2ExitInitializationMode", [0, 1, 0, 0, 0, 0]),
    ("fmi2Terminate", [0, 0, 1, 0, 0, 0]),
    ("fmi2Reset", [1, 1, 1, 1, 1, 0]),
    ("fmi2GetReal", [0, 1, 1, 1, 1, 0]),
    ("fmi2GetInteger", [0, 1, 1, 1, 1, 0]),
    ("fmi2GetBoolean", [0, 1, 1, 1, 1, 0]),
    ("fmi2GetString", [0, 1, 1, 1, 1, 0]),
    ("fmi2SetReal", [1, 1, 1, 0, 0, 0]),
    ("fmi2SetInteger", [1, 1, 1, 0, 0, 0]),
    ("fmi2SetBoolean", [1, 1, 1, 0, 0, 0]),
    ("fmi2SetString", [1, 1, 1, 0, 0, 0]),
    ("fmi2GetFMUstate", [1, 1, 1, 1, 1, 0]),
    ("fmi2SetFMUstate", [1, 1, 1, 1, 1, 0]),
    ("fmi2FreeFMUstate", [1, 1, 1, 1, 1, 0]),
    ("fmi2SerializedFMUstateSize", [1, 1, 1, 1, 1, 0]),
    ("fmi2SerializeFMUstate", [1, 1, 1, 1, 1, 0]),
    ("fmi2DeSerializeFMUstate", [1, 1, 1, 1, 1, 0]),
    ("fmi2GetDirectionalDerivative", [0, 1, 1, 1, 1, 0]),
    ("fmi2SetRealInputDerivatives", [1, 1, 1, 0, 0, 0]),
    ("fmi2GetRealOutputDerivatives", [0, 0, 1, 1, 1, 0]),
    ("fmi2DoStep", [0, 0, 1, 0, 0, 0]),
    ("fmi2CancelStep", [0, 0, 0, 0, 0, 0]),
    ("fmi2GetStatus", [0, 0, 1, 0, 1, 0]),
    ("fmi2GetRealStatus", [0, 0, 1, 0, 1, 0]),
    ("fmi2GetIntegerStatus", [0, 0, 1, 0, 1, 0]),
    ("fmi2GetBooleanStatus", [0, 0, 1, 0, 1, 0]),
    ("fmi2GetStringStatus", [0, 0, 1, 0, 1, 0]),
];

/// Functions that are "allowed" but not provided: they must fail with a
/// "not provided" message, not with an illegal-call-sequence message.
const NOT_PROVIDED: [&str; 3] = [
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
];

unsafe fn new_instance(sink: &Sink) -> Component {
    let cb = callbacks(sink);
    let name = CString::new("sm").unwrap();
    let g = guid();
    let c = unsafe { fmi2Instantiate(name.as_ptr(), 1, g.as_ptr(), null(), &cb, 0, 0) };
    assert!(!c.is_null());
    c
}

/// A fresh instance driven into `STATES[s]`.
unsafe fn in_state(sink: &Sink, s: usize) -> Component {
    unsafe {
        let c = new_instance(sink);
        if s >= 1 {
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 10.0), OK);
            assert_eq!(fmi2EnterInitializationMode(c), OK);
        }
        if s >= 2 {
            assert_eq!(fmi2ExitInitializationMode(c), OK);
        }
        match s {
            3 => {
                assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [U_FAIL].as_ptr()), OK);
                assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), ERROR);
            }
            4 => assert_eq!(fmi2Terminate(c), OK),
            5 => {
                assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [U_PANIC].as_ptr()), OK);
                assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), FATAL);
            }
            _ => {}
        }
        sink.clear();
        c
    }
}

/// Call `f` in the instance with valid arguments; FMU states needed as inputs
/// are obtained first when `fmi2GetFMUstate` is allowed, else NULL is passed
/// (the state check comes before any argument check).
unsafe fn call(c: Component, f: &str, can_get_state: bool) -> c_int {
    unsafe {
        let mut st: FmuState = null_mut();
        if can_get_state {
            assert_eq!(fmi2GetFMUstate(c, &mut st), OK);
        }
        let mut size = 0usize;
        if can_get_state {
            assert_eq!(fmi2SerializedFMUstateSize(c, st, &mut size), OK);
        }
        let mut blob = vec![0 as std::ffi::c_char; size.max(1)];
        if can_get_state {
            assert_eq!(fmi2SerializeFMUstate(c, st, blob.as_mut_ptr(), size), OK);
        }
        let mut r = [0.0f64];
        let mut i = [0 as c_int];
        let mut s = [null()];
        let tag = CString::new("t").unwrap();
        let status = match f {
            "fmi2SetDebugLogging" => fmi2SetDebugLogging(c, 0, 0, null()),
            "fmi2SetupExperiment" => fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
            "fmi2EnterInitializationMode" => fmi2EnterInitializationMode(c),
            "fmi2ExitInitializationMode" => fmi2ExitInitializationMode(c),
            "fmi2Terminate" => fmi2Terminate(c),
            "fmi2Reset" => fmi2Reset(c),
            "fmi2GetReal" => fmi2GetReal(c, [Y].as_ptr(), 1, r.as_mut_ptr()),
            "fmi2GetInteger" => fmi2GetInteger(c, [MODE].as_ptr(), 1, i.as_mut_ptr()),
            "fmi2GetBoolean" => fmi2GetBoolean(c, [ENABLE].as_ptr(), 1, i.as_mut_ptr()),
            "fmi2GetString" => fmi2GetString(c, [TAG].as_ptr(), 1, s.as_mut_ptr()),
            "fmi2SetReal" => fmi2SetReal(c, [U].as_ptr(), 1, [1.0].as_ptr()),
            "fmi2SetInteger" => fmi2SetInteger(c, [MODE].as_ptr(), 1, [2].as_ptr()),
            "fmi2SetBoolean" => fmi2SetBoolean(c, [ENABLE].as_ptr(), 1, [1].as_ptr()),
            "fmi2SetString" => fmi2SetString(c, [TAG].as_ptr(), 1, [tag.as_ptr()].as_ptr()),
            "fmi2GetFMUstate" => fmi2_state_fns!().get_and_free(c),
            "fmi2SetFMUstate" => fmi2SetFMUstate(c, st),
            "fmi2FreeFMUstate" => {
                let mut s2: FmuState = null_mut();
                fmi2FreeFMUstate(c, &mut s2)
            }
            "fmi2SerializedFMUstateSize" => fmi2SerializedFMUstateSize(c, st, &mut size),
            "fmi2SerializeFMUstate" => fmi2SerializeFMUstate(c, st, blob.as_mut_ptr(), size),
            "fmi2DeSerializeFMUstate" => fmi2_state_fns!().deserialize_and_free(c, &blob[..size]),
            "fmi2GetDirectionalDerivative" => fmi2GetDirectionalDerivative(
                c,
                [Y].as_ptr(),
                1,
                [U].as_ptr(),
                1,
                [1.0].as_ptr(),
                r.as_mut_ptr(),
            ),
            "fmi2SetRealInputDerivatives" => {
                fmi2SetRealInputDerivatives(c, [U].as_ptr(), 1, [1].as_ptr(), [1.0].as_ptr())
            }
            "fmi2GetRealOutputDerivatives" => {
                fmi2GetRealOutputDerivatives(c, [Y].as_ptr(), 1, [1].as_ptr(), r.as_mut_ptr())
            }
            "fmi2DoStep" => fmi2DoStep(c, 0.0, 0.1, 1),
            "fmi2CancelStep" => fmi2CancelStep(c),
            "fmi2GetStatus" => {
                let mut v = 0;
                fmi2GetStatus(c, 0, &mut v)
            }
            "fmi2GetRealStatus" => fmi2GetRealStatus(c, 2, r.as_mut_ptr()),
            "fmi2GetIntegerStatus" => fmi2GetIntegerStatus(c, 0, i.as_mut_ptr()),
            "fmi2GetBooleanStatus" => fmi2GetBooleanStatus(c, 3, i.as_mut_ptr()),
            "fmi2GetStringStatus" => fmi2GetStringStatus(c, 1, s.as_mut_ptr()),
            other => panic!("untested function {other}"),
        };
        if !st.is_null() && f != "fmi2Reset" {
            assert_eq!(fmi2FreeFMUstate(c, &mut st), OK, "{f}");
        } else if !st.is_null() {
            // After a reset the instance still owns its states.
            assert_eq!(fmi2FreeFMUstate(c, &mut st), OK, "{f}");
        }
        status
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
                // fmi2GetFMUstate is allowed in exactly these states.
                let status = call(c, f, s != 5);
                let msgs = sink.messages();
                let illegal = msgs.iter().any(|m| {
                    m.contains(f) && m.contains("illegal call sequence") && m.contains(state)
                });
                if allowed[s] == 1 {
                    if NOT_PROVIDED.contains(f) {
                        assert_eq!(status, ERROR, "{f} in {state}");
                        assert!(
                            msgs.iter()
                                .any(|m| m.contains(f) && m.contains("not provided")),
                            "{f} in {state}: {msgs:?}"
                        );
                    } else {
                        assert!(
                            status == OK || status == DISCARD,
                            "{f} in {state}: status {status}, log {msgs:?}"
                        );
                    }
                    assert!(!illegal, "{f} in {state} wrongly refused: {msgs:?}");
                } else {
                    assert_eq!(status, ERROR, "{f} in {state} must be refused");
                    assert!(
                        illegal,
                        "{f} in {state}: no message naming function and state: {msgs:?}"
                    );
                    let rec = sink.take();
                    assert!(rec.iter().all(|r| r.status == ERROR
                        && r.category == "logStatusError"
                        && r.format == "%s"));
                }
                fmi2FreeInstance(c);
            }
            checked += 1;
        }
    }
    assert_eq!(checked, TABLE.len() * STATES.len());
}

#[test]
fn null_component_is_refused_without_touching_memory() {
    let c: Component = null_mut();
    let mut r = [0.0];
    unsafe {
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), ERROR);
        assert_eq!(fmi2GetReal(c, [Y].as_ptr(), 1, r.as_mut_ptr()), ERROR);
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [1.0].as_ptr()), ERROR);
        assert_eq!(fmi2Reset(c), ERROR);
        assert_eq!(fmi2Terminate(c), ERROR);
        assert_eq!(fmi2SetDebugLogging(c, 1, 0, null()), ERROR);
        assert_eq!(fmi2GetFMUstate(c, null_mut()), ERROR);
        assert_eq!(fmi2CancelStep(c), ERROR);
        fmi2FreeInstance(c); // no-op
        // A pointer to something that is not an instance (wrong magic).
        let mut junk = [0u64; 16];
        let j = junk.as_mut_ptr().cast();
        assert_eq!(fmi2DoStep(j, 0.0, 0.1, 1), ERROR);
        fmi2FreeInstance(j);
        assert_eq!(junk, [0u64; 16]);
    }
}

#[test]
fn types_platform_and_version() {
    unsafe {
        assert_eq!(
            std::ffi::CStr::from_ptr(fmi2GetTypesPlatform()).to_str(),
            Ok("default")
        );
        assert_eq!(
            std::ffi::CStr::from_ptr(fmi2GetVersion()).to_str(),
            Ok("2.0")
        );
    }
}

#[test]
fn status_functions() {
    let sink = Sink::default();
    unsafe {
        let c = in_state(&sink, 2);
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [1.0].as_ptr()), OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.25, 1), OK);
        let mut t = -1.0;
        assert_eq!(fmi2GetRealStatus(c, 2, &mut t), OK);
        assert_eq!(t, 0.25);
        assert_eq!(fmi2GetRealStatus(c, 0, &mut t), DISCARD);
        let mut b = 7;
        assert_eq!(fmi2GetBooleanStatus(c, 3, &mut b), OK);
        assert_eq!(b, 0);
        let mut st = 9;
        assert_eq!(fmi2GetStatus(c, 0, &mut st), DISCARD);
        assert_eq!(fmi2GetStatus(c, 42, &mut st), ERROR);
        assert!(sink.has("invalid fmi2StatusKind 42"));
        assert_eq!(fmi2GetRealStatus(c, 2, null_mut()), ERROR);
        fmi2FreeInstance(c);
    }
}
