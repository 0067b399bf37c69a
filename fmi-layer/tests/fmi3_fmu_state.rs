//! FMI 3.0 FMU state: get/set/serialize round trips (model and state machine), every
//! corrupted blob refused (each flipped bit, each truncation, another token, another
//! interface, another instance's state), and nothing changes on a refusal.

#[macro_use]
mod fmi3_common;
use fmi3_common::*;
use std::ptr::null_mut;

use fmi_layer::envelope::crc32;
use fmi_layer::fmi3::abi::{Fmi3Instance, FmuState3};

fmi_layer::export_fmi3!(fmi3_common::Clocked);
fmi3_helpers!(Clocked);

type M = Clocked;

fn v(name: &str) -> u32 {
    vr::<M>(name)
}

unsafe fn serialize(c: Fmi3Instance, st: FmuState3) -> Vec<u8> {
    let mut n = 0;
    unsafe {
        assert_eq!(fmi3SerializedFMUStateSize(c, st, &mut n), OK);
        let mut b = vec![0u8; n];
        assert_eq!(fmi3SerializeFMUState(c, st, b.as_mut_ptr(), n), OK);
        b
    }
}

unsafe fn snapshot_bytes(c: Fmi3Instance) -> Vec<u8> {
    unsafe {
        let mut st = null_mut();
        assert_eq!(fmi3GetFMUState(c, &mut st), OK);
        let b = serialize(c, st);
        assert_eq!(fmi3FreeFMUState(c, &mut st), OK);
        b
    }
}

unsafe fn deserialize(c: Fmi3Instance, b: &[u8]) -> (i32, FmuState3) {
    let mut st = null_mut();
    let s = unsafe { fmi3DeserializeFMUState(c, b.as_ptr(), b.len(), &mut st) };
    (s, st)
}

/// Everything observable: outputs, inputs, time.
unsafe fn observe(c: Fmi3Instance) -> Vec<u64> {
    unsafe {
        let mut out = Vec::new();
        for (n, len) in [("x", 1), ("p", 3), ("M", 4), ("y", 1), ("time", 1)] {
            let (s, vals) = get_f64s(c, v(n), len);
            assert_eq!(s, OK);
            out.extend(vals.iter().map(|x| x.to_bits()));
        }
        let mut i = [0; 2];
        assert_eq!(
            fmi3GetInt32(c, [v("ki"), v("count")].as_ptr(), 2, i.as_mut_ptr(), 2),
            OK
        );
        out.extend(i.iter().map(|&k| k as u64));
        out
    }
}

#[test]
fn round_trips_restore_model_and_state_machine() {
    let sink = Sink::default();
    let tick = v("tick");
    unsafe {
        let c = initialized_cs(&sink, true);
        // event mode, clock ticked in this event mode
        assert_eq!(
            fmi3SetFloat64(c, [v("x")].as_ptr(), 1, [0.75].as_ptr(), 1),
            OK
        );
        assert_eq!(fmi3SetClock(c, [tick].as_ptr(), 1, [1].as_ptr()), OK);
        let (mut a, mut b, mut cc, mut d, mut e, mut t) = (0u8, 0u8, 0u8, 0u8, 0u8, 0.0);
        assert_eq!(
            fmi3UpdateDiscreteStates(c, &mut a, &mut b, &mut cc, &mut d, &mut e, &mut t),
            OK
        );
        let mut st = null_mut();
        assert_eq!(fmi3GetFMUState(c, &mut st), OK);
        let blob = serialize(c, st);
        let before = observe(c);
        // move on: step mode, steps, another tick
        assert_eq!(fmi3EnterStepMode(c), OK);
        assert_eq!(do_step(c, 0.0, 0.25), OK);
        assert_eq!(fmi3EnterEventMode(c), OK);
        assert_eq!(fmi3SetClock(c, [tick].as_ptr(), 1, [1].as_ptr()), OK);
        assert_ne!(observe(c), before);
        // back: the state machine too (event mode, the clock already ticked)
        assert_eq!(fmi3SetFMUState(c, st), OK);
        assert_eq!(observe(c), before);
        sink.clear();
        assert_eq!(fmi3SetClock(c, [tick].as_ptr(), 1, [1].as_ptr()), ERROR);
        assert!(sink.has("already ticked"));
        assert_eq!(fmi3EnterStepMode(c), OK);
        assert_eq!(do_step(c, 0.0, 0.25), OK);
        let after_step = observe(c);
        // the serialized copy restores the same, and serializes to the same bytes
        let (s, st2) = deserialize(c, &blob);
        assert_eq!(s, OK, "{:?}", sink.messages());
        assert_eq!(serialize(c, st2), blob);
        let mut st2 = st2;
        assert_eq!(fmi3SetFMUState(c, st2), OK);
        assert_eq!(observe(c), before);
        assert_eq!(fmi3EnterStepMode(c), OK);
        assert_eq!(do_step(c, 0.0, 0.25), OK);
        assert_eq!(
            observe(c),
            after_step,
            "the same step from the restored state"
        );
        // GetFMUState into an existing state overwrites it
        assert_eq!(fmi3GetFMUState(c, &mut st2), OK);
        assert_eq!(observe(c), after_step);
        let overwritten = serialize(c, st2);
        assert_ne!(overwritten, blob);
        assert_eq!(serialize(c, st2), overwritten, "serialized again: the same");
        // DeserializeFMUState into an existing (serialized) state replaces it too
        assert_eq!(
            fmi3DeserializeFMUState(c, blob.as_ptr(), blob.len(), &mut st2),
            OK
        );
        assert_eq!(serialize(c, st2), blob);
        assert_eq!(fmi3GetFMUState(c, &mut st2), OK);
        assert_eq!(serialize(c, st2), overwritten);
        // Reset, then restore a state of an initialized instance
        assert_eq!(fmi3Reset(c), OK);
        assert_eq!(fmi3SetFMUState(c, st), OK);
        assert_eq!(observe(c), before);
        assert_eq!(fmi3FreeFMUState(c, &mut st), OK);
        assert!(st.is_null());
        assert_eq!(fmi3FreeFMUState(c, &mut st), OK, "freeing NULL is a no-op");
        assert_eq!(fmi3FreeFMUState(c, &mut st2), OK);
        fmi3FreeInstance(c);
    }
}

#[test]
fn every_corrupted_blob_is_refused_and_changes_nothing() {
    let sink = Sink::default();
    unsafe {
        let c = initialized_se(&sink);
        assert_eq!(fmi3ActivateModelPartition(c, v("tick"), 0.0), OK);
        let blob = snapshot_bytes(c);
        let before = observe(c);
        for i in 0..blob.len() {
            for bit in 0..8 {
                let mut b = blob.clone();
                b[i] ^= 1 << bit;
                let (s, st) = deserialize(c, &b);
                assert_eq!(s, ERROR, "byte {i} bit {bit}");
                assert!(st.is_null());
            }
        }
        for n in 0..blob.len() {
            let (s, st) = deserialize(c, &blob[..n]);
            assert_eq!(s, ERROR, "truncated to {n}");
            assert!(st.is_null());
        }
        let mut long = blob.clone();
        long.push(0);
        assert_eq!(deserialize(c, &long).0, ERROR);
        assert_eq!(observe(c), before);
        // a deserialized state can be set; the instance was not touched before
        let (s, mut st) = deserialize(c, &blob);
        assert_eq!(s, OK);
        assert_eq!(fmi3FreeFMUState(c, &mut st), OK);
        fmi3FreeInstance(c);
    }
}

/// Re-seal a blob after editing it (a valid CRC), so the checks behind it are reached.
fn reseal(mut b: Vec<u8>) -> Vec<u8> {
    let n = b.len();
    let crc = crc32(&b[..n - 4]);
    b[n - 4..].copy_from_slice(&crc.to_le_bytes());
    b
}

#[test]
fn another_token_interface_or_instance_is_refused() {
    let sink = Sink::default();
    unsafe {
        let se = initialized_se(&sink);
        let cs = initialized_cs(&sink, false);
        let ev = initialized_cs(&sink, true);
        let blob = snapshot_bytes(se);
        // another token: one character of it changed, checksum made valid again
        let tok = vars::<M>().instantiation_token;
        let at = blob
            .windows(tok.len())
            .position(|w| w == tok.as_bytes())
            .expect("the token is in the envelope");
        let mut other = blob.clone();
        other[at + 1] = if other[at + 1] == b'0' { b'1' } else { b'0' };
        sink.clear();
        assert_eq!(deserialize(se, &reseal(other)).0, ERROR);
        assert!(
            sink.has("belongs to another model"),
            "{:?}",
            sink.messages()
        );
        // a Scheduled Execution state into Co-Simulation instances
        for c in [cs, ev] {
            sink.clear();
            assert_eq!(deserialize(c, &blob).0, ERROR);
            assert!(sink.has("another interface"), "{:?}", sink.messages());
        }
        // an FMI 3.0 state field that disagrees with the envelope's, made valid otherwise
        let layer = blob
            .windows(4)
            .position(|w| w == fmi_layer::fmi3::LAYER3_MAGIC)
            .unwrap();
        let mut odd = blob.clone();
        odd[layer + 4] = 1; // InitializationMode, the envelope says StepComplete
        sink.clear();
        assert_eq!(deserialize(se, &reseal(odd)).0, ERROR);
        assert!(sink.has("does not match"), "{:?}", sink.messages());
        let mut odd = blob.clone();
        odd[layer + 4] = 3; // StepMode: not reachable in Scheduled Execution
        assert_eq!(deserialize(se, &reseal(odd)).0, ERROR);
        assert!(sink.has("not reachable"), "{:?}", sink.messages());
        // a state created by another instance
        let mut st = null_mut();
        assert_eq!(fmi3GetFMUState(cs, &mut st), OK);
        sink.clear();
        assert_eq!(fmi3SetFMUState(ev, st), ERROR);
        assert!(sink.has("created by another instance"));
        let mut junk = [0u64; 8];
        assert_eq!(fmi3SetFMUState(cs, junk.as_mut_ptr().cast()), ERROR);
        assert_eq!(fmi3SetFMUState(cs, null_mut()), ERROR);
        assert_eq!(fmi3FreeFMUState(cs, &mut st), OK);
        // a wrong size for SerializeFMUState
        assert_eq!(fmi3GetFMUState(cs, &mut st), OK);
        let mut n = 0;
        assert_eq!(fmi3SerializedFMUStateSize(cs, st, &mut n), OK);
        let mut b = vec![0u8; n + 1];
        sink.clear();
        assert_eq!(fmi3SerializeFMUState(cs, st, b.as_mut_ptr(), n + 1), ERROR);
        assert!(sink.has("fmi3SerializedFMUStateSize"));
        assert_eq!(fmi3FreeFMUState(cs, &mut st), OK);
        for c in [se, cs, ev] {
            fmi3FreeInstance(c);
        }
    }
}

/// Found by fmi3_sequences under valgrind (another random seed): a clock set active in
/// event mode, then fmi3Terminate; or ticked, then fmi3EnterStepMode: the serialized
/// state carried the event-mode clock flags into a state without event mode, and its
/// own deserialization refused it.
#[test]
fn states_left_from_event_mode_serialize_and_restore() {
    let sink = Sink::default();
    let tick = v("tick");
    unsafe {
        for leave in ["terminate", "step mode", "failed tick"] {
            let c = initialized_cs(&sink, true);
            assert_eq!(fmi3SetClock(c, [tick].as_ptr(), 1, [1].as_ptr()), OK);
            match leave {
                "terminate" => assert_eq!(fmi3Terminate(c), OK),
                "step mode" => {
                    let (mut a, mut b, mut cc, mut d, mut e, mut t) =
                        (0u8, 0u8, 0u8, 0u8, 0u8, 0.0);
                    assert_eq!(
                        fmi3UpdateDiscreteStates(
                            c, &mut a, &mut b, &mut cc, &mut d, &mut e, &mut t
                        ),
                        OK
                    );
                    assert_eq!(fmi3EnterStepMode(c), OK);
                }
                _ => {
                    assert_eq!(
                        fmi3SetFloat64(c, [v("x")].as_ptr(), 1, [2e6].as_ptr(), 1),
                        OK
                    );
                    let (mut a, mut b, mut cc, mut d, mut e, mut t) =
                        (0u8, 0u8, 0u8, 0u8, 0u8, 0.0);
                    assert_eq!(
                        fmi3UpdateDiscreteStates(
                            c, &mut a, &mut b, &mut cc, &mut d, &mut e, &mut t
                        ),
                        ERROR
                    );
                }
            }
            let blob = snapshot_bytes(c);
            sink.clear();
            let (s, mut st) = deserialize(c, &blob);
            assert_eq!(s, OK, "{leave}: {:?}", sink.messages());
            assert_eq!(fmi3SetFMUState(c, st), OK);
            assert_eq!(fmi3FreeFMUState(c, &mut st), OK);
            fmi3FreeInstance(c);
        }
    }
}

/// `fmi3::abi::current_state` (the fuzzers' oracle) gives, but for the CRC-32 at the end, what `fmi3GetFMUState`,
/// `fmi3SerializedFMUStateSize` and `fmi3SerializeFMUState` give, in every state it is
/// asked in, reusing its buffer; and is refused where `fmi3GetFMUState` is.
#[test]
fn current_state_is_the_serialized_state_got_now() {
    let sink = Sink::default();
    let mut buf = Vec::new();
    let current = |c: Fmi3Instance, buf: &mut Vec<u8>| unsafe {
        fmi_layer::fmi3::abi::current_state::<M>(c, buf)
    };
    unsafe {
        assert_eq!(current(null_mut(), &mut buf), ERROR);
        let c = initialized_cs(&sink, true);
        let mut seen = Vec::new();
        let mut check = |c: Fmi3Instance, buf: &mut Vec<u8>| {
            assert_eq!(current(c, buf), OK);
            let full = snapshot_bytes(c);
            let (body, crc) = full.split_at(full.len() - 4);
            assert_eq!(*buf, body);
            assert_eq!(crc, fmi_layer::envelope::crc32(body).to_le_bytes());
            seen.push(buf.clone());
        };
        check(c, &mut buf);
        assert_eq!(
            fmi3SetFloat64(c, [v("x")].as_ptr(), 1, [0.75].as_ptr(), 1),
            OK
        );
        check(c, &mut buf);
        assert_eq!(fmi3EnterStepMode(c), OK);
        check(c, &mut buf);
        assert_eq!(do_step(c, 0.0, 0.25), OK);
        check(c, &mut buf);
        assert_eq!(fmi3Terminate(c), OK);
        check(c, &mut buf);
        assert_eq!(fmi3Reset(c), OK);
        check(c, &mut buf);
        // each state is a different blob (the comparison means something)
        for (i, a) in seen.iter().enumerate() {
            for b in &seen[i + 1..] {
                assert_ne!(a, b);
            }
        }
        fmi3FreeInstance(c);
    }
}
