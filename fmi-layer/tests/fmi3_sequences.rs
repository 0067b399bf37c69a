//! Random FMI 3.0 call sequences through the exported C symbols, for each interface
//! (Co-Simulation with and without event mode, Scheduled Execution), against a reference
//! model of the FMI 3.0 state machine and of the toy, written here independently of the
//! layer: a call in a state that does not allow it returns fmi3Error and changes nothing;
//! a refused value changes nothing; a failing step or tick moves to Error, a panicking one
//! to Fatal; fmi3Reset returns to a fresh instance; fmi3SetFMUState restores the state
//! machine with the model. Values read back must be bit-identical to the reference's.

#[macro_use]
mod fmi3_common;
#[macro_use]
mod fmu_state_calls;
use fmi3_common::*;
use std::ffi::c_int;
use std::ptr::null_mut;

use fmi_layer::fmi3::abi::{Fmi3Instance, FmuState3};
use proptest::prelude::*;

fmi_layer::export_fmi3!(fmi3_common::Clocked);
fmi3_helpers!(Clocked);

type M = Clocked;

const X_FAIL: f64 = 2e6;
const X_PANIC: f64 = 666.0;
const PERIOD: f64 = 0.25;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum S {
    Instantiated,
    Init,
    Event,
    Step,
    ClockActivation,
    Terminated,
    Error,
    Fatal,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Cs,
    CsEvents,
    Se,
}

#[derive(Debug, Clone, PartialEq)]
struct Spec {
    kind: Kind,
    state: S,
    t: f64,
    t0: f64,
    x: f64,
    p: [f64; 3],
    y: f64,
    count: i32,
    next_tick: u64,
    active: bool,
    ticked: bool,
}

impl Spec {
    fn fresh(kind: Kind) -> Spec {
        Spec {
            kind,
            state: S::Instantiated,
            t: 0.0,
            t0: 0.0,
            x: 0.0,
            p: [1.0, 2.0, 3.0],
            y: 0.0,
            count: 0,
            next_tick: 0,
            active: false,
            ticked: false,
        }
    }

    /// One tick of the toy at `time`: its status and effect.
    fn tick(&mut self, time: f64) -> c_int {
        if self.x == X_PANIC {
            self.state = S::Fatal;
            return FATAL;
        }
        let due = self.t0 + self.next_tick as f64 * PERIOD;
        if (time - due).abs() > 1e-9 || self.x > 1e6 {
            self.state = S::Error;
            return ERROR;
        }
        self.count += 1;
        self.y += 0.5;
        self.next_tick += 1;
        self.t = time;
        OK
    }
}

#[derive(Debug, Clone)]
enum Op {
    EnterInit(f64),
    ExitInit,
    EnterEventMode,
    EnterStepMode,
    SetX(f64),
    SetP(f64, f64),
    DoStep(f64),
    SetClock(bool),
    UpdateDiscreteStates,
    /// Activate the clock at its `k`-th tick from the next one (k = 0: the right one).
    Activate(u64),
    Get,
    Terminate,
    Reset,
    SaveState,
    RestoreState,
    SerializeRoundTrip,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        1 => prop_oneof![Just(0.0), Just(1.5)].prop_map(Op::EnterInit),
        1 => Just(Op::ExitInit),
        1 => Just(Op::EnterEventMode),
        1 => Just(Op::EnterStepMode),
        2 => prop_oneof![
            6 => -2.0..2.0f64,
            1 => Just(X_FAIL),
            1 => Just(X_PANIC),
            1 => Just(f64::NAN),
        ]
        .prop_map(Op::SetX),
        1 => (prop_oneof![4 => 0.5..3.0f64, 1 => Just(-1.0), 1 => Just(f64::INFINITY)], 0.5..3.0f64)
            .prop_map(|(a, b)| Op::SetP(a, b)),
        3 => prop_oneof![4 => Just(0.25), 2 => Just(0.1), 1 => Just(0.0), 1 => Just(f64::NAN)]
            .prop_map(Op::DoStep),
        1 => any::<bool>().prop_map(Op::SetClock),
        2 => Just(Op::UpdateDiscreteStates),
        3 => prop_oneof![5 => Just(0u64), 1 => Just(1u64)].prop_map(Op::Activate),
        2 => Just(Op::Get),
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
    let not_fatal = s != Fatal;
    match *op {
        Op::EnterInit(start) if s == Instantiated => {
            spec.state = Init;
            spec.t = start;
            spec.t0 = start;
            OK
        }
        Op::ExitInit if s == Init => {
            spec.state = match spec.kind {
                Kind::Cs => Step,
                Kind::CsEvents => Event,
                Kind::Se => ClockActivation,
            };
            spec.next_tick = 0;
            spec.active = false;
            spec.ticked = false;
            OK
        }
        Op::EnterEventMode if s == Step && spec.kind == Kind::CsEvents => {
            spec.state = Event;
            spec.active = false;
            spec.ticked = false;
            OK
        }
        Op::EnterStepMode if s == Event && !spec.active => {
            spec.state = Step;
            OK
        }
        Op::SetX(v) if matches!(s, Instantiated | Init | Event | Step | ClockActivation) => {
            if v.is_finite() {
                spec.x = v;
                OK
            } else {
                ERROR
            }
        }
        // p is fixed: only before the end of initialization; each element > 0, finite
        Op::SetP(a, b) if matches!(s, Instantiated | Init) => {
            if a.is_finite() && a > 0.0 && b > 0.0 {
                spec.p = [a, b, a];
                OK
            } else {
                ERROR
            }
        }
        Op::DoStep(h) if s == Step => {
            if !(h.is_finite() && h > 0.0) {
                ERROR
            } else if spec.x == X_PANIC {
                spec.state = Fatal;
                FATAL
            } else if spec.x > 1e6 {
                spec.state = Error;
                ERROR
            } else {
                let sum: f64 = spec.p.iter().sum();
                spec.y += spec.x * sum * h;
                spec.t += h;
                OK
            }
        }
        Op::SetClock(on) if s == Event => {
            if (on && spec.ticked) || (!on && spec.active) {
                ERROR
            } else {
                spec.active |= on;
                OK
            }
        }
        Op::UpdateDiscreteStates if s == Event => {
            if spec.active {
                let r = spec.tick(spec.t);
                if r != OK {
                    return r;
                }
                spec.active = false;
                spec.ticked = true;
            }
            OK
        }
        Op::Activate(k) if s == ClockActivation => {
            let time = spec.t0 + (spec.next_tick + k) as f64 * PERIOD;
            spec.tick(time)
        }
        Op::Get if not_fatal => OK,
        Op::Terminate if matches!(s, Event | Step | ClockActivation) => {
            spec.state = Terminated;
            OK
        }
        Op::Reset if not_fatal => {
            *spec = Spec::fresh(spec.kind);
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

fn v(name: &str) -> u32 {
    vr::<M>(name)
}

/// Run `op`; for a successful Get: (y, time, x, count, p bits).
unsafe fn perform(
    c: Fmi3Instance,
    slot: &mut FmuState3,
    spec_t: f64,
    spec_t0: f64,
    spec_next: u64,
    op: &Op,
) -> (c_int, Option<Vec<u64>>) {
    unsafe {
        match *op {
            Op::EnterInit(start) => (fmi3EnterInitializationMode(c, 0, 0.0, start, 0, 0.0), None),
            Op::ExitInit => (fmi3ExitInitializationMode(c), None),
            Op::EnterEventMode => (fmi3EnterEventMode(c), None),
            Op::EnterStepMode => (fmi3EnterStepMode(c), None),
            Op::SetX(x) => (
                fmi3SetFloat64(c, [v("x")].as_ptr(), 1, [x].as_ptr(), 1),
                None,
            ),
            Op::SetP(a, b) => (
                fmi3SetFloat64(c, [v("p")].as_ptr(), 1, [a, b, a].as_ptr(), 3),
                None,
            ),
            // the communication point is the reference's time (the toy checks it)
            Op::DoStep(h) => (do_step(c, spec_t, h), None),
            Op::SetClock(on) => (
                fmi3SetClock(c, [v("tick")].as_ptr(), 1, [u8::from(on)].as_ptr()),
                None,
            ),
            Op::UpdateDiscreteStates => {
                let (mut a, mut b, mut cc, mut d, mut e, mut t) = (9u8, 9u8, 9u8, 9u8, 9u8, 0.0);
                (
                    fmi3UpdateDiscreteStates(c, &mut a, &mut b, &mut cc, &mut d, &mut e, &mut t),
                    None,
                )
            }
            Op::Activate(k) => {
                let time = spec_t0 + (spec_next + k) as f64 * PERIOD;
                (fmi3ActivateModelPartition(c, v("tick"), time), None)
            }
            Op::Get => {
                let mut r = [f64::NAN; 6];
                let s = fmi3GetFloat64(
                    c,
                    [v("y"), v("time"), v("x"), v("p")].as_ptr(),
                    4,
                    r.as_mut_ptr(),
                    6,
                );
                if s != OK {
                    return (s, None);
                }
                let mut n = [0];
                assert_eq!(
                    fmi3GetInt32(c, [v("count")].as_ptr(), 1, n.as_mut_ptr(), 1),
                    OK
                );
                let mut out: Vec<u64> = r.iter().map(|x| x.to_bits()).collect();
                out.push(n[0] as u64);
                (OK, Some(out))
            }
            Op::Terminate => (fmi3Terminate(c), None),
            Op::Reset => (fmi3Reset(c), None),
            Op::SaveState => (fmi3_state_fns!().save(c, slot), None),
            Op::RestoreState => (fmi3_state_fns!().restore(c, *slot), None),
            Op::SerializeRoundTrip => (fmi3_state_fns!().round_trip(c), None),
        }
    }
}

fn kind() -> impl Strategy<Value = Kind> {
    prop_oneof![Just(Kind::Cs), Just(Kind::CsEvents), Just(Kind::Se)]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    #[test]
    fn random_call_sequences_follow_the_state_machine(
        k in kind(),
        ops in prop::collection::vec(op(), 1..60),
    ) {
        let sink = Sink::default();
        let mut spec = Spec::fresh(k);
        let mut saved: Option<Spec> = None;
        let mut slot: FmuState3 = null_mut();
        unsafe {
            let c = match k {
                Kind::Cs => new_cs(&sink, false),
                Kind::CsEvents => new_cs(&sink, true),
                Kind::Se => new_se(&sink),
            };
            for (i, o) in ops.iter().enumerate() {
                let (t, t0, next) = (spec.t, spec.t0, spec.next_tick);
                let expected = predict(&mut spec, &saved, o);
                sink.clear();
                let (status, got) = perform(c, &mut slot, t, t0, next, o);
                prop_assert_eq!(status, expected, "call {} {:?}, reference {:?}, log {:?}",
                    i, o, spec, sink.messages());
                if let Some(got) = got {
                    let mut want: Vec<u64> = [spec.y, spec.t, spec.x]
                        .iter()
                        .chain(spec.p.iter())
                        .map(|x| x.to_bits())
                        .collect();
                    want.push(spec.count as u64);
                    prop_assert_eq!(got, want, "call {} {:?}: values, reference {:?}", i, o, spec);
                }
                if matches!(o, Op::SaveState) && status == OK {
                    saved = Some(spec.clone());
                }
            }
            if !slot.is_null() {
                let r = fmi3FreeFMUState(c, &mut slot);
                prop_assert_eq!(r, if spec.state == S::Fatal { ERROR } else { OK });
            }
            fmi3FreeInstance(c);
        }
    }
}
