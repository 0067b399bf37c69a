//! The two-phase setter of every FMI version: each value is checked (the layer's rule for
//! its type, the model's own check), then the whole call (the model's batch check, when a
//! value in the call asks for it), and only then are all applied, so a refused call changes
//! nothing. A version's table first resolves the call's value references into
//! [`Element`]s (unknown references, wrong types and variables not settable in the current
//! state are refused there) and says how to name a value in a refusal.

use std::fmt::Debug;

/// One value a setter call addresses, resolved by a version's table.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Element {
    /// The model's (FMI 2.0-style) value reference.
    pub vr: u32,
    /// The model's key of it ([`crate::Model::real_key`]; the value reference for the
    /// other base types), passed to the model's `_at` methods.
    pub key: u32,
    /// Whether a call that sets it needs the model's whole-call check
    /// ([`crate::Model::real_in_check_reals`]; `false` for the other base types).
    pub whole_call: bool,
}

/// How the values of one base type are checked and applied (`T` the value type, `M` the
/// model): the layer's rule (`Some(why)`: refused), the model's per-value check
/// `(model, key, vr, value)`, its whole-call check `(model, vrs, values)`, and the setter
/// `(model, key, vr, value)`.
pub(crate) struct Rules<L, C, B, A> {
    /// The layer's rule, e.g. finite reals.
    pub layer: L,
    /// The model's check of one value.
    pub model: C,
    /// The model's check of the whole call.
    pub batch: B,
    /// The model's setter.
    pub apply: A,
}

impl<L, C, B, A> Rules<L, C, B, A> {
    /// Phase one for one value: the layer's rule, then the model's check; `Err` is the
    /// refusal's message, naming the value as `what()`.
    #[inline(always)]
    pub(crate) fn check<M, T: Copy + Debug>(
        &self,
        model: &M,
        e: Element,
        v: T,
        what: impl FnOnce() -> String,
    ) -> Result<(), String>
    where
        L: Fn(T) -> Option<&'static str>,
        C: Fn(&M, u32, u32, T) -> Result<(), String>,
    {
        if let Some(why) = (self.layer)(v) {
            return Err(refused(&v, &what(), why));
        }
        if let Err(why) = (self.model)(model, e.key, e.vr, v) {
            return Err(refused(&v, &what(), &why));
        }
        Ok(())
    }

    /// Phase one for the whole call, after every value passed [`Rules::check`]: the
    /// model's batch check with the model's value references `vrs`, run only when one of
    /// `elements` asks for it, or `forced` (the caller knows one does).
    #[inline(always)]
    pub(crate) fn check_call<M, T: Copy>(
        &self,
        model: &M,
        elements: &[Element],
        vrs: &[u32],
        values: &[T],
        forced: bool,
    ) -> Result<(), String>
    where
        B: Fn(&M, &[u32], &[T]) -> Result<(), String>,
    {
        if forced || elements.iter().any(|e| e.whole_call) {
            let k = values.len().min(vrs.len());
            if let Err(e) = (self.batch)(model, &vrs[..k], &values[..k]) {
                return Err(batch_refused(&e));
            }
        }
        Ok(())
    }

    /// Phase two for one value (every value passed both checks).
    #[inline(always)]
    pub(crate) fn apply_one<M, T: Copy>(&self, model: &mut M, key: u32, vr: u32, v: T)
    where
        A: Fn(&mut M, u32, u32, T),
    {
        (self.apply)(model, key, vr, v);
    }

    /// Phase two: apply every value (all passed both checks).
    #[inline(always)]
    pub(crate) fn apply<M, T: Copy>(&self, model: &mut M, elements: &[Element], values: &[T])
    where
        A: Fn(&mut M, u32, u32, T),
    {
        for (e, &v) in elements.iter().zip(values) {
            (self.apply)(model, e.key, e.vr, v);
        }
    }

    /// Both phases over resolved `elements` / `values` (same length): [`Rules::check`] of
    /// every value, [`Rules::check_call`], then [`Rules::apply`]. `Err` is the refusal's
    /// message (naming value `k` as `what(model, k)`), and nothing was applied.
    #[inline(always)]
    pub(crate) fn set<M, T: Copy + Debug>(
        &self,
        model: &mut M,
        elements: &[Element],
        vrs: &[u32],
        values: &[T],
        what: impl Fn(&M, usize) -> String,
    ) -> Result<(), String>
    where
        L: Fn(T) -> Option<&'static str>,
        C: Fn(&M, u32, u32, T) -> Result<(), String>,
        B: Fn(&M, &[u32], &[T]) -> Result<(), String>,
        A: Fn(&mut M, u32, u32, T),
    {
        for (k, (&e, &v)) in elements.iter().zip(values).enumerate() {
            self.check(model, e, v, || what(model, k))?;
        }
        self.check_call(model, elements, vrs, values, false)?;
        self.apply(model, elements, values);
        Ok(())
    }
}

#[cold]
fn refused(v: &dyn Debug, what: &str, why: &str) -> String {
    format!("value {v:?} for {what} refused: {why}; nothing was set")
}

#[cold]
fn batch_refused(why: &str) -> String {
    format!("values refused: {why}; nothing was set")
}

/// The refusal of a variable that cannot be set in `state` (`why` from the version's rule).
#[cold]
pub(crate) fn not_settable(
    name: &str,
    vr: u32,
    why: &str,
    state: &dyn std::fmt::Display,
) -> String {
    format!("variable '{name}' (vr {vr}) {why} (state {state}); nothing was set")
}

/// The strings of an `fmi*SetString` call as UTF-8; `values` is the C argument's name.
pub(crate) fn utf8<'a>(
    strings: &[Option<&'a std::ffi::CStr>],
    values: &str,
) -> Result<Vec<&'a str>, String> {
    strings
        .iter()
        .enumerate()
        .map(|(i, v)| match v.map(|c| c.to_str()) {
            Some(Ok(s)) => Ok(s),
            Some(Err(_)) => Err(format!("{values}[{i}] is not UTF-8")),
            None => Err(format!("{values}[{i}] is NULL")),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default)]
    struct M {
        set: Vec<(u32, u32, f64)>,
    }

    const E: [Element; 2] = [
        Element {
            vr: 3,
            key: 30,
            whole_call: false,
        },
        Element {
            vr: 4,
            key: 40,
            whole_call: true,
        },
    ];

    #[test]
    fn a_refusal_at_any_phase_applies_nothing_and_names_the_value() {
        let r = Rules {
            layer: |v: f64| (!v.is_finite()).then_some("not finite"),
            model: |_: &M, _, _, v: f64| {
                if v > 10.0 {
                    Err("too large".into())
                } else {
                    Ok(())
                }
            },
            batch: |_: &M, vrs: &[u32], v: &[f64]| {
                if vrs.len() == 2 && v[0] >= v[1] {
                    Err("lo >= hi".into())
                } else {
                    Ok(())
                }
            },
            apply: |m: &mut M, key, vr, v| m.set.push((key, vr, v)),
        };
        let mut m = M::default();
        let what = |_: &M, k: usize| format!("v{k}");
        let e = r
            .set(&mut m, &E, &[3, 4], &[1.0, f64::NAN], what)
            .unwrap_err();
        assert_eq!(e, "value NaN for v1 refused: not finite; nothing was set");
        let e = r.set(&mut m, &E, &[3, 4], &[11.0, 1.0], what).unwrap_err();
        assert_eq!(e, "value 11.0 for v0 refused: too large; nothing was set");
        let e = r.set(&mut m, &E, &[3, 4], &[2.0, 1.0], what).unwrap_err();
        assert_eq!(e, "values refused: lo >= hi; nothing was set");
        assert!(m.set.is_empty());
        r.set(&mut m, &E, &[3, 4], &[1.0, 2.0], what).unwrap();
        assert_eq!(m.set, vec![(30, 3, 1.0), (40, 4, 2.0)]);
        // no element asks for the whole-call check: it is not run
        r.set(&mut m, &E[..1], &[3], &[5.0], what).unwrap();
        let two_first = [E[0], E[0]];
        r.set(&mut m, &two_first, &[3, 3], &[2.0, 1.0], what)
            .unwrap();
    }
}
