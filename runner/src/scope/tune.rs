//! `--tune NAME=LO..HI`: which of the FMU's tunable parameters the scope page may set,
//! and within which limits. Without `--tune` nothing is tunable; a parameter the
//! modelDescription does not mark `tunable` is refused at start; the current limits
//! (`u_min`, `u_max`) never beyond `--max-current`.

use crate::controller::ControllerFmu;
use crate::import::{VarType, Variable};
use fmi::fmi2::schema::Causality;

/// Parameters that are current limits (A): their `--tune` range must lie within
/// `[-max_current, max_current]`.
pub const CURRENT_LIMITS: [&str; 2] = ["u_min", "u_max"];

/// Most `--tune` options.
pub const MAX_TUNABLES: usize = 16;

/// One parameter the page may set.
#[derive(Debug, Clone, PartialEq)]
pub struct Tunable {
    /// The FMU variable.
    pub name: String,
    /// Its value reference.
    pub vr: u32,
    /// The lowest value the page may set.
    pub lo: f64,
    /// The highest value the page may set.
    pub hi: f64,
    /// The value in force (read from the FMU at start, then each applied change).
    pub value: f64,
}

/// Why a requested value is refused before it reaches the loop.
#[derive(Debug, Clone, PartialEq)]
pub enum TuneRefusal {
    /// Not one of the `--tune` parameters.
    NotTunable,
    /// NaN or infinite.
    NotFinite,
    /// Outside `[lo, hi]`.
    OutOfRange {
        /// The limit's low end.
        lo: f64,
        /// The limit's high end.
        hi: f64,
    },
}

impl std::fmt::Display for TuneRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TuneRefusal::NotTunable => f.write_str("not a tunable parameter of this run (--tune)"),
            TuneRefusal::NotFinite => f.write_str("the value must be a finite number"),
            TuneRefusal::OutOfRange { lo, hi } => {
                write!(f, "outside the limits {lo}..{hi} given with --tune")
            }
        }
    }
}

/// Parse one `NAME=LO..HI`.
fn parse_one(spec: &str) -> Result<(String, f64, f64), String> {
    let bad = || format!("--tune `{spec}`: expected NAME=LO..HI, e.g. k=1..50");
    let (name, range) = spec.split_once('=').ok_or_else(bad)?;
    let (lo, hi) = range.split_once("..").ok_or_else(bad)?;
    let num = |s: &str| -> Result<f64, String> {
        let v: f64 = s.trim().parse().map_err(|_| bad())?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("--tune `{spec}`: the limits must be finite"))
        }
    };
    let (lo, hi) = (num(lo)?, num(hi)?);
    if lo > hi {
        return Err(format!("--tune `{spec}`: LO {lo} is above HI {hi}"));
    }
    Ok((name.trim().to_string(), lo, hi))
}

/// The tunables of `specs` (`--tune` options) against the FMU's variables: each must be
/// a scalar Real parameter marked `tunable`, named once; current limits within
/// `max_current`. The value in force is read from the FMU.
pub fn tunables(
    specs: &[String],
    fmu: &mut ControllerFmu,
    max_current: f64,
) -> Result<Vec<Tunable>, String> {
    if specs.len() > MAX_TUNABLES {
        return Err(format!("at most {MAX_TUNABLES} --tune options"));
    }
    let mut out: Vec<Tunable> = Vec::new();
    for spec in specs {
        let (name, lo, hi) = parse_one(spec)?;
        let vr = check_var(&name, fmu.variables())?.vr;
        if out.iter().any(|t| t.name == name) {
            return Err(format!("--tune {name}: given twice"));
        }
        if CURRENT_LIMITS.contains(&name.as_str()) && lo.abs().max(hi.abs()) > max_current {
            return Err(format!(
                "--tune {spec}: {name} is a current limit, and its range reaches beyond --max-current {max_current} A"
            ));
        }
        let value = fmu.get_real_by_name(&name)?;
        out.push(Tunable {
            name,
            vr,
            lo,
            hi,
            value,
        });
    }
    Ok(out)
}

/// The variable `name` if it can be tuned.
fn check_var<'a>(name: &str, vars: &'a [Variable]) -> Result<&'a Variable, String> {
    let listed = || {
        let t: Vec<&str> = vars
            .iter()
            .filter(|v| {
                v.tunable
                    && v.ty == VarType::Real
                    && v.len == Some(1)
                    && v.causality == Causality::Parameter
            })
            .map(|v| v.name.as_str())
            .collect();
        t.join(", ")
    };
    let v = vars.iter().find(|v| v.name == name).ok_or_else(|| {
        format!(
            "--tune {name}: the FMU has no variable `{name}`; its tunable parameters are: {}",
            listed()
        )
    })?;
    if !(v.tunable && v.causality == Causality::Parameter) {
        return Err(format!(
            "--tune {name}: `{name}` is not a tunable parameter (its modelDescription does not say variability=\"tunable\"); the FMU's tunable parameters are: {}",
            listed()
        ));
    }
    if !(v.ty == VarType::Real && v.len == Some(1)) {
        return Err(format!(
            "--tune {name}: only scalar Real parameters can be tuned"
        ));
    }
    Ok(v)
}

/// Check a requested value for tunable `name` (before it is queued): its index.
pub fn check_request(tunables: &[Tunable], name: &str, value: f64) -> Result<usize, TuneRefusal> {
    let i = tunables
        .iter()
        .position(|t| t.name == name)
        .ok_or(TuneRefusal::NotTunable)?;
    let t = &tunables[i];
    if !value.is_finite() {
        return Err(TuneRefusal::NotFinite);
    }
    if !(t.lo..=t.hi).contains(&value) {
        return Err(TuneRefusal::OutOfRange { lo: t.lo, hi: t.hi });
    }
    Ok(i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_syntax() {
        assert_eq!(parse_one("k=1..50"), Ok(("k".into(), 1.0, 50.0)));
        assert_eq!(
            parse_one(" u_max = 0 .. 0.94"),
            Ok(("u_max".into(), 0.0, 0.94))
        );
        assert_eq!(
            parse_one("u_min=-0.9..-0.1"),
            Ok(("u_min".into(), -0.9, -0.1))
        );
        for bad in [
            "k", "k=1", "k=1..", "k=a..2", "k=2..1", "k=1..inf", "k=NaN..1",
        ] {
            assert!(parse_one(bad).is_err(), "{bad}");
        }
    }

    fn var(name: &str, causality: Causality, tunable: bool) -> Variable {
        Variable {
            name: name.into(),
            vr: 1,
            causality,
            ty: VarType::Real,
            len: Some(1),
            tunable,
        }
    }

    #[test]
    fn only_tunable_scalar_parameters() {
        let vars = [
            var("k", Causality::Parameter, true),
            var("observer_bandwidth", Causality::Parameter, false),
            var("y", Causality::Input, false),
        ];
        assert!(check_var("k", &vars).is_ok());
        let e = check_var("observer_bandwidth", &vars).unwrap_err();
        assert!(
            e.contains("not a tunable parameter") && e.contains(": k"),
            "{e}"
        );
        assert!(check_var("y", &vars).is_err());
        assert!(
            check_var("nope", &vars)
                .unwrap_err()
                .contains("no variable")
        );
    }

    #[test]
    fn requests_are_checked_against_the_limits() {
        let t = [Tunable {
            name: "k".into(),
            vr: 61,
            lo: 1.0,
            hi: 50.0,
            value: 10.0,
        }];
        assert_eq!(check_request(&t, "k", 20.0), Ok(0));
        assert_eq!(check_request(&t, "k", 1.0), Ok(0));
        assert_eq!(check_request(&t, "k", 50.0), Ok(0));
        assert_eq!(
            check_request(&t, "k", 50.5),
            Err(TuneRefusal::OutOfRange { lo: 1.0, hi: 50.0 })
        );
        assert_eq!(
            check_request(&t, "k", f64::NAN),
            Err(TuneRefusal::NotFinite)
        );
        assert_eq!(
            check_request(&t, "u_max", 0.5),
            Err(TuneRefusal::NotTunable)
        );
    }
}
