//! The design of each parameter set, computed once per process: the gains are a
//! deterministic function of the parameters (bit for bit on one machine), so an FMU that
//! designs the same parameters again (`fmi2ExitInitializationMode` after `fmi2Reset`,
//! `fmi2DeSerializeFMUstate` of a state with the instance's parameters, a tunable `k`
//! checked again, several instances of one configuration, a fuzzer restoring the same
//! configuration) reuses the result instead of repeating the pole placement, Riccati and
//! Lyapunov solutions and the closed-loop check.
//!
//! The key is the parameters' own serialization ([`Params::serialize`], every `f64` by
//! its bits: `-0.0` and `0.0` are different keys); a refusal is kept too, with its
//! message. The [`CAPACITY`] most recently used parameter sets are kept.

use std::sync::Arc;

use super::Params;
use super::recent::Recent;
use crate::design::{self, Design};

/// How many parameter sets are kept: enough for a host that goes back and forth between
/// a few dozen parameter sets (a tuning session, a fuzzer mutating its corpus) to design
/// each once.
pub const CAPACITY: usize = 64;

static CACHE: Recent<Result<Arc<Design>, String>> = Recent::new(CAPACITY);

/// The design of `params` (whose specification is `spec`), or the design's refusal
/// (`DesignError`'s message): computed on the first call for these parameters, then
/// taken from the cache.
pub fn design_of(params: &Params, spec: &design::DesignSpec) -> Result<Arc<Design>, String> {
    cached(params, || design::design(spec))
}

/// The design of `params` (whose specification `spec` differs from `base`'s own at most in
/// the tunables `k`, `u_min`, `u_max`): `base.retuned(spec)`, which is what
/// [`design::design`] returns for `spec` bit for bit (or the same refusal), so it is kept
/// in the same cache under the same key (a `k` tuned back and forth is checked once per
/// value).
pub fn retuned_of(
    base: &Design,
    params: &Params,
    spec: &design::DesignSpec,
) -> Result<Arc<Design>, String> {
    cached(params, || base.retuned(spec))
}

/// The entry of `params` (keyed by their serialization), computed by `design` on a miss.
fn cached(
    params: &Params,
    design: impl FnOnce() -> Result<Design, design::DesignError>,
) -> Result<Arc<Design>, String> {
    let mut key = Vec::new();
    params.serialize(&mut key);
    CACHE.get_or_compute(key, || design().map(Arc::new).map_err(|e| e.to_string()))
}
