//! Instantiation, setters, FMU-state serialization, reset, panics and logging,
//! through the exported C symbols.

mod common;
use common::*;
use std::ffi::{CStr, CString, c_char};
use std::ptr::{null, null_mut};

use fmi_layer::envelope::{FORMAT_VERSION, crc32};
use fmi_layer::fmi2::abi::{CallbackFunctions, Component, FmuState};

fmi_layer::export_fmi2!(common::Toy);

fn cs(s: &str) -> CString {
    CString::new(s).unwrap()
}

unsafe fn inst(cb: &CallbackFunctions, res: Option<&str>, logging: i32) -> Component {
    let name = cs("toy");
    let g = guid();
    let res = res.map(cs);
    unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            1,
            g.as_ptr(),
            res.as_ref().map_or(null(), |r| r.as_ptr()),
            cb,
            0,
            logging,
        )
    }
}

unsafe fn initialized(sink: &Sink) -> Component {
    unsafe {
        let c = inst(&callbacks(sink), Some("file:///tmp/toy"), 0);
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        c
    }
}

/// The serialized bytes of the instance's current state.
unsafe fn blob(c: Component) -> Vec<u8> {
    unsafe {
        let mut s: FmuState = null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), OK);
        let mut n = 0;
        assert_eq!(fmi2SerializedFMUstateSize(c, s, &mut n), OK);
        let mut b = vec![0u8; n];
        assert_eq!(fmi2SerializeFMUstate(c, s, b.as_mut_ptr().cast(), n), OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut s), OK);
        assert!(s.is_null());
        b
    }
}

unsafe fn get_r(c: Component, vr: u32) -> f64 {
    let mut v = [f64::NAN];
    assert_eq!(
        unsafe { fmi2GetReal(c, [vr].as_ptr(), 1, v.as_mut_ptr()) },
        OK
    );
    v[0]
}

unsafe fn step(c: Component, t: f64, u: f64) {
    unsafe {
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [u].as_ptr()), OK);
        assert_eq!(fmi2DoStep(c, t, 0.1, 1), OK);
    }
}

// ------------------------------------------------------------------ instantiate

#[test]
fn instantiate_refusals() {
    let sink = Sink::default();
    let cb = callbacks(&sink);
    let name = cs("toy");
    let g = guid();
    unsafe {
        // GUID mismatch: both GUIDs in the message.
        let other = cs("{00000000-0000-0000-0000-000000000000}");
        assert!(fmi2Instantiate(name.as_ptr(), 1, other.as_ptr(), null(), &cb, 0, 0).is_null());
        let m = sink.messages().join("\n");
        assert!(m.contains("GUID mismatch"), "{m}");
        assert!(m.contains("{00000000-0000-0000-0000-000000000000}"));
        assert!(m.contains(g.to_str().unwrap()));
        sink.clear();
        // Model exchange, unknown types.
        assert!(fmi2Instantiate(name.as_ptr(), 0, g.as_ptr(), null(), &cb, 0, 0).is_null());
        assert!(sink.has("fmi2ModelExchange"));
        assert!(fmi2Instantiate(name.as_ptr(), 7, g.as_ptr(), null(), &cb, 0, 0).is_null());
        // NULL callbacks struct (NULL members are fine: null_memory_callbacks_are_accepted).
        assert!(fmi2Instantiate(name.as_ptr(), 1, g.as_ptr(), null(), null(), 0, 0).is_null());
        // NULL GUID / name.
        assert!(fmi2Instantiate(name.as_ptr(), 1, null(), null(), &cb, 0, 0).is_null());
        assert!(fmi2Instantiate(null(), 1, g.as_ptr(), null(), &cb, 0, 0).is_null());
        // The model's own failure, with its message.
        sink.clear();
        assert!(inst(&cb, Some("file:///tmp/fail"), 0).is_null());
        assert!(sink.has("requested a failure"), "{:?}", sink.messages());
        // Every refusal was an error record with the right category and "%s" format.
        for r in sink.take() {
            assert_eq!(
                (r.status, r.category.as_str(), r.format.as_str()),
                (ERROR, "logStatusError", "%s")
            );
        }
    }
}

#[test]
fn resource_location() {
    let sink = Sink::default();
    let cb = callbacks(&sink);
    unsafe {
        let c = inst(&cb, Some("file:/opt/my%20fmu/resources"), 0);
        let mut s = [null()];
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2GetString(c, [RES].as_ptr(), 1, s.as_mut_ptr()), OK);
        assert_eq!(CStr::from_ptr(s[0]).to_str(), Ok("/opt/my fmu/resources"));
        fmi2FreeInstance(c);
        // Unparseable: refused with an error naming it (see
        // unusable_resource_location_is_refused_and_named).
        assert!(inst(&cb, Some("http://example.com/x"), 1).is_null());
        let rec = sink.take();
        assert!(rec.iter().any(|r| {
            r.status == ERROR
                && r.category == "logStatusError"
                && r.message
                    .contains("fmuResourceLocation 'http://example.com/x'")
        }));
        // NULL: a warning (logging on), the model gets no path.
        let c = inst(&cb, None, 1);
        assert!(!c.is_null());
        assert!(
            sink.take()
                .iter()
                .any(|r| r.status == WARNING && r.message.contains("no fmuResourceLocation given"))
        );
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2GetString(c, [RES].as_ptr(), 1, s.as_mut_ptr()), OK);
        assert_eq!(CStr::from_ptr(s[0]).to_str(), Ok(""));
        fmi2FreeInstance(c);
    }
}

#[test]
fn null_logger_is_fine() {
    let sink = Sink::default();
    let mut cb = callbacks(&sink);
    cb.logger = None;
    unsafe {
        let c = inst(&cb, None, 1);
        assert!(!c.is_null());
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), ERROR); // logged nowhere, no crash
        assert_eq!(fmi2SetReal(c, [99].as_ptr(), 1, [1.0].as_ptr()), ERROR);
        fmi2FreeInstance(c);
    }
    assert!(sink.messages().is_empty());
}

// ------------------------------------------------------------------ setters

#[test]
fn non_finite_reals_refused_state_untouched() {
    let sink = Sink::default();
    unsafe {
        let c = initialized(&sink);
        step(c, 0.0, 0.3);
        let before = blob(c);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            sink.clear();
            assert_eq!(
                fmi2SetReal(c, [U, BIAS].as_ptr(), 2, [1.0, bad].as_ptr()),
                ERROR
            );
            assert!(
                sink.has("'bias'") && sink.has("not finite"),
                "{:?}",
                sink.messages()
            );
            assert_eq!(blob(c), before, "state changed by a refused call");
        }
        fmi2FreeInstance(c);
    }
}

/// `fmi2SetReal` calls of 1 to 9 values (the layer keeps the keys of a call of up to 4 on
/// the stack and looks a longer one up twice): in both, a value refused at the last
/// position (non-finite, unknown value reference, not settable, refused by the model's
/// own check) leaves everything untouched, and an accepted call applies every value to
/// its own variable, in order.
#[test]
fn short_and_long_calls_follow_the_same_rules() {
    let sink = Sink::default();
    unsafe {
        let c = initialized(&sink);
        step(c, 0.0, 0.3);
        for n in 1..=9usize {
            // U, BIAS, U, BIAS, ...: distinct values, the last one of each variable wins
            let vrs: Vec<u32> = (0..n).map(|i| if i % 2 == 0 { U } else { BIAS }).collect();
            let vals: Vec<f64> = (0..n).map(|i| 0.5 + i as f64 + n as f64 / 16.0).collect();
            for (bad_vr, bad_val, what) in [
                (U, f64::NAN, "not finite"),
                (77, 1.0, "unknown value reference 77"),
                (Y, 1.0, "'y'"),
                (BIAS, 50.0, "must be <= 10 k"),
            ] {
                let before = blob(c);
                let mut v = vrs.clone();
                let mut x = vals.clone();
                *v.last_mut().unwrap() = bad_vr;
                *x.last_mut().unwrap() = bad_val;
                sink.clear();
                assert_eq!(
                    fmi2SetReal(c, v.as_ptr(), n, x.as_ptr()),
                    ERROR,
                    "n = {n}, {what}"
                );
                assert!(sink.has(what), "n = {n}: {:?}", sink.messages());
                assert_eq!(blob(c), before, "n = {n}, {what}: state changed");
            }
            assert_eq!(
                fmi2SetReal(c, vrs.as_ptr(), n, vals.as_ptr()),
                OK,
                "n = {n}"
            );
            let last = |vr: u32| (0..n).rev().find(|&i| vrs[i] == vr).map(|i| vals[i]);
            assert_eq!(Some(get_r(c, U)), last(U), "n = {n}");
            if let Some(b) = last(BIAS) {
                assert_eq!(get_r(c, BIAS), b, "n = {n}");
            }
        }
        fmi2FreeInstance(c);
    }
}

#[test]
fn two_phase_and_causality_rules() {
    let sink = Sink::default();
    unsafe {
        let c = inst(&callbacks(&sink), None, 0);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        let before = blob(c);
        // The second element fails the model's check: the first must not be applied.
        assert_eq!(
            fmi2SetReal(c, [BIAS, K].as_ptr(), 2, [5.0, -1.0].as_ptr()),
            ERROR
        );
        assert!(sink.has("k must be > 0"));
        assert_eq!(blob(c), before);
        assert_eq!(get_r(c, BIAS), 0.0);
        assert_eq!(
            fmi2SetInteger(c, [MODE, N_SUB].as_ptr(), 2, [3, 0].as_ptr()),
            ERROR
        );
        assert_eq!(blob(c), before);
        // Unknown vr, even after valid ones.
        sink.clear();
        assert_eq!(
            fmi2SetReal(c, [BIAS, 77].as_ptr(), 2, [5.0, 1.0].as_ptr()),
            ERROR
        );
        assert!(sink.has("unknown value reference 77"));
        assert_eq!(blob(c), before);
        let mut out = [123.0, 456.0];
        assert_eq!(fmi2GetReal(c, [U, 77].as_ptr(), 2, out.as_mut_ptr()), ERROR);
        assert_eq!(out, [123.0, 456.0], "refused get wrote output");
        // Never settable.
        for (vr, name) in [(Y, "'y'"), (X, "'x'"), (C, "'c'"), (KC, "'kc'")] {
            sink.clear();
            assert_eq!(
                fmi2SetReal(c, [vr].as_ptr(), 1, [1.0].as_ptr()),
                ERROR,
                "{name}"
            );
            assert!(sink.has(name), "{:?}", sink.messages());
        }
        assert_eq!(
            fmi2SetString(c, [RES].as_ptr(), 1, [cs("x").as_ptr()].as_ptr()),
            ERROR
        );
        assert_eq!(blob(c), before);
        // Fixed before exit: fine.
        assert_eq!(fmi2SetReal(c, [K].as_ptr(), 1, [2.0].as_ptr()), OK);
        assert_eq!(fmi2SetInteger(c, [N_SUB].as_ptr(), 1, [4].as_ptr()), OK);
        assert_eq!(
            fmi2SetString(c, [LABEL].as_ptr(), 1, [cs("lbl").as_ptr()].as_ptr()),
            OK
        );
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        // In StepComplete: fixed refused, tunable and inputs fine.
        sink.clear();
        assert_eq!(fmi2SetReal(c, [K].as_ptr(), 1, [3.0].as_ptr()), ERROR);
        assert!(sink.has("fixed parameter") && sink.has("StepComplete"));
        assert_eq!(
            fmi2SetString(c, [LABEL].as_ptr(), 1, [cs("z").as_ptr()].as_ptr()),
            ERROR
        );
        assert_eq!(fmi2SetInteger(c, [N_SUB].as_ptr(), 1, [2].as_ptr()), ERROR);
        assert_eq!(
            fmi2SetReal(c, [BIAS, U].as_ptr(), 2, [0.5, 1.0].as_ptr()),
            OK
        );
        assert_eq!(fmi2SetBoolean(c, [ENABLE].as_ptr(), 1, [0].as_ptr()), OK);
        assert_eq!(
            fmi2SetString(c, [TAG].as_ptr(), 1, [cs("tg").as_ptr()].as_ptr()),
            OK
        );
        assert_eq!(fmi2SetInteger(c, [MODE].as_ptr(), 1, [5].as_ptr()), OK);
        let (mut i, mut b, mut s) = ([0], [9], [null()]);
        assert_eq!(fmi2GetInteger(c, [N_SUB].as_ptr(), 1, i.as_mut_ptr()), OK);
        assert_eq!(i, [4]);
        assert_eq!(fmi2GetBoolean(c, [ENABLE].as_ptr(), 1, b.as_mut_ptr()), OK);
        assert_eq!(b, [0]);
        assert_eq!(fmi2GetString(c, [LABEL].as_ptr(), 1, s.as_mut_ptr()), OK);
        assert_eq!(CStr::from_ptr(s[0]).to_str(), Ok("lbl"));
        assert_eq!(get_r(c, KC), 4.0);
        // NULL element of a string array.
        assert_eq!(
            fmi2SetString(c, [TAG].as_ptr(), 1, [null()].as_ptr()),
            ERROR
        );
        fmi2FreeInstance(c);
    }
}

/// `Model::check_reals` sees the whole call: a constraint between two values
/// (the toy's `bias <= 10 k`) is judged on the values of the call, a refusal leaves
/// everything untouched, and a tunable parameter is checked the same way in StepComplete.
#[test]
fn whole_call_check() {
    let sink = Sink::default();
    unsafe {
        let c = inst(&callbacks(&sink), None, 0);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        let before = blob(c);
        // bias alone above 10 k (k = 1): refused, nothing set (u neither)
        assert_eq!(
            fmi2SetReal(c, [U, BIAS].as_ptr(), 2, [0.25, 20.0].as_ptr()),
            ERROR
        );
        assert!(
            sink.has(
                "fmi2SetReal: values refused: bias = 20 must be <= 10 k = 10; nothing was set"
            ),
            "{:?}",
            sink.messages()
        );
        assert_eq!(blob(c), before);
        // raising k in the same call makes the same bias valid
        assert_eq!(
            fmi2SetReal(c, [BIAS, K].as_ptr(), 2, [20.0, 3.0].as_ptr()),
            OK
        );
        assert_eq!((get_r(c, K), get_r(c, BIAS)), (3.0, 20.0));
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        // StepComplete: the tunable bias is checked against the k in force
        sink.clear();
        let before = blob(c);
        assert_eq!(fmi2SetReal(c, [BIAS].as_ptr(), 1, [31.0].as_ptr()), ERROR);
        assert!(
            sink.has("bias = 31 must be <= 10 k = 30"),
            "{:?}",
            sink.messages()
        );
        assert_eq!(blob(c), before);
        assert_eq!(fmi2SetReal(c, [BIAS].as_ptr(), 1, [-4.0].as_ptr()), OK);
        // applied: the next step integrates with it
        assert_eq!(fmi2DoStep(c, 0.0, 0.5, 1), OK);
        assert_eq!(get_r(c, Y), 0.5 * -4.0);
        fmi2FreeInstance(c);
    }
}

#[test]
fn null_arrays() {
    let sink = Sink::default();
    unsafe {
        let c = initialized(&sink);
        assert_eq!(fmi2SetReal(c, null(), 1, [1.0].as_ptr()), ERROR);
        assert!(sink.has("fmi2SetReal: vr[] is NULL"));
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, null()), ERROR);
        assert!(sink.has("fmi2SetReal: value[] is NULL"));
        assert_eq!(fmi2GetReal(c, [Y].as_ptr(), 1, null_mut()), ERROR);
        assert_eq!(fmi2GetInteger(c, null(), 2, null_mut()), ERROR);
        assert_eq!(fmi2SetString(c, [TAG].as_ptr(), 1, null()), ERROR);
        assert_eq!(fmi2GetString(c, [TAG].as_ptr(), 1, null_mut()), ERROR);
        // nvr == 0 never dereferences.
        assert_eq!(fmi2SetReal(c, null(), 0, null()), OK);
        assert_eq!(fmi2GetReal(c, null(), 0, null_mut()), OK);
        assert_eq!(fmi2SetString(c, null(), 0, null()), OK);
        assert_eq!(fmi2GetFMUstate(c, null_mut()), ERROR);
        assert_eq!(fmi2SetFMUstate(c, null_mut()), ERROR);
        assert_eq!(fmi2FreeFMUstate(c, null_mut()), ERROR);
        let mut s: FmuState = null_mut();
        assert_eq!(fmi2FreeFMUstate(c, &mut s), OK);
        assert_eq!(fmi2SerializedFMUstateSize(c, null_mut(), &mut 0), ERROR);
        assert_eq!(fmi2DeSerializeFMUstate(c, null(), 10, &mut s), ERROR);
        assert!(s.is_null());
        fmi2FreeInstance(c);
    }
}

// ------------------------------------------------------------------ lifecycle

#[test]
fn do_step_arguments_and_failures() {
    let sink = Sink::default();
    unsafe {
        let c = initialized(&sink);
        for (t, h) in [
            (0.0, 0.0),
            (0.0, -0.1),
            (0.0, f64::NAN),
            (f64::INFINITY, 0.1),
            (0.0, f64::INFINITY),
        ] {
            assert_eq!(fmi2DoStep(c, t, h, 1), ERROR, "t={t} h={h}");
        }
        assert!(sink.has("communicationStepSize"));
        // Argument errors leave the instance usable.
        step(c, 0.0, 1.0);
        // A model error: state Error, message logged, getters still allowed, reset recovers.
        sink.clear();
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [U_FAIL].as_ptr()), OK);
        assert_eq!(fmi2DoStep(c, 0.1, 0.1, 1), ERROR);
        assert!(sink.has("toy model asked to fail"));
        assert!(get_r(c, Y).is_finite());
        assert_eq!(fmi2DoStep(c, 0.1, 0.1, 1), ERROR);
        assert!(sink.has("called in state Error"));
        assert_eq!(fmi2Reset(c), OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn failed_exit_initialization_is_rolled_back() {
    let sink = Sink::default();
    unsafe {
        let c = inst(&callbacks(&sink), None, 0);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 1.0, 1, 0.5), ERROR); // stop < start
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, f64::NAN, 0, 0.0), ERROR);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(
            fmi2SetString(c, [LABEL].as_ptr(), 1, [cs("bad").as_ptr()].as_ptr()),
            OK
        );
        let before = blob(c);
        assert_eq!(fmi2ExitInitializationMode(c), ERROR);
        assert!(sink.has("label 'bad' is refused"));
        assert_eq!(blob(c), before);
        // Still in InitializationMode: fix and retry.
        assert_eq!(
            fmi2SetString(c, [LABEL].as_ptr(), 1, [cs("good").as_ptr()].as_ptr()),
            OK
        );
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn reset_returns_to_fresh() {
    let sink = Sink::default();
    unsafe {
        let fresh = inst(&callbacks(&sink), Some("file:///tmp/toy"), 0);
        let fresh_blob = blob(fresh);
        let c = initialized(&sink);
        assert_ne!(blob(c), fresh_blob, "initialized differs from fresh");
        for k in 0..5 {
            step(c, f64::from(k) * 0.1, 2.0);
        }
        assert_eq!(fmi2SetReal(c, [BIAS].as_ptr(), 1, [1.5].as_ptr()), OK);
        assert_ne!(blob(c), fresh_blob);
        assert_eq!(fmi2Reset(c), OK);
        assert_eq!(blob(c), fresh_blob);
        // And usable from scratch again: fixed parameters settable.
        assert_eq!(fmi2SetReal(c, [K].as_ptr(), 1, [3.0].as_ptr()), OK);
        fmi2FreeInstance(c);
        fmi2FreeInstance(fresh);
    }
}

#[test]
fn two_interleaved_instances_are_independent() {
    let sink = Sink::default();
    unsafe {
        let a = initialized(&sink);
        let b = initialized(&sink);
        let solo = initialized(&sink);
        for k in 0..20 {
            let t = f64::from(k) * 0.1;
            step(a, t, 1.0);
            step(b, t, -3.0);
            step(solo, t, 1.0);
        }
        assert_eq!(get_r(a, Y).to_bits(), get_r(solo, Y).to_bits());
        assert!((get_r(a, Y) - 2.0).abs() < 1e-12);
        assert!((get_r(b, Y) + 6.0).abs() < 1e-12);
        // States are tied to their instance.
        let mut s: FmuState = null_mut();
        assert_eq!(fmi2GetFMUstate(a, &mut s), OK);
        sink.clear();
        assert_eq!(fmi2SetFMUstate(b, s), ERROR);
        assert!(sink.has("another instance"));
        assert_eq!(fmi2FreeFMUstate(b, &mut s), ERROR);
        assert_eq!(fmi2FreeFMUstate(a, &mut s), OK);
        for c in [a, b, solo] {
            fmi2FreeInstance(c);
        }
    }
}

// ------------------------------------------------------------------ FMU state

#[test]
fn get_set_fmu_state_round_trip() {
    let sink = Sink::default();
    unsafe {
        let c = initialized(&sink);
        step(c, 0.0, 1.0);
        let mut s: FmuState = null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), OK);
        let saved = blob(c);
        let y = get_r(c, Y);
        step(c, 0.1, 5.0);
        assert_ne!(get_r(c, Y), y);
        assert_eq!(fmi2SetFMUstate(c, s), OK);
        assert_eq!(get_r(c, Y).to_bits(), y.to_bits());
        assert_eq!(blob(c), saved);
        // Overwrite an existing state in place.
        step(c, 0.1, 5.0);
        let s_before = s;
        assert_eq!(fmi2GetFMUstate(c, &mut s), OK);
        assert_eq!(s, s_before);
        let later = blob(c);
        assert_eq!(fmi2SetFMUstate(c, s), OK);
        assert_eq!(blob(c), later);
        // The FMI state is part of it: a state taken in StepComplete brings a
        // terminated instance back to StepComplete.
        assert_eq!(fmi2Terminate(c), OK);
        assert_eq!(fmi2DoStep(c, 0.2, 0.1, 1), ERROR);
        assert_eq!(fmi2SetFMUstate(c, s), OK);
        assert_eq!(fmi2DoStep(c, 0.2, 0.1, 1), OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut s), OK);
        assert!(s.is_null());
        fmi2FreeInstance(c);
    }
}

#[test]
fn serialize_round_trip_is_bit_exact() {
    let sink = Sink::default();
    unsafe {
        let c = initialized(&sink);
        // Values with awkward bit patterns.
        assert_eq!(fmi2SetReal(c, [BIAS].as_ptr(), 1, [-0.0].as_ptr()), OK);
        step(c, 0.0, 1e-310); // subnormal
        step(c, 0.1, 1.0 / 3.0);
        let b1 = blob(c);
        let y = get_r(c, Y);
        step(c, 0.2, 7.0);
        let mut s: FmuState = null_mut();
        assert_eq!(
            fmi2DeSerializeFMUstate(c, b1.as_ptr().cast(), b1.len(), &mut s),
            OK
        );
        assert!(!s.is_null());
        assert_eq!(fmi2SetFMUstate(c, s), OK);
        assert_eq!(get_r(c, Y).to_bits(), y.to_bits());
        assert_eq!(get_r(c, BIAS).to_bits(), (-0.0f64).to_bits());
        assert_eq!(blob(c), b1);
        // Deserialize into an existing state.
        assert_eq!(
            fmi2DeSerializeFMUstate(c, b1.as_ptr().cast(), b1.len(), &mut s),
            OK
        );
        assert_eq!(fmi2FreeFMUstate(c, &mut s), OK);
        // Serialize with the wrong size.
        assert_eq!(fmi2GetFMUstate(c, &mut s), OK);
        let mut buf = vec![0 as c_char; b1.len() + 1];
        assert_eq!(
            fmi2SerializeFMUstate(c, s, buf.as_mut_ptr(), b1.len() + 1),
            ERROR
        );
        assert_eq!(
            fmi2SerializeFMUstate(c, s, buf.as_mut_ptr(), b1.len() - 1),
            ERROR
        );
        assert!(sink.has("fmi2SerializedFMUstateSize"));
        assert_eq!(fmi2FreeFMUstate(c, &mut s), OK);
        fmi2FreeInstance(c);
    }
}

fn with_crc(mut body: Vec<u8>) -> Vec<u8> {
    let n = body.len() - 4;
    body.truncate(n);
    let crc = crc32(&body);
    body.extend_from_slice(&crc.to_le_bytes());
    body
}

#[test]
fn bad_blobs_are_refused_and_nothing_allocated() {
    let sink = Sink::default();
    unsafe {
        let c = initialized(&sink);
        step(c, 0.0, 1.0);
        let good = blob(c);
        let before = good.clone();
        let try_blob = |b: &[u8]| -> (i32, Vec<String>) {
            sink.clear();
            let mut s: FmuState = null_mut();
            let r = fmi2DeSerializeFMUstate(c, b.as_ptr().cast(), b.len(), &mut s);
            assert!(s.is_null() || r == OK, "allocated on failure");
            if !s.is_null() {
                assert_eq!(fmi2FreeFMUstate(c, &mut s), OK);
            }
            (r, sink.messages())
        };
        assert_eq!(try_blob(&good).0, OK);
        // Truncated at every length.
        for n in 0..good.len() {
            let (r, m) = try_blob(&good[..n]);
            assert_eq!(r, ERROR, "truncated to {n}");
            assert!(
                m.iter().any(|m| m.contains("fmi2DeSerializeFMUstate")),
                "{m:?}"
            );
        }
        let (_, m) = try_blob(&good[..good.len() - 1]);
        assert!(m[0].contains("truncated"), "{m:?}");
        // Trailing byte.
        let mut long = good.clone();
        long.push(0);
        assert_eq!(try_blob(&long).0, ERROR);
        // Every byte flipped (all bits), and every single bit of the payload region.
        for i in 0..good.len() {
            let mut b = good.clone();
            b[i] ^= 0xff;
            assert_eq!(try_blob(&b).0, ERROR, "byte {i} flipped");
            for bit in 0..8 {
                let mut b = good.clone();
                b[i] ^= 1 << bit;
                assert_eq!(try_blob(&b).0, ERROR, "byte {i} bit {bit}");
            }
        }
        let mut b = good.clone();
        let last = b.len() - 10;
        b[last] ^= 1;
        assert!(try_blob(&b).1[0].contains("checksum"));
        // Bad magic.
        let mut b = good.clone();
        b[0] = b'X';
        assert!(try_blob(&b).1[0].contains("magic"));
        // Wrong version, with a valid checksum.
        let mut b = good.clone();
        b[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
        let (r, m) = try_blob(&with_crc(b));
        assert_eq!(r, ERROR);
        assert!(m[0].contains("version 2"), "{m:?}");
        // Wrong GUID (same length), valid checksum.
        let mut b = good.clone();
        b[17] = if b[17] == b'0' { b'1' } else { b'0' };
        let (r, m) = try_blob(&with_crc(b));
        assert_eq!(r, ERROR);
        assert!(m[0].contains("GUID"), "{m:?}");
        // Invalid FMI state code, valid checksum.
        let glen = u32::from_le_bytes(good[12..16].try_into().unwrap()) as usize;
        let mut b = good.clone();
        b[24 + glen] = 9;
        assert!(try_blob(&with_crc(b)).1[0].contains("state code"));
        // A payload the model refuses (boolean byte 2), valid checksum.
        let mut b = good.clone();
        let enable_at = 24 + glen + 18 + 5 * 8 + 4 + 4;
        assert!(good[enable_at] <= 1);
        b[enable_at] = 2;
        let (r, m) = try_blob(&with_crc(b));
        assert_eq!(r, ERROR);
        assert!(m[0].contains("model refused"), "{m:?}");
        // Deserializing garbage into an existing state leaves it intact.
        let mut s: FmuState = null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), OK);
        assert_eq!(
            fmi2DeSerializeFMUstate(c, good.as_ptr().cast(), 10, &mut s),
            ERROR
        );
        assert_eq!(fmi2SetFMUstate(c, s), OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut s), OK);
        assert_eq!(blob(c), before);
        fmi2FreeInstance(c);
    }
}

// ------------------------------------------------------------------ panics

#[test]
fn panic_in_model_is_fatal_not_abort() {
    let sink = Sink::default();
    unsafe {
        let c = initialized(&sink);
        let other = initialized(&sink);
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [U_PANIC].as_ptr()), OK);
        sink.clear();
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), FATAL);
        let rec = sink.take();
        assert!(
            rec.iter().any(|r| r.status == FATAL
                && r.category == "logStatusFatal"
                && r.message.contains("fmi2DoStep")
                && r.message.contains("toy model asked to panic")),
            "{rec:?}"
        );
        // Unusable from now on, but freeable; the other instance is unaffected.
        let mut y = [0.0];
        assert_eq!(fmi2GetReal(c, [Y].as_ptr(), 1, y.as_mut_ptr()), ERROR);
        assert_eq!(fmi2Reset(c), ERROR);
        assert!(sink.has("called in state Fatal"));
        step(other, 0.0, 1.0);
        fmi2FreeInstance(c);
        fmi2FreeInstance(other);
    }
}

/// `fmi2::abi::current_state` (the fuzzers' oracle) gives, but for the CRC-32 at the end, what `fmi2GetFMUstate`,
/// `fmi2SerializedFMUstateSize` and `fmi2SerializeFMUstate` give, in every state it is
/// asked in, reusing its buffer; and is refused where `fmi2GetFMUstate` is (Fatal).
#[test]
fn current_state_is_the_serialized_state_got_now() {
    let sink = Sink::default();
    let mut buf = Vec::new();
    let current = |c: Component, buf: &mut Vec<u8>| unsafe {
        fmi_layer::fmi2::abi::current_state::<common::Toy>(c, buf)
    };
    unsafe {
        assert_eq!(current(null_mut(), &mut buf), ERROR);
        let c = inst(&callbacks(&sink), Some("file:///tmp/toy"), 0);
        let mut seen: Vec<Vec<u8>> = Vec::new();
        let mut check = |c: Component, buf: &mut Vec<u8>| {
            assert_eq!(current(c, buf), OK);
            let full = blob(c);
            let (body, crc) = full.split_at(full.len() - 4);
            assert_eq!(*buf, body);
            assert_eq!(crc, fmi_layer::envelope::crc32(body).to_le_bytes());
            seen.push(buf.clone());
        };
        check(c, &mut buf);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        check(c, &mut buf);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        check(c, &mut buf);
        step(c, 0.0, 1.0);
        check(c, &mut buf);
        assert_eq!(fmi2Terminate(c), OK);
        check(c, &mut buf);
        for (i, a) in seen.iter().enumerate() {
            for b in &seen[i + 1..] {
                assert_ne!(a, b);
            }
        }
        // refused with fmi2GetFMUstate after a caught panic
        assert_eq!(fmi2Reset(c), OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        assert_eq!(fmi2SetReal(c, [U].as_ptr(), 1, [U_PANIC].as_ptr()), OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), FATAL);
        let mut s: FmuState = null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), ERROR);
        assert_eq!(current(c, &mut buf), ERROR);
        fmi2FreeInstance(c);
    }
}

// ------------------------------------------------------------------ logging

#[test]
fn debug_logging_categories() {
    let sink = Sink::default();
    unsafe {
        let c = initialized(&sink);
        let events = |sink: &Sink| {
            sink.take()
                .iter()
                .filter(|r| r.category == "logEvents")
                .count()
        };
        sink.clear();
        step(c, 0.0, 1.0);
        assert_eq!(events(&sink), 0, "logging is off");
        let cat = cs("logEvents");
        assert_eq!(fmi2SetDebugLogging(c, 1, 1, [cat.as_ptr()].as_ptr()), OK);
        step(c, 0.1, 1.0);
        let rec = sink.take();
        assert!(rec.iter().any(|r| r.category == "logEvents"
            && r.status == OK
            && r.message == "step"
            && r.instance == "toy"));
        assert_eq!(fmi2SetDebugLogging(c, 0, 1, [cat.as_ptr()].as_ptr()), OK);
        step(c, 0.2, 1.0);
        assert_eq!(events(&sink), 0);
        // logAll enables everything.
        let all = cs("logAll");
        assert_eq!(fmi2SetDebugLogging(c, 1, 1, [all.as_ptr()].as_ptr()), OK);
        step(c, 0.3, 1.0);
        assert_eq!(events(&sink), 1);
        // nCategories = 0: all on / all off.
        assert_eq!(fmi2SetDebugLogging(c, 0, 0, null()), OK);
        step(c, 0.4, 1.0);
        assert_eq!(events(&sink), 0);
        assert_eq!(fmi2SetDebugLogging(c, 1, 0, null()), OK);
        step(c, 0.5, 1.0);
        assert_eq!(events(&sink), 1);
        // An unknown category: error naming it, nothing changed (still all on).
        let bad = cs("logNope");
        assert_eq!(
            fmi2SetDebugLogging(c, 0, 2, [cat.as_ptr(), bad.as_ptr()].as_ptr()),
            ERROR
        );
        assert!(sink.has("unknown log category 'logNope'"));
        sink.clear();
        step(c, 0.6, 1.0);
        assert_eq!(events(&sink), 1);
        assert_eq!(fmi2SetDebugLogging(c, 1, 1, null()), ERROR);
        fmi2FreeInstance(c);

        // Warnings only with logStatusWarning: the model warns in exitInitialization when bias != 0.
        let run = |cats: &[&str]| -> Vec<Record> {
            let c = inst(&callbacks(&sink), None, 0);
            let cats: Vec<CString> = cats.iter().map(|s| cs(s)).collect();
            let ptrs: Vec<*const c_char> = cats.iter().map(|s| s.as_ptr()).collect();
            assert_eq!(fmi2SetDebugLogging(c, 1, ptrs.len(), ptrs.as_ptr()), OK);
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(c), OK);
            assert_eq!(fmi2SetReal(c, [BIAS].as_ptr(), 1, [1.0].as_ptr()), OK);
            assert_eq!(fmi2ExitInitializationMode(c), OK);
            assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), OK);
            fmi2FreeInstance(c);
            sink.take()
        };
        sink.clear();
        let r = run(&["logStatusWarning"]);
        assert!(
            r.iter()
                .any(|r| r.status == WARNING && r.message == "bias is not zero")
        );
        assert!(!r.iter().any(|r| r.category == "logEvents"));
        let r = run(&["logEvents"]);
        assert!(!r.iter().any(|r| r.status == WARNING));
        assert!(r.iter().any(|r| r.category == "logEvents"));
        // Errors are logged with logging off.
        let c = inst(&callbacks(&sink), None, 0);
        sink.clear();
        assert_eq!(fmi2Terminate(c), ERROR);
        assert!(sink.has("fmi2Terminate: illegal call sequence: called in state Instantiated"));
        fmi2FreeInstance(c);
    }
}

// ------------------------------------------------------------------ fmuResourceLocation

/// The resources path the toy model got from `fmuResourceLocation = res`.
unsafe fn resources_seen(res: &str) -> String {
    let sink = Sink::default();
    unsafe {
        let c = inst(&callbacks(&sink), Some(res), 1);
        assert!(!c.is_null(), "{res}: {:?}", sink.messages());
        assert_eq!(sink.messages(), ["instantiated"], "{res}: no warning");
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        let mut s = [null()];
        assert_eq!(fmi2GetString(c, [RES].as_ptr(), 1, s.as_mut_ptr()), OK);
        let seen = CStr::from_ptr(s[0]).to_str().unwrap().to_string();
        fmi2FreeInstance(c);
        seen
    }
}

#[test]
fn plain_absolute_path_is_a_resource_location() {
    unsafe {
        // a plain path is taken literally (no percent decoding), a file: URI is decoded
        #[cfg(not(windows))]
        {
            assert_eq!(
                resources_seen("/opt/my fmu/resources"),
                "/opt/my fmu/resources"
            );
            assert_eq!(resources_seen("/tmp/a%20b/"), "/tmp/a%20b/");
            assert_eq!(resources_seen("file:///tmp/a%20b/"), "/tmp/a b/");
            assert_eq!(resources_seen("file:/tmp/x"), "/tmp/x");
        }
        // on Windows an absolute path has a drive; file:///C:/... names it
        #[cfg(windows)]
        {
            assert_eq!(
                resources_seen(r"C:\opt\my fmu\resources"),
                r"C:\opt\my fmu\resources"
            );
            assert_eq!(resources_seen(r"C:\tmp\a%20b\"), r"C:\tmp\a%20b\");
            assert_eq!(resources_seen("file:///C:/tmp/a%20b/"), r"C:\tmp\a b\");
            assert_eq!(resources_seen("file:/C:/x"), r"C:\x");
        }
    }
}

#[test]
fn unusable_resource_location_is_refused_and_named() {
    let mut refused = vec![
        "http://example.com/x",
        "relative/resources",
        "",
        "file:///bad%zz",
        "file:relative",
    ];
    // a host names a UNC share on Windows (\\server\share), nothing elsewhere
    if cfg!(not(windows)) {
        refused.push("file://server/share");
    }
    for res in refused {
        let sink = Sink::default();
        let c = unsafe { inst(&callbacks(&sink), Some(res), 0) };
        assert!(c.is_null(), "{res:?} was accepted");
        let rec = sink.take();
        assert!(
            rec.iter().any(|r| r.status == ERROR
                && r.category == "logStatusError"
                && r.message.contains(&format!("fmuResourceLocation '{res}'"))),
            "{res:?}: {rec:?}"
        );
    }
    // a non-UTF-8 location is refused too (never treated as "no location")
    let sink = Sink::default();
    let name = cs("toy");
    let g = guid();
    let bad = CString::new(b"file:///tmp/\xff".to_vec()).unwrap();
    let c = unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            1,
            g.as_ptr(),
            bad.as_ptr(),
            &callbacks(&sink),
            0,
            0,
        )
    };
    assert!(c.is_null());
    assert!(sink.has("fmuResourceLocation"), "{:?}", sink.messages());
}

#[test]
fn model_failure_names_the_resource_location() {
    // an absolute path on this platform
    let fail = if cfg!(windows) {
        r"C:\tmp\fail"
    } else {
        "/tmp/fail"
    };
    let sink = Sink::default();
    assert!(unsafe { inst(&callbacks(&sink), Some(fail), 0) }.is_null());
    assert!(sink.has("requested a failure"), "{:?}", sink.messages());
    assert!(
        sink.has(&format!("fmuResourceLocation '{fail}'")),
        "{:?}",
        sink.messages()
    );
}

// ------------------------------------------------------------------ memory callbacks

/// A full run of the toy: initialization, steps, an FMU state round trip, reset.
unsafe fn full_run(c: Component) {
    unsafe {
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        for i in 0..5 {
            step(c, 0.1 * f64::from(i), 0.5);
        }
        let b = blob(c);
        let mut s: FmuState = null_mut();
        assert_eq!(
            fmi2DeSerializeFMUstate(c, b.as_ptr().cast(), b.len(), &mut s),
            OK
        );
        assert_eq!(fmi2SetFMUstate(c, s), OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut s), OK);
        assert_eq!(fmi2Reset(c), OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn null_memory_callbacks_are_accepted() {
    let sink = Sink::default();
    for (alloc, free) in [(false, false), (true, false), (false, true)] {
        let mut cb = callbacks(&sink);
        if !alloc {
            cb.allocate_memory = None;
        }
        if !free {
            cb.free_memory = None;
        }
        sink.clear();
        unsafe {
            let c = inst(&cb, Some("file:///tmp/toy"), 1);
            assert!(!c.is_null(), "{:?}", sink.messages());
            full_run(c);
        }
        assert!(!sink.has("allocateMemory"), "{:?}", sink.messages());
    }
}

#[test]
fn null_logger_and_memory_callbacks_log_nothing() {
    let sink = Sink::default();
    let mut cb = callbacks(&sink);
    cb.logger = None;
    cb.allocate_memory = None;
    cb.free_memory = None;
    unsafe {
        let c = inst(&cb, Some("file:///tmp/toy"), 1);
        assert!(!c.is_null());
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), ERROR); // wrong state: logged nowhere
        full_run(c);
        // a refused instantiation with no logger: NULL, no crash
        assert!(inst(&cb, Some("relative"), 1).is_null());
    }
    assert!(sink.messages().is_empty());
}
