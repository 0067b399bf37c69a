//! The FMI 3.0 state machine (standard sections 2.3, 4.2 and 5.2) for Co-Simulation
//! and Scheduled Execution, and the allowed-state mask of every `fmi3*` function.
//!
//! The FMU is synchronous and has no structural parameters, so of the standard's states
//! it enters `Instantiated`, `InitializationMode`, `EventMode` (Co-Simulation with
//! `eventModeUsed = true` only), `StepMode` (Co-Simulation), `ClockActivationMode`
//! (Scheduled Execution) and `Terminated`; never `ConfigurationMode`,
//! `ReconfigurationMode`, `IntermediateUpdateMode`, `ClockUpdateMode` (no output or
//! countdown clocks) or `StepDiscarded` (a failed step is `fmi3Error`). Two layer states
//! complete it, as in the FMI 2.0 layer: [`State3::Error`] after a model failure in
//! `fmi3DoStep` / `fmi3ActivateModelPartition` / `fmi3UpdateDiscreteStates` (the
//! standard: after `fmi3Error` only `fmi3SetFMUState`, `fmi3Reset` and freeing make
//! sense), and [`State3::Fatal`] after a caught panic.

use std::fmt;

/// State of one FMI 3.0 instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State3 {
    /// After `fmi3Instantiate*` / `fmi3Reset`.
    Instantiated,
    /// Between `fmi3EnterInitializationMode` and `fmi3ExitInitializationMode`.
    InitializationMode,
    /// Co-Simulation with `eventModeUsed = true`: clocks may be set, discrete states updated.
    EventMode,
    /// Co-Simulation: ready for `fmi3DoStep`.
    StepMode,
    /// Scheduled Execution: model partitions are activated.
    ClockActivationMode,
    /// After `fmi3Terminate`.
    Terminated,
    /// A model computation failed (`fmi3Error`); only getters (diagnosis), the FMU-state
    /// functions, `fmi3Reset` and `fmi3FreeInstance` are allowed.
    Error,
    /// A panic was caught inside the FMU: nothing but `fmi3FreeInstance` is allowed.
    Fatal,
}

impl State3 {
    /// Every state, in table order.
    pub const ALL: [State3; 8] = [
        State3::Instantiated,
        State3::InitializationMode,
        State3::EventMode,
        State3::StepMode,
        State3::ClockActivationMode,
        State3::Terminated,
        State3::Error,
        State3::Fatal,
    ];

    /// The bit of this state in a [`Func3::mask`].
    pub const fn bit(self) -> u16 {
        1 << self.code()
    }

    /// Name used in log messages.
    pub const fn name(self) -> &'static str {
        match self {
            State3::Instantiated => "Instantiated",
            State3::InitializationMode => "InitializationMode",
            State3::EventMode => "EventMode",
            State3::StepMode => "StepMode",
            State3::ClockActivationMode => "ClockActivationMode",
            State3::Terminated => "Terminated",
            State3::Error => "Error",
            State3::Fatal => "Fatal",
        }
    }

    /// Code used in the serialized FMU state.
    pub(crate) const fn code(self) -> u8 {
        match self {
            State3::Instantiated => 0,
            State3::InitializationMode => 1,
            State3::EventMode => 2,
            State3::StepMode => 3,
            State3::ClockActivationMode => 4,
            State3::Terminated => 5,
            State3::Error => 6,
            State3::Fatal => 7,
        }
    }

    /// Inverse of [`State3::code`]; `Fatal` is never a restorable state.
    pub(crate) const fn from_code(code: u8) -> Option<State3> {
        match code {
            0 => Some(State3::Instantiated),
            1 => Some(State3::InitializationMode),
            2 => Some(State3::EventMode),
            3 => Some(State3::StepMode),
            4 => Some(State3::ClockActivationMode),
            5 => Some(State3::Terminated),
            6 => Some(State3::Error),
            _ => None,
        }
    }
}

impl fmt::Display for State3 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

const I: u16 = State3::Instantiated.bit();
const N: u16 = State3::InitializationMode.bit();
const E: u16 = State3::EventMode.bit();
const S: u16 = State3::StepMode.bit();
const A: u16 = State3::ClockActivationMode.bit();
const T: u16 = State3::Terminated.bit();
const X: u16 = State3::Error.bit();
const F: u16 = State3::Fatal.bit();

macro_rules! funcs {
    ($($v:ident $name:literal,)*) => {
        /// Every FMI 3.0 function that takes an instance (`fmi3GetVersion` and the three
        /// `fmi3Instantiate*` have none).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Func3 {
            $(
                #[doc = concat!("`", $name, "`.")]
                $v,
            )*
        }

        impl Func3 {
            /// Every function, in header order.
            pub const ALL: &'static [Func3] = &[$(Func3::$v,)*];

            /// The C name.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Func3::$v => $name,)*
                }
            }
        }
    };
}

funcs! {
    SetDebugLogging "fmi3SetDebugLogging",
    FreeInstance "fmi3FreeInstance",
    EnterInitializationMode "fmi3EnterInitializationMode",
    ExitInitializationMode "fmi3ExitInitializationMode",
    EnterEventMode "fmi3EnterEventMode",
    Terminate "fmi3Terminate",
    Reset "fmi3Reset",
    GetFloat32 "fmi3GetFloat32",
    GetFloat64 "fmi3GetFloat64",
    GetInt8 "fmi3GetInt8",
    GetUInt8 "fmi3GetUInt8",
    GetInt16 "fmi3GetInt16",
    GetUInt16 "fmi3GetUInt16",
    GetInt32 "fmi3GetInt32",
    GetUInt32 "fmi3GetUInt32",
    GetInt64 "fmi3GetInt64",
    GetUInt64 "fmi3GetUInt64",
    GetBoolean "fmi3GetBoolean",
    GetString "fmi3GetString",
    GetBinary "fmi3GetBinary",
    GetClock "fmi3GetClock",
    SetFloat32 "fmi3SetFloat32",
    SetFloat64 "fmi3SetFloat64",
    SetInt8 "fmi3SetInt8",
    SetUInt8 "fmi3SetUInt8",
    SetInt16 "fmi3SetInt16",
    SetUInt16 "fmi3SetUInt16",
    SetInt32 "fmi3SetInt32",
    SetUInt32 "fmi3SetUInt32",
    SetInt64 "fmi3SetInt64",
    SetUInt64 "fmi3SetUInt64",
    SetBoolean "fmi3SetBoolean",
    SetString "fmi3SetString",
    SetBinary "fmi3SetBinary",
    SetClock "fmi3SetClock",
    GetNumberOfVariableDependencies "fmi3GetNumberOfVariableDependencies",
    GetVariableDependencies "fmi3GetVariableDependencies",
    GetFMUState "fmi3GetFMUState",
    SetFMUState "fmi3SetFMUState",
    FreeFMUState "fmi3FreeFMUState",
    SerializedFMUStateSize "fmi3SerializedFMUStateSize",
    SerializeFMUState "fmi3SerializeFMUState",
    DeserializeFMUState "fmi3DeserializeFMUState",
    GetDirectionalDerivative "fmi3GetDirectionalDerivative",
    GetAdjointDerivative "fmi3GetAdjointDerivative",
    EnterConfigurationMode "fmi3EnterConfigurationMode",
    ExitConfigurationMode "fmi3ExitConfigurationMode",
    GetIntervalDecimal "fmi3GetIntervalDecimal",
    GetIntervalFraction "fmi3GetIntervalFraction",
    GetShiftDecimal "fmi3GetShiftDecimal",
    GetShiftFraction "fmi3GetShiftFraction",
    SetIntervalDecimal "fmi3SetIntervalDecimal",
    SetIntervalFraction "fmi3SetIntervalFraction",
    SetShiftDecimal "fmi3SetShiftDecimal",
    SetShiftFraction "fmi3SetShiftFraction",
    EvaluateDiscreteStates "fmi3EvaluateDiscreteStates",
    UpdateDiscreteStates "fmi3UpdateDiscreteStates",
    EnterContinuousTimeMode "fmi3EnterContinuousTimeMode",
    CompletedIntegratorStep "fmi3CompletedIntegratorStep",
    SetTime "fmi3SetTime",
    SetContinuousStates "fmi3SetContinuousStates",
    GetContinuousStateDerivatives "fmi3GetContinuousStateDerivatives",
    GetEventIndicators "fmi3GetEventIndicators",
    GetContinuousStates "fmi3GetContinuousStates",
    GetNominalsOfContinuousStates "fmi3GetNominalsOfContinuousStates",
    GetNumberOfEventIndicators "fmi3GetNumberOfEventIndicators",
    GetNumberOfContinuousStates "fmi3GetNumberOfContinuousStates",
    EnterStepMode "fmi3EnterStepMode",
    GetOutputDerivatives "fmi3GetOutputDerivatives",
    DoStep "fmi3DoStep",
    ActivateModelPartition "fmi3ActivateModelPartition",
}

impl Func3 {
    /// Why this FMU never serves the function (`None`: it does, in the states of
    /// [`Func3::mask`]). These return `fmi3Error` in every state, with this reason logged;
    /// `modelDescription.xml` declares the matching capability flags `false`.
    pub const fn unsupported(self) -> Option<&'static str> {
        use Func3::*;
        match self {
            EnterContinuousTimeMode
            | CompletedIntegratorStep
            | SetTime
            | SetContinuousStates
            | GetContinuousStateDerivatives
            | GetEventIndicators
            | GetContinuousStates
            | GetNominalsOfContinuousStates
            | GetNumberOfEventIndicators
            | GetNumberOfContinuousStates => Some(
                "is a Model Exchange function; this FMU implements Co-Simulation and Scheduled Execution only",
            ),
            GetNumberOfVariableDependencies | GetVariableDependencies => {
                Some("is not provided (providesPerElementDependencies = false)")
            }
            GetDirectionalDerivative => {
                Some("is not provided (providesDirectionalDerivatives = false)")
            }
            GetAdjointDerivative => Some("is not provided (providesAdjointDerivatives = false)"),
            GetOutputDerivatives => {
                Some("is not provided (maxOutputDerivativeOrder = 0, no output derivatives)")
            }
            EvaluateDiscreteStates => {
                Some("is not provided (providesEvaluateDiscreteStates = false)")
            }
            EnterConfigurationMode | ExitConfigurationMode => {
                Some("cannot be used: the FMU has no structural parameters")
            }
            _ => None,
        }
    }

    /// The set of states (bits of [`State3::bit`]) in which the function may be called,
    /// after the FMI 3.0 state tables (sections 2.3, 4.2.1, 5.2.1), restricted to the
    /// states this synchronous FMU reaches; 0 for [`Func3::unsupported`] functions.
    ///
    /// Which interface may call what is checked on top of this (`fmi3DoStep` only in a
    /// Co-Simulation instance, `fmi3EnterEventMode` only with `eventModeUsed = true`, ...).
    /// Deviation, as in the FMI 2.0 layer: `fmi3FreeInstance` is accepted in every state,
    /// `Fatal` included (it returns `void`: a refusal could not be reported).
    pub const fn mask(self) -> u16 {
        use Func3::*;
        if self.unsupported().is_some() {
            return 0;
        }
        match self {
            SetDebugLogging | Reset => I | N | E | S | A | T | X,
            FreeInstance => I | N | E | S | A | T | X | F,
            EnterInitializationMode => I,
            ExitInitializationMode => N,
            EnterEventMode => S,
            Terminate => E | S | A,
            GetFloat32 | GetFloat64 | GetInt8 | GetUInt8 | GetInt16 | GetUInt16 | GetInt32
            | GetUInt32 | GetInt64 | GetUInt64 | GetBoolean | GetString | GetBinary => {
                I | N | E | S | A | T | X
            }
            SetFloat32 | SetFloat64 | SetInt8 | SetUInt8 | SetInt16 | SetUInt16 | SetInt32
            | SetUInt32 | SetInt64 | SetUInt64 | SetBoolean | SetString | SetBinary => {
                I | N | E | S | A
            }
            // input clocks in event mode (Co-Simulation); Scheduled Execution activates
            // partitions instead and has no output clocks to get
            GetClock | SetClock => E,
            GetFMUState
            | SetFMUState
            | FreeFMUState
            | SerializedFMUStateSize
            | SerializeFMUState
            | DeserializeFMUState => I | N | E | S | A | T | X,
            // a fixed periodic clock without intervalDecimal: the importer asks for the
            // interval and shift in initialization mode (section 2.2.8.2); input clocks
            // may be asked for their next interval in event mode too
            GetIntervalDecimal | GetIntervalFraction => N | E,
            GetShiftDecimal | GetShiftFraction => N,
            SetIntervalDecimal | SetIntervalFraction | SetShiftDecimal | SetShiftFraction => N,
            UpdateDiscreteStates | EnterStepMode => E,
            DoStep => S,
            ActivateModelPartition => A,
            _ => 0,
        }
    }

    /// Whether the function may be called in `state`.
    #[inline]
    pub const fn allowed_in(self, state: State3) -> bool {
        self.mask() & state.bit() != 0
    }

    /// Human-readable list of the states in which the function is allowed.
    pub fn allowed_states(self) -> String {
        crate::shared::allowed_states(self)
    }
}

impl crate::shared::States for State3 {
    const ALL: &'static [Self] = &State3::ALL;
    #[inline]
    fn bit(self) -> u16 {
        State3::bit(self)
    }
}

impl crate::shared::Funcs for Func3 {
    type State = State3;
    #[inline]
    fn mask(self) -> u16 {
        Func3::mask(self)
    }
}

impl fmt::Display for Func3 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// `fmi3Status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(i32)]
pub enum Status3 {
    /// `fmi3OK` (0).
    Ok = 0,
    /// `fmi3Warning` (1).
    Warning = 1,
    /// `fmi3Discard` (2); never returned (a failed step is `fmi3Error`).
    Discard = 2,
    /// `fmi3Error` (3).
    Error = 3,
    /// `fmi3Fatal` (4).
    Fatal = 4,
}

impl Status3 {
    /// Name of the C constant, e.g. `fmi3OK`.
    pub const fn name(self) -> &'static str {
        match self {
            Status3::Ok => "fmi3OK",
            Status3::Warning => "fmi3Warning",
            Status3::Discard => "fmi3Discard",
            Status3::Error => "fmi3Error",
            Status3::Fatal => "fmi3Fatal",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_fatal_is_not_restorable() {
        for s in State3::ALL {
            if s == State3::Fatal {
                assert_eq!(State3::from_code(s.code()), None);
            } else {
                assert_eq!(State3::from_code(s.code()), Some(s));
            }
        }
    }

    #[test]
    fn only_free_instance_in_fatal_and_unsupported_never() {
        for f in Func3::ALL {
            assert_eq!(
                f.allowed_in(State3::Fatal),
                *f == Func3::FreeInstance,
                "{f}"
            );
            if f.unsupported().is_some() {
                assert_eq!(f.mask(), 0, "{f}");
            } else {
                assert_ne!(f.mask(), 0, "{f}");
            }
        }
        assert_eq!(Func3::ALL.len(), 71);
    }
}
