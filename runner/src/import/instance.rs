//! One co-simulation instance of an FMI 2.0 or FMI 3.0 FMU, with the same calls for
//! both (named after FMI 2.0: `set_real` is `fmi3SetFloat64` for FMI 3.0,
//! `setup_experiment` keeps the times for `fmi3EnterInitializationMode`), so that the
//! loops that use it do not depend on the version.
//!
//! Every status is checked: anything but `fmi2OK` / `fmi3OK` (a warning included) is an
//! error naming the function ([`CallError`]: allocation-free, formatted only when
//! shown). FMI 3.0: the instance is made without event mode and without early return
//! (the runner steps to every communication point), so a step that reports
//! `eventHandlingNeeded` or `earlyReturn` breaks that contract and fails; so does
//! `terminateSimulation` (the FMU cannot go on), which leaves the instance usable for
//! `fmi3Terminate` ([`Instance::terminate_requested`]).
//!
//! Two ways to address values: by scalar ([`super::Var::vr`]: [`Instance::set_real`],
//! [`Instance::get_reals`], ...: an element of an FMI 3.0 array is read by reading the
//! array; setting one element is refused, it would need every other element's current
//! value) and by value reference with all the values of whole variables
//! ([`Instance::set_values`], [`Instance::get_values`]: the controller's inputs and its
//! array outputs).

use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

use super::abi2::Instance2;
use super::abi3::{Instance3, StepFlags};
use super::description::Slot;

/// A call that did not return OK: the function and the status it returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CallError {
    /// The function (`fmi2SetReal`, `fmi3DoStep`, ...).
    pub call: &'static str,
    /// The FMI version (2 or 3): the status names differ.
    version: u8,
    /// The status (`fmi2Status` / `fmi3Status`: 0 is OK in both), or `NOT_CALLED`.
    status: u32,
}

/// The [`CallError`] status of a call the importer did not make: the slices' lengths
/// did not match (no FMU status has this value).
const NOT_CALLED: u32 = u32::MAX;

impl CallError {
    /// The fixed text of a refusal, for the real-time thread (no formatting):
    /// `fmi2SetReal was not fmi2OK`.
    pub fn fixed_text(&self) -> &'static str {
        match (self.version, self.call) {
            (2, "fmi2SetReal") => "fmi2SetReal was not fmi2OK",
            (3, "fmi3SetFloat64") => "fmi3SetFloat64 was not fmi3OK",
            (2, _) => "an FMI 2.0 call was not fmi2OK",
            _ => "an FMI 3.0 call was not fmi3OK",
        }
    }
}

impl CallError {
    /// The message with the call's arguments after the function's name:
    /// `fmi2SetReal(y, u_m) returned fmi2Error` for `args` = `(y, u_m)`.
    #[cold]
    pub fn with_args(&self, args: &str) -> String {
        let v = self.version;
        let call = self.call;
        match self.status {
            1 => format!("{call}{args} returned fmi{v}Warning (not fmi{v}OK)"),
            2 => format!("{call}{args} returned fmi{v}Discard"),
            3 => format!("{call}{args} returned fmi{v}Error"),
            4 => format!("{call}{args} returned fmi{v}Fatal"),
            5 if v == 2 => format!("{call}{args} returned fmi2Pending (not fmi2OK)"),
            NOT_CALLED => format!("{call}{args}: as many values as value references (not called)"),
            s => format!("{call}{args} returned the invalid status {s}"),
        }
    }
}

impl fmt::Display for CallError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.with_args(""))
    }
}

impl From<CallError> for String {
    #[cold]
    fn from(e: CallError) -> String {
        e.to_string()
    }
}

/// `Ok` for status 0 (`fmi2OK`, `fmi3OK`), else the [`CallError`].
#[inline(always)]
pub(crate) fn check(version: u8, call: &'static str, status: u32) -> Result<(), CallError> {
    if status == 0 {
        Ok(())
    } else {
        Err(CallError {
            call,
            version,
            status,
        })
    }
}

/// The flags an `fmi3DoStep(t, h)` that returned `fmi3OK` set, checked against an instance
/// made without event mode and without early return: `Ok` only if none is set
/// (`last_successful_time` only goes into the message: it is defined for an early
/// return).
pub fn check_step_flags(
    t: f64,
    event_handling_needed: bool,
    terminate_simulation: bool,
    early_return: bool,
    last_successful_time: f64,
) -> Result<(), String> {
    if terminate_simulation {
        return Err(format!(
            "fmi3DoStep at t = {t}: the FMU requested the end of the simulation (terminateSimulation = true)"
        ));
    }
    if event_handling_needed || early_return {
        return Err(format!(
            "fmi3DoStep at t = {t}: eventHandlingNeeded = {event_handling_needed}, earlyReturn = {early_return}, lastSuccessfulTime = {last_successful_time} (the instance was made with eventModeUsed = false and earlyReturnAllowed = false)"
        ));
    }
    Ok(())
}

/// How [`Instance::get_reals`] reads a list of FMI 3.0 scalars: one `fmi3GetFloat64` of
/// the distinct value references, then each scalar picked from the values (rebuilt when
/// the list changes).
#[derive(Debug, Default)]
struct Plan {
    slots: Vec<u32>,
    vrs: Vec<u32>,
    values: Vec<f64>,
    /// For each scalar of `slots`, its position in `values`.
    pick: Vec<usize>,
}

/// The instance of one version or the other.
// One per instance, held for a whole run: boxing a variant would put its calls behind
// one more pointer.
#[allow(clippy::large_enum_variant)]
enum Abi {
    V2(Instance2),
    V3 {
        inst: Instance3,
        slots: Arc<[Slot]>,
        start: f64,
        stop: Option<f64>,
        /// One array's values ([`Instance::get_real`] of an element).
        scratch: Vec<f64>,
        plan: Plan,
        terminate_requested: bool,
    },
}

/// One co-simulation instance (freed when dropped; the [`super::Fmu`] it came from
/// must outlive it: it holds the unpacked folder).
pub struct Instance {
    abi: Abi,
}

impl fmt::Debug for Instance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Instance")
            .field("fmi_version", &self.fmi_version())
            .finish_non_exhaustive()
    }
}

impl Instance {
    pub(crate) fn v2(inst: Instance2) -> Self {
        Instance { abi: Abi::V2(inst) }
    }

    pub(crate) fn v3(inst: Instance3, slots: Arc<[Slot]>) -> Self {
        let max_len = slots.iter().map(|s| s.len).max().unwrap_or(1);
        Instance {
            abi: Abi::V3 {
                inst,
                slots,
                start: 0.0,
                stop: None,
                scratch: vec![0.0; max_len.max(1)],
                plan: Plan::default(),
                terminate_requested: false,
            },
        }
    }

    /// 2 or 3.
    pub fn fmi_version(&self) -> u8 {
        match self.abi {
            Abi::V2(_) => 2,
            Abi::V3 { .. } => 3,
        }
    }

    /// FMI 2.0: `fmi2SetupExperiment(tolerance undefined, start, stop)`; FMI 3.0: the
    /// times of the coming `fmi3EnterInitializationMode`.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<(), CallError> {
        match &mut self.abi {
            Abi::V2(i) => check(2, "fmi2SetupExperiment", i.setup_experiment(start, stop)),
            Abi::V3 {
                start: s, stop: e, ..
            } => {
                (*s, *e) = (start, stop);
                Ok(())
            }
        }
    }

    /// `fmi2EnterInitializationMode` / `fmi3EnterInitializationMode(tolerance
    /// undefined)` with the times of [`Self::setup_experiment`] (0 and none if it was
    /// not called).
    pub fn enter_initialization_mode(&mut self) -> Result<(), CallError> {
        match &mut self.abi {
            Abi::V2(i) => check(
                2,
                "fmi2EnterInitializationMode",
                i.enter_initialization_mode(),
            ),
            Abi::V3 {
                inst, start, stop, ..
            } => check(
                3,
                "fmi3EnterInitializationMode",
                inst.enter_initialization_mode(*start, *stop),
            ),
        }
    }

    /// `fmi2ExitInitializationMode` / `fmi3ExitInitializationMode` (FMI 3.0: into step
    /// mode, no event mode).
    pub fn exit_initialization_mode(&mut self) -> Result<(), CallError> {
        match &mut self.abi {
            Abi::V2(i) => check(
                2,
                "fmi2ExitInitializationMode",
                i.exit_initialization_mode(),
            ),
            Abi::V3 { inst, .. } => check(
                3,
                "fmi3ExitInitializationMode",
                inst.exit_initialization_mode(),
            ),
        }
    }

    /// `fmi2SetReal` / `fmi3SetFloat64` of whole variables by value reference, `values`
    /// holding all their elements (FMI 2.0: one per reference; a length mismatch is
    /// `fmi2Error` without a call).
    #[inline]
    pub fn set_values(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), CallError> {
        match &mut self.abi {
            Abi::V2(i) => {
                if vrs.len() != values.len() {
                    return check(2, "fmi2SetReal", NOT_CALLED);
                }
                check(2, "fmi2SetReal", i.set_real(vrs, values))
            }
            Abi::V3 { inst, .. } => check(3, "fmi3SetFloat64", inst.set_float64(vrs, values)),
        }
    }

    /// `fmi2GetReal` / `fmi3GetFloat64` of whole variables by value reference into
    /// `out`, room for all their elements (FMI 2.0: one per reference; a length
    /// mismatch is `fmi2Error` without a call).
    #[inline]
    pub fn get_values(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), CallError> {
        match &mut self.abi {
            Abi::V2(i) => {
                if vrs.len() != out.len() {
                    return check(2, "fmi2GetReal", NOT_CALLED);
                }
                check(2, "fmi2GetReal", i.get_real(vrs, out))
            }
            Abi::V3 { inst, .. } => check(3, "fmi3GetFloat64", inst.get_float64(vrs, out)),
        }
    }

    /// `fmi2SetInteger` / `fmi3SetInt32` of one scalar variable by value reference.
    pub fn set_integer_vr(&mut self, vr: u32, v: i32) -> Result<(), CallError> {
        match &mut self.abi {
            Abi::V2(i) => check(2, "fmi2SetInteger", i.set_integer(vr, v)),
            Abi::V3 { inst, .. } => check(3, "fmi3SetInt32", inst.set_int32(vr, v)),
        }
    }

    /// The value reference of the FMI 3.0 scalar `slot`, refused for an element of an
    /// array.
    fn scalar_vr(slots: &[Slot], slot: u32, call: &str) -> Result<u32, String> {
        let s = slots
            .get(slot as usize)
            .ok_or_else(|| format!("no scalar {slot} in this FMU"))?;
        if s.len != 1 {
            return Err(format!(
                "{call}({}): `{}` is an element of the FMI 3 array `{}` ({} values); setting one element of an array is not supported",
                s.name, s.name, s.base, s.len
            ));
        }
        Ok(s.vr)
    }

    /// `fmi2SetReal` / `fmi3SetFloat64` of one scalar.
    #[inline]
    pub fn set_real(&mut self, vr: u32, v: f64) -> Result<(), String> {
        match &mut self.abi {
            Abi::V2(i) => Ok(check(2, "fmi2SetReal", i.set_real(&[vr], &[v]))?),
            Abi::V3 { inst, slots, .. } => {
                let vr = Self::scalar_vr(slots, vr, "fmi3SetFloat64")?;
                Ok(check(3, "fmi3SetFloat64", inst.set_float64(&[vr], &[v]))?)
            }
        }
    }

    /// `fmi2SetReal` / `fmi3SetFloat64` of several scalars (FMI 3.0: one call each, in
    /// order); an error without a call if `vrs` and `values` differ in length.
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), String> {
        if vrs.len() != values.len() {
            let call = if self.fmi_version() == 2 {
                "fmi2SetReal"
            } else {
                "fmi3SetFloat64"
            };
            return Err(format!(
                "{call}: {} value references but {} values",
                vrs.len(),
                values.len()
            ));
        }
        match &mut self.abi {
            Abi::V2(i) => Ok(check(2, "fmi2SetReal", i.set_real(vrs, values))?),
            Abi::V3 { .. } => {
                for (&s, &v) in vrs.iter().zip(values) {
                    self.set_real(s, v)?;
                }
                Ok(())
            }
        }
    }

    /// `fmi2GetReal` / `fmi3GetFloat64` of one scalar (FMI 3.0: of the whole array, for
    /// an element).
    #[inline]
    pub fn get_real(&mut self, vr: u32) -> Result<f64, String> {
        match &mut self.abi {
            Abi::V2(i) => {
                let mut out = [0.0];
                check(2, "fmi2GetReal", i.get_real(&[vr], &mut out))?;
                Ok(out[0])
            }
            Abi::V3 {
                inst,
                slots,
                scratch,
                ..
            } => {
                let s = slots
                    .get(vr as usize)
                    .ok_or_else(|| format!("no scalar {vr} in this FMU"))?;
                let buf = &mut scratch[..s.len];
                check(3, "fmi3GetFloat64", inst.get_float64(&[s.vr], buf))?;
                Ok(buf[s.index])
            }
        }
    }

    /// `fmi2GetReal` / `fmi3GetFloat64` of several scalars into `out` (FMI 3.0: one
    /// call of their variables); an error without a call if `vrs` and `out` differ in
    /// length.
    #[inline]
    pub fn get_reals(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), String> {
        match &mut self.abi {
            Abi::V2(i) => {
                if vrs.len() != out.len() {
                    return Err("fmi2GetReal: as many values as variables".into());
                }
                Ok(check(2, "fmi2GetReal", i.get_real(vrs, out))?)
            }
            Abi::V3 {
                inst, slots, plan, ..
            } => {
                if vrs.len() != out.len() {
                    return Err("fmi3GetFloat64: as many values as variables".into());
                }
                if plan.slots != vrs {
                    *plan = Self::plan(slots, vrs)?;
                }
                check(
                    3,
                    "fmi3GetFloat64",
                    inst.get_float64(&plan.vrs, &mut plan.values),
                )?;
                for (o, &i) in out.iter_mut().zip(&plan.pick) {
                    *o = plan.values[i];
                }
                Ok(())
            }
        }
    }

    /// The read plan of the FMI 3.0 scalars `wanted`.
    fn plan(slots: &[Slot], wanted: &[u32]) -> Result<Plan, String> {
        let mut plan = Plan {
            slots: wanted.to_vec(),
            ..Plan::default()
        };
        let mut start: HashMap<u32, usize> = HashMap::new();
        for &sl in wanted {
            let s = slots
                .get(sl as usize)
                .ok_or_else(|| format!("no scalar {sl} in this FMU"))?;
            let at = match start.get(&s.vr) {
                Some(&at) => at,
                None => {
                    let at = plan.values.len();
                    start.insert(s.vr, at);
                    plan.vrs.push(s.vr);
                    plan.values.resize(at + s.len, 0.0);
                    at
                }
            };
            plan.pick.push(at + s.index);
        }
        Ok(plan)
    }

    /// `fmi2SetInteger` / `fmi3SetInt32` of one scalar.
    pub fn set_integer(&mut self, vr: u32, v: i32) -> Result<(), String> {
        match &mut self.abi {
            Abi::V2(i) => Ok(check(2, "fmi2SetInteger", i.set_integer(vr, v))?),
            Abi::V3 { inst, slots, .. } => {
                let vr = Self::scalar_vr(slots, vr, "fmi3SetInt32")?;
                Ok(check(3, "fmi3SetInt32", inst.set_int32(vr, v))?)
            }
        }
    }

    /// `fmi2SetBoolean` / `fmi3SetBoolean` of one scalar.
    pub fn set_boolean(&mut self, vr: u32, v: bool) -> Result<(), String> {
        match &mut self.abi {
            Abi::V2(i) => Ok(check(2, "fmi2SetBoolean", i.set_boolean(vr, v))?),
            Abi::V3 { inst, slots, .. } => {
                let vr = Self::scalar_vr(slots, vr, "fmi3SetBoolean")?;
                Ok(check(3, "fmi3SetBoolean", inst.set_boolean(vr, v))?)
            }
        }
    }

    /// `fmi2DoStep` / `fmi3DoStep` (`noSetFMUStatePriorToCurrentPoint = true`; FMI 3.0:
    /// any of `eventHandlingNeeded`, `terminateSimulation`, `earlyReturn` fails it,
    /// [`check_step_flags`]).
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        match &mut self.abi {
            Abi::V2(i) => Ok(check(2, "fmi2DoStep", i.do_step(t, h))?),
            Abi::V3 {
                inst,
                terminate_requested,
                ..
            } => {
                let (s, f) = inst.do_step(t, h);
                check(3, "fmi3DoStep", s)?;
                let StepFlags {
                    event_handling_needed: event,
                    terminate_simulation: terminate,
                    early_return: early,
                    last_successful_time: last,
                } = f;
                if event || terminate || early {
                    *terminate_requested = terminate && !event && !early;
                    return check_step_flags(t, event, terminate, early, last);
                }
                Ok(())
            }
        }
    }

    /// After a failed [`Self::do_step`]: the FMU only asked to end the simulation
    /// (FMI 3.0 `terminateSimulation`), its instance may still be called (to set the
    /// input to 0, to terminate). Always false for FMI 2.0.
    pub fn terminate_requested(&self) -> bool {
        match &self.abi {
            Abi::V2(_) => false,
            Abi::V3 {
                terminate_requested,
                ..
            } => *terminate_requested,
        }
    }

    /// `fmi2Terminate` / `fmi3Terminate`.
    pub fn terminate(&mut self) -> Result<(), CallError> {
        match &mut self.abi {
            Abi::V2(i) => check(2, "fmi2Terminate", i.terminate()),
            Abi::V3 { inst, .. } => check(3, "fmi3Terminate", inst.terminate()),
        }
    }

    /// `fmi2Reset` / `fmi3Reset`: back to the state right after instantiation.
    pub fn reset(&mut self) -> Result<(), CallError> {
        match &mut self.abi {
            Abi::V2(i) => check(2, "fmi2Reset", i.reset()),
            Abi::V3 {
                inst,
                terminate_requested,
                ..
            } => {
                *terminate_requested = false;
                check(3, "fmi3Reset", inst.reset())
            }
        }
    }

    /// `fmi2GetFMUstate` into `slot` (an index of this instance's states): a new state
    /// when `slot` is `None`, else the one it names is overwritten (repeated saves
    /// allocate nothing new). FMI 3.0: an error (not offered,
    /// [`super::Fmu::can_get_and_set_fmu_state`]).
    pub fn save_fmu_state(&mut self, slot: &mut Option<usize>) -> Result<(), String> {
        match &mut self.abi {
            Abi::V2(i) => Ok(check(2, "fmi2GetFMUstate", i.save_fmu_state(slot)?)?),
            Abi::V3 { .. } => Err("saving the FMU state is not offered for FMI 3.0".into()),
        }
    }

    /// `fmi2SetFMUstate` of a state [`Self::save_fmu_state`] saved; FMI 3.0: an error.
    pub fn restore_fmu_state(&mut self, slot: usize) -> Result<(), String> {
        match &mut self.abi {
            Abi::V2(i) => Ok(check(2, "fmi2SetFMUstate", i.restore_fmu_state(slot)?)?),
            Abi::V3 { .. } => Err("restoring an FMU state is not offered for FMI 3.0".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{CallError, check_step_flags};

    #[test]
    fn step_flags() {
        assert_eq!(check_step_flags(1.0, false, false, false, 1.001), Ok(()));
        let e = check_step_flags(1.0, false, true, false, 1.001).unwrap_err();
        assert!(e.contains("terminateSimulation = true"), "{e}");
        let e = check_step_flags(1.0, false, false, true, 1.0005).unwrap_err();
        assert!(
            e.contains("earlyReturn = true, lastSuccessfulTime = 1.0005"),
            "{e}"
        );
        let e = check_step_flags(1.0, true, false, false, 1.001).unwrap_err();
        assert!(e.contains("eventHandlingNeeded = true"), "{e}");
    }

    /// The messages of every status, as the `fmi` crate's wrappers gave them before
    /// (`fmi2Warning (not fmi2OK)`, `fmi2Discard`, ...), and an undefined status.
    #[test]
    fn call_error_texts() {
        let e = |version, call, status| {
            CallError {
                call,
                version,
                status,
            }
            .to_string()
        };
        assert_eq!(
            e(2, "fmi2DoStep", 1),
            "fmi2DoStep returned fmi2Warning (not fmi2OK)"
        );
        assert_eq!(e(2, "fmi2DoStep", 2), "fmi2DoStep returned fmi2Discard");
        assert_eq!(e(2, "fmi2DoStep", 3), "fmi2DoStep returned fmi2Error");
        assert_eq!(e(2, "fmi2DoStep", 4), "fmi2DoStep returned fmi2Fatal");
        assert_eq!(
            e(2, "fmi2DoStep", 5),
            "fmi2DoStep returned fmi2Pending (not fmi2OK)"
        );
        assert_eq!(
            e(3, "fmi3DoStep", 1),
            "fmi3DoStep returned fmi3Warning (not fmi3OK)"
        );
        assert_eq!(e(3, "fmi3DoStep", 3), "fmi3DoStep returned fmi3Error");
        assert_eq!(
            e(3, "fmi3DoStep", 5),
            "fmi3DoStep returned the invalid status 5"
        );
        assert_eq!(
            e(2, "fmi2GetReal", super::NOT_CALLED),
            "fmi2GetReal: as many values as value references (not called)"
        );
        assert_eq!(
            CallError {
                call: "fmi3SetFloat64",
                version: 3,
                status: 3
            }
            .fixed_text(),
            "fmi3SetFloat64 was not fmi3OK"
        );
    }
}
