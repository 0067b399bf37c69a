//! The FMI 2.0 co-simulation state machine (standard section 4.2.4) and the
//! allowed-state mask of every `fmi2*` function.
//!
//! The slave is synchronous (`fmi2DoStep` never returns `fmi2Pending`), so the
//! sub-states `StepInProgress` and `StepCanceled` of `slaveInitialized` are
//! never entered, and `fmi2DoStep` reports a model failure as `fmi2Error`
//! (state [`FmiState::Error`]) rather than `fmi2Discard` (`StepFailed`).

use std::fmt;

/// State of one instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FmiState {
    /// After `fmi2Instantiate` / `fmi2Reset`.
    Instantiated,
    /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
    InitializationMode,
    /// `slaveInitialized`/`stepComplete`: ready for `fmi2DoStep`.
    StepComplete,
    /// A function returned `fmi2Error` after which the instance cannot go on
    /// (a failed `fmi2DoStep`). Only getters (for diagnosis), FMU-state
    /// functions, `fmi2Reset` and `fmi2FreeInstance` are allowed.
    Error,
    /// After `fmi2Terminate`.
    Terminated,
    /// A panic was caught inside the FMU: nothing but `fmi2FreeInstance` is allowed.
    Fatal,
}

impl FmiState {
    /// Every state, in table order.
    pub const ALL: [FmiState; 6] = [
        FmiState::Instantiated,
        FmiState::InitializationMode,
        FmiState::StepComplete,
        FmiState::Error,
        FmiState::Terminated,
        FmiState::Fatal,
    ];

    /// The bit of this state in a [`Func::mask`].
    pub const fn bit(self) -> u8 {
        match self {
            FmiState::Instantiated => 1,
            FmiState::InitializationMode => 2,
            FmiState::StepComplete => 4,
            FmiState::Error => 8,
            FmiState::Terminated => 16,
            FmiState::Fatal => 32,
        }
    }

    /// Name used in log messages.
    pub const fn name(self) -> &'static str {
        match self {
            FmiState::Instantiated => "Instantiated",
            FmiState::InitializationMode => "InitializationMode",
            FmiState::StepComplete => "StepComplete",
            FmiState::Error => "Error",
            FmiState::Terminated => "Terminated",
            FmiState::Fatal => "Fatal",
        }
    }

    /// Code used in the serialized FMU state.
    pub(crate) const fn code(self) -> u8 {
        match self {
            FmiState::Instantiated => 0,
            FmiState::InitializationMode => 1,
            FmiState::StepComplete => 2,
            FmiState::Error => 3,
            FmiState::Terminated => 4,
            FmiState::Fatal => 5,
        }
    }

    /// Inverse of [`FmiState::code`]; `Fatal` is never a restorable state.
    pub(crate) const fn from_code(code: u8) -> Option<FmiState> {
        match code {
            0 => Some(FmiState::Instantiated),
            1 => Some(FmiState::InitializationMode),
            2 => Some(FmiState::StepComplete),
            3 => Some(FmiState::Error),
            4 => Some(FmiState::Terminated),
            _ => None,
        }
    }
}

impl crate::envelope::StateCode for FmiState {
    fn code(self) -> u8 {
        FmiState::code(self)
    }
    fn from_code(code: u8) -> Option<Self> {
        FmiState::from_code(code)
    }
}

impl fmt::Display for FmiState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

const I: u8 = FmiState::Instantiated.bit();
const N: u8 = FmiState::InitializationMode.bit();
const C: u8 = FmiState::StepComplete.bit();
const E: u8 = FmiState::Error.bit();
const T: u8 = FmiState::Terminated.bit();

/// Every instance function of the FMI 2.0 co-simulation API
/// (`fmi2GetTypesPlatform`, `fmi2GetVersion` and `fmi2Instantiate` have no instance).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Func {
    /// `fmi2SetDebugLogging`.
    SetDebugLogging,
    /// `fmi2FreeInstance`.
    FreeInstance,
    /// `fmi2SetupExperiment`.
    SetupExperiment,
    /// `fmi2EnterInitializationMode`.
    EnterInitializationMode,
    /// `fmi2ExitInitializationMode`.
    ExitInitializationMode,
    /// `fmi2Terminate`.
    Terminate,
    /// `fmi2Reset`.
    Reset,
    /// `fmi2GetReal`.
    GetReal,
    /// `fmi2GetInteger`.
    GetInteger,
    /// `fmi2GetBoolean`.
    GetBoolean,
    /// `fmi2GetString`.
    GetString,
    /// `fmi2SetReal`.
    SetReal,
    /// `fmi2SetInteger`.
    SetInteger,
    /// `fmi2SetBoolean`.
    SetBoolean,
    /// `fmi2SetString`.
    SetString,
    /// `fmi2GetFMUstate`.
    GetFMUstate,
    /// `fmi2SetFMUstate`.
    SetFMUstate,
    /// `fmi2FreeFMUstate`.
    FreeFMUstate,
    /// `fmi2SerializedFMUstateSize`.
    SerializedFMUstateSize,
    /// `fmi2SerializeFMUstate`.
    SerializeFMUstate,
    /// `fmi2DeSerializeFMUstate`.
    DeSerializeFMUstate,
    /// `fmi2GetDirectionalDerivative`.
    GetDirectionalDerivative,
    /// `fmi2SetRealInputDerivatives`.
    SetRealInputDerivatives,
    /// `fmi2GetRealOutputDerivatives`.
    GetRealOutputDerivatives,
    /// `fmi2DoStep`.
    DoStep,
    /// `fmi2CancelStep`.
    CancelStep,
    /// `fmi2GetStatus`.
    GetStatus,
    /// `fmi2GetRealStatus`.
    GetRealStatus,
    /// `fmi2GetIntegerStatus`.
    GetIntegerStatus,
    /// `fmi2GetBooleanStatus`.
    GetBooleanStatus,
    /// `fmi2GetStringStatus`.
    GetStringStatus,
}

impl Func {
    /// Every instance function.
    pub const ALL: [Func; 31] = [
        Func::SetDebugLogging,
        Func::FreeInstance,
        Func::SetupExperiment,
        Func::EnterInitializationMode,
        Func::ExitInitializationMode,
        Func::Terminate,
        Func::Reset,
        Func::GetReal,
        Func::GetInteger,
        Func::GetBoolean,
        Func::GetString,
        Func::SetReal,
        Func::SetInteger,
        Func::SetBoolean,
        Func::SetString,
        Func::GetFMUstate,
        Func::SetFMUstate,
        Func::FreeFMUstate,
        Func::SerializedFMUstateSize,
        Func::SerializeFMUstate,
        Func::DeSerializeFMUstate,
        Func::GetDirectionalDerivative,
        Func::SetRealInputDerivatives,
        Func::GetRealOutputDerivatives,
        Func::DoStep,
        Func::CancelStep,
        Func::GetStatus,
        Func::GetRealStatus,
        Func::GetIntegerStatus,
        Func::GetBooleanStatus,
        Func::GetStringStatus,
    ];

    /// The C name, e.g. `fmi2DoStep`.
    pub const fn name(self) -> &'static str {
        match self {
            Func::SetDebugLogging => "fmi2SetDebugLogging",
            Func::FreeInstance => "fmi2FreeInstance",
            Func::SetupExperiment => "fmi2SetupExperiment",
            Func::EnterInitializationMode => "fmi2EnterInitializationMode",
            Func::ExitInitializationMode => "fmi2ExitInitializationMode",
            Func::Terminate => "fmi2Terminate",
            Func::Reset => "fmi2Reset",
            Func::GetReal => "fmi2GetReal",
            Func::GetInteger => "fmi2GetInteger",
            Func::GetBoolean => "fmi2GetBoolean",
            Func::GetString => "fmi2GetString",
            Func::SetReal => "fmi2SetReal",
            Func::SetInteger => "fmi2SetInteger",
            Func::SetBoolean => "fmi2SetBoolean",
            Func::SetString => "fmi2SetString",
            Func::GetFMUstate => "fmi2GetFMUstate",
            Func::SetFMUstate => "fmi2SetFMUstate",
            Func::FreeFMUstate => "fmi2FreeFMUstate",
            Func::SerializedFMUstateSize => "fmi2SerializedFMUstateSize",
            Func::SerializeFMUstate => "fmi2SerializeFMUstate",
            Func::DeSerializeFMUstate => "fmi2DeSerializeFMUstate",
            Func::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Func::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Func::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Func::DoStep => "fmi2DoStep",
            Func::CancelStep => "fmi2CancelStep",
            Func::GetStatus => "fmi2GetStatus",
            Func::GetRealStatus => "fmi2GetRealStatus",
            Func::GetIntegerStatus => "fmi2GetIntegerStatus",
            Func::GetBooleanStatus => "fmi2GetBooleanStatus",
            Func::GetStringStatus => "fmi2GetStringStatus",
        }
    }

    /// The set of states (bits of [`FmiState::bit`]) in which the function may be called,
    /// following the co-simulation table of the FMI 2.0 standard (section 4.2.4),
    /// restricted to the states a synchronous slave reaches.
    ///
    /// Deviation: `fmi2FreeInstance` is accepted in every state, `Fatal` included
    /// (it returns `void`, so it could not report a refusal, and leaking the
    /// instance helps nobody).
    pub const fn mask(self) -> u8 {
        match self {
            Func::SetDebugLogging => I | N | C | E | T,
            Func::FreeInstance => I | N | C | E | T | FmiState::Fatal.bit(),
            Func::SetupExperiment | Func::EnterInitializationMode => I,
            Func::ExitInitializationMode => N,
            Func::Terminate => C,
            Func::Reset => I | N | C | E | T,
            Func::GetReal | Func::GetInteger | Func::GetBoolean | Func::GetString => N | C | E | T,
            Func::SetReal | Func::SetInteger | Func::SetBoolean | Func::SetString => I | N | C,
            Func::GetFMUstate
            | Func::SetFMUstate
            | Func::FreeFMUstate
            | Func::SerializedFMUstateSize
            | Func::SerializeFMUstate
            | Func::DeSerializeFMUstate => I | N | C | E | T,
            Func::GetDirectionalDerivative => N | C | E | T,
            Func::SetRealInputDerivatives => I | N | C,
            Func::GetRealOutputDerivatives => C | E | T,
            Func::DoStep => C,
            // Allowed only in StepInProgress, which a synchronous slave never enters.
            Func::CancelStep => 0,
            Func::GetStatus
            | Func::GetRealStatus
            | Func::GetIntegerStatus
            | Func::GetBooleanStatus
            | Func::GetStringStatus => C | T,
        }
    }

    /// Whether the function may be called in `state`.
    #[inline]
    pub const fn allowed_in(self, state: FmiState) -> bool {
        self.mask() & state.bit() != 0
    }

    /// Human-readable list of the states in which the function is allowed.
    pub fn allowed_states(self) -> String {
        if self == Func::CancelStep {
            return "StepInProgress only (never reached: fmi2DoStep is synchronous)".to_string();
        }
        crate::shared::allowed_states(self)
    }
}

impl crate::shared::States for FmiState {
    const ALL: &'static [Self] = &FmiState::ALL;
    #[inline]
    fn bit(self) -> u16 {
        u16::from(FmiState::bit(self))
    }
}

impl crate::shared::Funcs for Func {
    type State = FmiState;
    #[inline]
    fn mask(self) -> u16 {
        u16::from(Func::mask(self))
    }
}

impl fmt::Display for Func {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// `fmi2Status`: the result code of every FMI function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(i32)]
pub enum Status {
    /// `fmi2OK` (0).
    Ok = 0,
    /// `fmi2Warning` (1).
    Warning = 1,
    /// `fmi2Discard` (2).
    Discard = 2,
    /// `fmi2Error` (3).
    Error = 3,
    /// `fmi2Fatal` (4).
    Fatal = 4,
    /// `fmi2Pending` (5); never returned by this synchronous layer.
    Pending = 5,
}

impl Status {
    /// Name of the C constant, e.g. `fmi2OK`.
    pub const fn name(self) -> &'static str {
        match self {
            Status::Ok => "fmi2OK",
            Status::Warning => "fmi2Warning",
            Status::Discard => "fmi2Discard",
            Status::Error => "fmi2Error",
            Status::Fatal => "fmi2Fatal",
            Status::Pending => "fmi2Pending",
        }
    }
}
