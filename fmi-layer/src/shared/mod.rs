//! The version-neutral instance core, written once for FMI 2.0 and FMI 3.0:
//!
//! - [`abi`]: the C boundary's shared `unsafe` part: instance and FMU-state handles and
//!   their magic words, the panic guard, raw pointers to slices and strings, and the six
//!   FMU-state functions over any version's instance (the [`abi::Abi`] trait);
//! - [`instance`]: the model, its fresh copy and the logger of one instance
//!   ([`instance::Core`]): the lifecycle with rollback on a model error, the step rules
//!   (the time arguments, a model failure), debug-logging settings, strings handed out;
//! - [`values`]: the two-phase setter (every value checked, then the whole call, then all
//!   applied: a refusal changes nothing) over the elements a version's table resolves;
//! - the state-machine helpers here: what a version's state table ([`States`], [`Funcs`])
//!   provides, and the one wording of the allowed-states list.
//!
//! Each version (`fmi2`, `fmi3`) keeps only what really differs: its state machine as a
//! table, its value-reference table, its instantiation arguments, and thin `extern "C"`
//! shims. Nothing here imports a version's module.

pub(crate) mod abi;
pub(crate) mod instance;
pub(crate) mod values;

/// The states of one version's state machine, each a bit of a [`Funcs::mask`].
pub(crate) trait States: Copy + PartialEq + std::fmt::Display + 'static {
    /// Every state, in table order.
    const ALL: &'static [Self];
    /// The state's bit.
    fn bit(self) -> u16;
}

/// The functions of one version's state table.
pub(crate) trait Funcs: Copy + std::fmt::Display {
    /// The version's states.
    type State: States;
    /// The states (bits of [`States::bit`]) in which the function may be called.
    fn mask(self) -> u16;

    /// Whether the function may be called in `state`.
    #[inline]
    fn allowed_in(self, state: Self::State) -> bool {
        self.mask() & state.bit() != 0
    }
}

/// The states in which `func` is allowed, by name (`"none"` for none).
pub(crate) fn allowed_states<F: Funcs>(func: F) -> String {
    let names: Vec<String> = F::State::ALL
        .iter()
        .filter(|s| func.allowed_in(**s))
        .map(|s| s.to_string())
        .collect();
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}

/// The states (bits) in which a variable can be set, from the version's rule `refusal`
/// (`Some(why)`: not in that state).
pub(crate) fn settable_mask<S: States>(refusal: impl Fn(S) -> Option<&'static str>) -> u16 {
    S::ALL
        .iter()
        .filter(|s| refusal(**s).is_none())
        .fold(0, |m, s| m | s.bit())
}
