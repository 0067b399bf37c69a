//! Random call sequences through the exported C symbols, against a reference model of
//! the FMI 2.0 co-simulation state machine (section 4.2.4) and of the toy model.
//!
//! Every status is predicted by the reference model, written here independently of the
//! layer's masks: a call in a state that does not allow it returns fmi2Error and changes
//! nothing; a refused value changes nothing; a failing step moves to Error, a panicking
//! one to Fatal; fmi2Reset returns to a fresh instance; fmi2SetFMUstate restores the
//! state machine with the model. Outputs read back must be bit-identical to the
//! reference model's, whatever came before.

mod common;
#[macro_use]
mod fmu_state_calls;
use common::*;
use std::ffi::{CString, c_int};
use std::ptr::{null, null_mut};

use fmi_layer::fmi2::abi::{Component, FmuState};
use proptest::prelude::*;

fmi_layer::export_fmi2!(common::Toy);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum S {
    Instantiated,
    Init,
    StepComplete,
    Error,
    Terminated,
    Fatal,
}

/// The reference model: the state machine and the toy's values.
#[derive(Debug, Clone, PartialEq)]
struct Spec {
    state: S,
    start: f64,
    t: f64,
    u: f64,
    x: f64,
    k: f64,
    bias: f64,
}

impl Spec {
    fn fresh() -> Spec {
        Spec {
            state: S::Instantiated,
            start: 0.0,
            t: 0.0,
            u: 0.0,
            x: 0.0,
            k: 1.0,
            bias: 0.0,
        }
    }
}

#[derive(Debug, Clone)]
enum Op {
    Setup(f64),
    EnterInit,
    ExitInit,
    SetU(f64),
    SetK(f64),
    /// The tunable `bias` alone.
    SetBias(f64),
    /// `k` and `bias` in one fmi2SetReal call (the toy's per-call rule `bias <= 10 k`).
    SetKBias(f64, f64),
    DoStep(f64),
    GetY,
    Terminate,
    Reset,
    SaveState,
    RestoreState,
    SerializeRoundTrip,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        1 => prop_oneof![Just(0.0), Just(0.5)].prop_map(Op::Setup),
        1 => Just(Op::EnterInit),
        1 => Just(Op::ExitInit),
        2 => prop_oneof![
            6 => -2.0..2.0f64,
            1 => Just(U_FAIL),
            1 => Just(U_PANIC),
            1 => Just(f64::NAN),
        ]
        .prop_map(Op::SetU),
        1 => prop_oneof![-1.0..3.0f64, Just(f64::INFINITY)].prop_map(Op::SetK),
        1 => prop_oneof![4 => -1.0..25.0f64, 1 => Just(f64::NAN)].prop_map(Op::SetBias),
        1 => (0.5..3.0f64, -1.0..40.0f64).prop_map(|(k, b)| Op::SetKBias(k, b)),
        4 => prop_oneof![4 => Just(0.01), 2 => Just(0.1), 1 => Just(0.0), 1 => Just(-0.1)]
            .prop_map(Op::DoStep),
        2 => Just(Op::GetY),
        1 => Just(Op::Terminate),
        1 => Just(Op::Reset),
        1 => Just(Op::SaveState),
        1 => Just(Op::RestoreState),
        1 => Just(Op::SerializeRoundTrip),
    ]
}

/// Predict the status of `op` in `spec` and apply its effect to `spec`.
fn predict(spec: &mut Spec, saved: &Option<Spec>, op: &Op) -> c_int {
    use S::*;
    let s = spec.state;
    let allowed = |states: &[S]| states.contains(&s);
    let not_fatal = s != Fatal;
    match *op {
        Op::Setup(start) if allowed(&[Instantiated]) => {
            spec.start = start;
            OK
        }
        Op::EnterInit if allowed(&[Instantiated]) => {
            spec.state = Init;
            spec.t = spec.start;
            OK
        }
        Op::ExitInit if allowed(&[Init]) => {
            spec.state = StepComplete;
            spec.x = 0.0;
            OK
        }
        Op::SetU(v) if allowed(&[Instantiated, Init, StepComplete]) => {
            if v.is_finite() {
                spec.u = v;
                OK
            } else {
                ERROR
            }
        }
        // k is a fixed parameter (only before fmi2ExitInitializationMode) and must be > 0,
        // and the toy's per-call rule bias <= 10 k holds with the new k
        Op::SetK(v) if allowed(&[Instantiated, Init]) => {
            if v.is_finite() && v > 0.0 && spec.bias <= 10.0 * v {
                spec.k = v;
                OK
            } else {
                ERROR
            }
        }
        Op::SetK(_) => ERROR,
        // bias is tunable (also in StepComplete); the call is refused when bias > 10 k
        Op::SetBias(v) if allowed(&[Instantiated, Init, StepComplete]) => {
            if v.is_finite() && v <= 10.0 * spec.k {
                spec.bias = v;
                OK
            } else {
                ERROR
            }
        }
        // with k in the call: only before fmi2ExitInitializationMode; the rule uses the new k
        Op::SetKBias(k, b) if allowed(&[Instantiated, Init]) => {
            if k > 0.0 && b <= 10.0 * k {
                spec.k = k;
                spec.bias = b;
                OK
            } else {
                ERROR
            }
        }
        Op::DoStep(h) if allowed(&[StepComplete]) => {
            if h <= 0.0 {
                ERROR
            } else if spec.u == U_PANIC {
                spec.state = Fatal;
                FATAL
            } else if spec.u == U_FAIL {
                spec.state = Error;
                ERROR
            } else {
                spec.x += h * (spec.k * spec.u + spec.bias);
                spec.t += h;
                OK
            }
        }
        Op::GetY if allowed(&[Init, StepComplete, Error, Terminated]) => OK,
        Op::Terminate if allowed(&[StepComplete]) => {
            spec.state = Terminated;
            OK
        }
        Op::Reset if not_fatal => {
            *spec = Spec::fresh();
            OK
        }
        Op::SaveState | Op::SerializeRoundTrip if not_fatal => OK,
        Op::RestoreState if not_fatal => {
            if let Some(v) = saved {
                *spec = v.clone();
            }
            OK
        }
        _ => ERROR,
    }
}

/// Run `op` on the instance; `Some(y)` for a successful fmi2GetReal of y.
unsafe fn perform(c: Component, slot: &mut FmuState, op: &Op) -> (c_int, Option<f64>) {
    unsafe {
        match *op {
            Op::Setup(start) => (fmi2SetupExperiment(c, 0, 0.0, start, 0, 0.0), None),
            Op::EnterInit => (fmi2EnterInitializationMode(c), None),
            Op::ExitInit => (fmi2ExitInitializationMode(c), None),
            Op::SetU(v) => (fmi2SetReal(c, [U].as_ptr(), 1, [v].as_ptr()), None),
            Op::SetK(v) => (fmi2SetReal(c, [K].as_ptr(), 1, [v].as_ptr()), None),
            Op::SetBias(v) => (fmi2SetReal(c, [BIAS].as_ptr(), 1, [v].as_ptr()), None),
            Op::SetKBias(k, b) => (fmi2SetReal(c, [K, BIAS].as_ptr(), 2, [k, b].as_ptr()), None),
            Op::DoStep(h) => {
                let mut t = f64::NAN;
                // the communication point is the instance's own time when it has one
                if fmi2GetRealStatus(c, 2, &mut t) != OK {
                    t = 0.0;
                }
                (fmi2DoStep(c, t, h, 1), None)
            }
            Op::GetY => {
                let mut y = [f64::NAN];
                let r = fmi2GetReal(c, [Y].as_ptr(), 1, y.as_mut_ptr());
                (r, (r == OK).then_some(y[0]))
            }
            Op::Terminate => (fmi2Terminate(c), None),
            Op::Reset => (fmi2Reset(c), None),
            Op::SaveState => (fmi2_state_fns!().save(c, slot), None),
            // nothing saved: a get-and-free (the reference model keeps its state too)
            Op::RestoreState => (fmi2_state_fns!().restore(c, *slot), None),
            Op::SerializeRoundTrip => (fmi2_state_fns!().round_trip(c), None),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn random_call_sequences_follow_the_state_machine(ops in prop::collection::vec(op(), 1..60)) {
        let sink = Sink::default();
        let cb = callbacks(&sink);
        let name = CString::new("seq").unwrap();
        let g = guid();
        let mut spec = Spec::fresh();
        let mut saved: Option<Spec> = None;
        let mut slot: FmuState = null_mut();
        unsafe {
            let c = fmi2Instantiate(name.as_ptr(), 1, g.as_ptr(), null(), &cb, 0, 0);
            prop_assert!(!c.is_null());
            for (i, o) in ops.iter().enumerate() {
                let expected = predict(&mut spec, &saved, o);
                let (status, y) = perform(c, &mut slot, o);
                prop_assert_eq!(status, expected, "call {} {:?}, reference {:?}, log {:?}",
                    i, o, spec, sink.messages());
                if let Some(y) = y {
                    prop_assert_eq!(y.to_bits(), spec.x.to_bits(), "call {} {:?}: y", i, o);
                }
                if matches!(o, Op::SaveState) && status == OK {
                    saved = Some(spec.clone());
                }
            }
            // The host frees its FMU state before the instance (fmi2FreeFMUstate is refused
            // in Fatal, where the state leaks: see README, "Limits").
            if !slot.is_null() {
                let r = fmi2FreeFMUstate(c, &mut slot);
                prop_assert_eq!(r, if spec.state == S::Fatal { ERROR } else { OK });
            }
            fmi2FreeInstance(c);
        }
    }
}
