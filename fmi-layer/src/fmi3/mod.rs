//! The FMI 3.0 layer: Co-Simulation and Scheduled Execution for any [`Model`](crate::Model),
//! exported with [`export_fmi3!`](crate::export_fmi3).
//!
//! - [`variables`]: the FMI 3.0 variable list derived from the model's FMI 2.0-style
//!   description (arrays, `time`, clocks, value references unique across types);
//! - [`state`]: the FMI 3.0 state machine and the allowed-state mask of every function;
//! - [`abi`]: the C types and shims (all `unsafe` code of the FMI 3.0 layer) and
//!   [`export_fmi3!`](crate::export_fmi3);
//! - [`Capabilities3`]: the interface attributes `modelDescription.xml` must declare for
//!   what this layer implements.
//!
//! Module dependencies run one way: `abi` -> `instance` -> `state`, `variables`, and all
//! of them to the version-neutral core (`crate::shared`) and the crate's top level (the
//! logger reaches the host's callback through a trait the ABI implements).
//!
//! # Timing
//!
//! Co-Simulation `fmi3DoStep` calls the model's `do_step`: the same predictor-form timing
//! as the FMI 2.0 FMUs, any step size, no event mode needed. With `eventModeUsed = true`
//! (only FMUs with clocks: `hasEventMode = true`), an importer may instead tick a clock in
//! event mode (`fmi3SetClock` + `fmi3UpdateDiscreteStates`, which returns the next tick as
//! `nextEventTime`); a tick the importer does not activate is run by the next `fmi3DoStep`,
//! so both ways compute the same. `fmi3DoStep` never returns early
//! (`canReturnEarlyAfterIntermediateUpdate = false`) and never asks for event handling.
//! Scheduled Execution: `fmi3ActivateModelPartition(clock, t)` runs exactly one tick of the
//! clock at `t`, which must be the clock's next tick (`Model::activate_clock`).

//!
//! # FMU state
//!
//! `fmi3SerializeFMUState` writes the shared envelope of [`crate::envelope`] (magic,
//! format version, CRC-32 over everything) with the `instantiationToken` in its GUID
//! field and the FMI 2.0-level state there (EventMode, StepMode and ClockActivationMode
//! as `StepComplete`, Error as `Error`); its payload is, little-endian:
//!
//! | size | field |
//! |---|---|
//! | 4 | [`LAYER3_MAGIC`] `b"FMI3"` |
//! | 1 | FMI 3.0 state (0 Instantiated, 1 InitializationMode, 2 EventMode, 3 StepMode, 4 ClockActivationMode, 5 Terminated, 6 Error) |
//! | 1 | interface (0 Co-Simulation, 1 Co-Simulation with event mode, 2 Scheduled Execution) |
//! | 4 | number of clocks `n` (`u32`) |
//! | 11 n | per clock: active, ticked in this event mode, interval reported (one byte each, 0/1), the reported interval (`f64` bits; 0 when not reported) |
//! | rest | the model's [`Model::serialize`](crate::Model::serialize) |
//!
//! Decoding refuses, each with its own message: any envelope error, a missing magic, an
//! FMI 3.0 state that is not the envelope's, another interface than the receiving
//! instance's, a state that interface never reaches, another clock count, flag bytes other
//! than 0/1, an interval stored but marked unreported, clock flags outside event mode, and
//! whatever the model's `deserialize` refuses. Nothing changes on a refusal.

pub mod abi;
mod instance;
pub mod state;
pub mod variables;

pub use instance::{IntervalQualifier, LAYER3_MAGIC, STANDARD_LOG_CATEGORIES_3};

use crate::description::ModelDescription;
use crate::model::ClockSpec;

/// The interface attributes of `<CoSimulation>` and `<ScheduledExecution>` that this layer
/// implements for a model; everything not listed is `false` / absent (intermediate update,
/// early return, output derivatives, directional and adjoint derivatives, per-element
/// dependencies, `fmi3EvaluateDiscreteStates`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capabilities3 {
    /// `<CoSimulation hasEventMode>`: `true` exactly when the model has clocks (FMI 3.0
    /// section 4.4: an FMU with clocks must declare it).
    pub has_event_mode: bool,
    /// `canHandleVariableCommunicationStepSize` (from the FMI 2.0 table).
    pub can_handle_variable_communication_step_size: bool,
    /// `canGetAndSetFMUState`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUState`.
    pub can_serialize_fmu_state: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canReturnEarlyAfterIntermediateUpdate`: `false`.
    pub can_return_early_after_intermediate_update: bool,
    /// `providesIntermediateUpdate`: `false`.
    pub provides_intermediate_update: bool,
    /// `maxOutputDerivativeOrder`: 0.
    pub max_output_derivative_order: u32,
    /// `providesEvaluateDiscreteStates`: `false`.
    pub provides_evaluate_discrete_states: bool,
    /// Whether the FMU has a `<ScheduledExecution>` interface (models with clocks).
    pub scheduled_execution: bool,
    /// Whether it has `<ModelExchange>`: `false` (`fmi3InstantiateModelExchange` returns NULL).
    pub model_exchange: bool,
}

impl Capabilities3 {
    /// What the layer implements for a model with this description and these clocks.
    pub fn of(md: &ModelDescription, clocks: &[ClockSpec]) -> Self {
        let c = &md.capabilities;
        Capabilities3 {
            has_event_mode: !clocks.is_empty(),
            can_handle_variable_communication_step_size: c
                .can_handle_variable_communication_step_size,
            can_get_and_set_fmu_state: c.can_get_and_set_fmu_state,
            can_serialize_fmu_state: c.can_serialize_fmu_state,
            can_be_instantiated_only_once_per_process: c.can_be_instantiated_only_once_per_process,
            can_return_early_after_intermediate_update: false,
            provides_intermediate_update: false,
            max_output_derivative_order: 0,
            provides_evaluate_discrete_states: false,
            scheduled_execution: !clocks.is_empty(),
            model_exchange: false,
        }
    }
}
