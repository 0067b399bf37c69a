//! The run's summary file beside the CSV log: `LOG.summary.json` for the log
//! `LOG.csv` ([`path_for`]). The CSV holds only its header and numeric rows, so any CSV
//! reader opens it; how the run stopped (the stop record: reason, period, zero writes,
//! what guards the output), the summary printed on exit, the units of the columns
//! (from the FMU's `modelDescription.xml`) and the run's settings go here, as JSON
//! (runner/README.md, "Output", documents every field).
//!
//! The file is written once, after the stop sequence and the last row, to a temporary
//! file in the log's folder that is then renamed over `LOG.summary.json`: a reader sees
//! the whole file or none. A summary left from an earlier run with the same `--log` is
//! removed when the new log is created ([`remove_stale`]), so a run killed before its
//! end (SIGKILL) leaves a log without a summary, not one with another run's.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::io::StopReport;
use crate::logging::Histogram;
use crate::runloop::{Stop, Summary};
use crate::units::Units;

/// The value of [`RunSummary::format`].
pub const FORMAT: &str = "flexjoint-run summary";
/// The value of [`RunSummary::version`]; raised when a field changes meaning or goes.
pub const VERSION: u32 = 1;

/// The summary file of the log at `log`: its extension replaced by `summary.json`
/// (`run.csv` -> `run.summary.json`; `run` -> `run.summary.json`).
pub fn path_for(log: &Path) -> PathBuf {
    log.with_extension("summary.json")
}

/// Everything about a run that is not a per-period row of the CSV.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`] for this runner.
    pub version: u32,
    /// The CSV log's file name (it is in the same folder).
    pub log: String,
    /// Data rows the CSV holds (after its header); `None` if writing it failed.
    pub rows: Option<u64>,
    /// Why writing the CSV failed, if it did.
    pub log_error: Option<String>,
    /// The CSV's columns in order, with their units.
    pub columns: Vec<Column>,
    /// The run's settings.
    pub run: RunInfo,
    /// How the run stopped and what the stop sequence did.
    pub stop: StopRecord,
    /// The loop's statistics; `None` if the loop never ran (the start sequence failed)
    /// or panicked.
    pub summary: Option<Stats>,
}

/// One CSV column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Column {
    /// The header name.
    pub name: String,
    /// Its unit (the FMU's declared unit for an FMU variable); `None` for a count or a
    /// flag, or a variable the FMU declares no unit for.
    pub unit: Option<String>,
}

/// The settings of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The controller FMU (`--fmu`), as given.
    pub fmu: String,
    /// Its FMI version (2 or 3).
    pub fmi_version: u8,
    /// The I/O backend as the runner names it (`emulated`, `hil q8_usb:0`, ...).
    pub backend: String,
    /// Loop period (s).
    pub period_s: f64,
    /// `--duration` (s); `None` = until a stop signal.
    pub duration_s: Option<f64>,
    /// `--fast`: an offline run without deadlines.
    pub fast: bool,
    /// `--reference`, as given.
    pub reference: String,
    /// `--log-every`.
    pub log_every: u64,
    /// When the run started (seconds since 1970-01-01 UTC).
    pub started_unix_s: u64,
}

/// How the run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopKind {
    /// `--duration` reached.
    Completed,
    /// A stop signal.
    Signal,
    /// A safety trip.
    Trip,
    /// The live scope's stop button (`--scope`), the same stop path as SIGINT.
    Button,
    /// The start sequence failed, or the loop panicked.
    Error,
}

/// What holds the output at 0 after the stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// A zero write succeeded (then the watchdog, if any, was stopped and the card closed).
    Zeroed,
    /// No zero write succeeded: the hardware watchdog was left armed with its 0 V
    /// expiration state and the card open (DANGER until it expires).
    WatchdogArmed,
    /// No zero write succeeded because the watchdog had already expired: the card holds
    /// the output at its 0 V expiration state.
    WatchdogExpired,
    /// No zero write succeeded and no watchdog was armed: switch the amplifier off.
    Unguarded,
}

/// How the run stopped and what the stop sequence did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopRecord {
    /// The kind of stop.
    pub kind: StopKind,
    /// `completed`, `SIGINT (signal 2)`, `SAFETY TRIP: <why>` or `error: <what>`.
    pub reason: String,
    /// The stop signal's number, for [`StopKind::Signal`].
    pub signal: Option<i32>,
    /// The period the loop stopped in: for a trip the tripping period (the CSV's last
    /// row, `stop` = 1), otherwise the first period not run; `None` if the loop never
    /// ran or panicked.
    pub period: Option<u64>,
    /// `period` times the loop period (s).
    pub t_s: Option<f64>,
    /// A zero write succeeded.
    pub output_zeroed: bool,
    /// Zero writes attempted (up to 5).
    pub zero_writes: u32,
    /// The zero writes that failed, in order.
    pub zero_write_errors: Vec<String>,
    /// What holds the output at 0.
    pub outcome: Outcome,
    /// The runner printed `DANGER`: the output was not zeroed and is not known to be
    /// at 0 V (the watchdog had not expired).
    pub danger: bool,
    /// The other failures of the stop sequence (watchdog stop, close), in order.
    pub stop_errors: Vec<String>,
    /// The process's exit code.
    pub exit_code: u8,
    /// The stop in one line: the reason and what the stop did
    /// (`completed; output zeroed (1 write(s))`).
    pub text: String,
}

/// The 50 % and 99 % quantiles and the maximum of a duration (us; quantiles to the
/// upper edge of their 1 us bin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Median (us).
    pub p50: f64,
    /// 99th percentile (us).
    pub p99: f64,
    /// Maximum (us).
    pub max: f64,
}

impl From<&Histogram> for Quantiles {
    fn from(h: &Histogram) -> Self {
        let us = |ns: i64| ns as f64 / 1000.0;
        Quantiles {
            p50: us(h.quantile_ns(0.5)),
            p99: us(h.quantile_ns(0.99)),
            max: us(h.max_ns()),
        }
    }
}

/// The deadline timing of a real-time run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wake-up latency: the start of the sensor read used minus the deadline.
    pub wake_up_latency_us: Quantiles,
    /// Duration of the sensor read of the sample used.
    pub sensor_read_us: Quantiles,
    /// `|actual period - nominal period|` between consecutive wake-ups.
    pub period_deviation_us: Quantiles,
}

/// The statistics of the loop (the summary printed on exit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Periods completed (the tripping period counts only if it completed: an overrun
    /// trip).
    pub periods: u64,
    /// RMS of `y - y_m` on the measured angle (rad); `None` without periods.
    pub rms_error_rad: Option<f64>,
    /// RMS of `q_l_true - y_m` on the true link angle (rad), when the backend knows it.
    pub rms_error_true_rad: Option<f64>,
    /// Largest `|u|` written (A).
    pub max_abs_u_a: f64,
    /// Overruns in total.
    pub overruns: u64,
    /// The longest run of consecutive overruns.
    pub longest_overrun_run: u32,
    /// Periods skipped after stalls.
    pub skipped_periods: u64,
    /// Stalls after which periods were skipped.
    pub stalls: u64,
    /// The longest skip (periods).
    pub longest_skip: u64,
    /// Rows the CSV writer fell behind on and dropped (a real-time run never waits).
    pub rows_dropped: u64,
    /// Deadline timing; `None` for a `--fast` run, which has no deadlines.
    pub timing: Option<Timing>,
    /// The loop's work per period: wake-up to the end of `fmi2DoStep`.
    pub work_us: Quantiles,
}

impl Stats {
    /// The statistics of `s`; `fast`: the run had no deadlines.
    pub fn new(s: &Summary, fast: bool) -> Self {
        Stats {
            periods: s.periods,
            rms_error_rad: Some(s.rms()).filter(|r| r.is_finite()),
            rms_error_true_rad: s.rms_true(),
            max_abs_u_a: s.max_abs_u,
            overruns: s.overruns,
            longest_overrun_run: s.max_consecutive_overruns,
            skipped_periods: s.skipped,
            stalls: s.skip_events,
            longest_skip: s.max_skip,
            rows_dropped: s.dropped_rows,
            timing: (!fast).then(|| Timing {
                wake_up_latency_us: (&s.late).into(),
                sensor_read_us: (&s.read).into(),
                period_deviation_us: (&s.period_jitter).into(),
            }),
            work_us: (&s.work).into(),
        }
    }
}

/// The columns named `names` (in [`crate::logging::columns`] order) with their units:
/// the FMU's declared unit for its inputs `y`, `u_m` and its outputs, the runner's own
/// for the rest (`t` in s, the angles `q_m` and `q_l_true` in rad, the `*_ns` timings
/// in ns; none for the counts and the `stop` flag).
pub fn columns(names: &[String], fmu: &Units) -> Vec<Column> {
    names
        .iter()
        .map(|n| {
            let unit = match n.as_str() {
                "t" => Some("s".to_string()),
                "q_m" | "q_l_true" => Some("rad".to_string()),
                "late_ns" | "read_ns" | "work_ns" => Some("ns".to_string()),
                "overruns" | "skipped" | "stop" => None,
                fmu_var => fmu.declared(fmu_var),
            };
            Column {
                name: n.clone(),
                unit,
            }
        })
        .collect()
}

impl StopRecord {
    /// The record of a run that stopped with `stop` (`Err`: the start sequence failed
    /// or the loop panicked) in period `period` (`h` s long), whose stop sequence
    /// reported `rep`, and that exits with `exit_code`.
    pub fn new(
        stop: &Result<Stop, String>,
        period: Option<u64>,
        h: f64,
        rep: &StopReport,
        exit_code: u8,
    ) -> Self {
        let (kind, reason, signal) = match stop {
            Ok(Stop::Completed) => (StopKind::Completed, "completed".to_string(), None),
            Ok(Stop::Signal(s)) => (StopKind::Signal, crate::rt::stop_description(*s), Some(*s)),
            Ok(Stop::Trip(r)) => (StopKind::Trip, format!("SAFETY TRIP: {r}"), None),
            Ok(Stop::Button) => (
                StopKind::Button,
                "stop button (scope page)".to_string(),
                None,
            ),
            Err(e) => (StopKind::Error, format!("error: {e}"), None),
        };
        let outcome = if rep.zeroed {
            Outcome::Zeroed
        } else if rep.left_to_watchdog && rep.watchdog_expired {
            Outcome::WatchdogExpired
        } else if rep.left_to_watchdog {
            Outcome::WatchdogArmed
        } else {
            Outcome::Unguarded
        };
        let zero = match outcome {
            Outcome::Zeroed => format!("output zeroed ({} write(s))", rep.zero_attempts),
            Outcome::WatchdogExpired => format!(
                "output NOT zeroed by a write ({} attempts), watchdog expired: output at its 0 V expiration state, watchdog left armed",
                rep.zero_attempts
            ),
            Outcome::WatchdogArmed => format!(
                "output NOT zeroed ({} attempts), watchdog left armed with its 0 V expiration state",
                rep.zero_attempts
            ),
            Outcome::Unguarded => format!("output NOT zeroed ({} attempts)", rep.zero_attempts),
        };
        StopRecord {
            text: format!("{reason}; {zero}").replace('\n', " "),
            kind,
            reason,
            signal,
            period,
            t_s: period.map(|k| k as f64 * h),
            output_zeroed: rep.zeroed,
            zero_writes: rep.zero_attempts,
            zero_write_errors: rep.zero_failures.iter().map(|e| e.0.clone()).collect(),
            outcome,
            danger: matches!(outcome, Outcome::WatchdogArmed | Outcome::Unguarded),
            stop_errors: rep.errors.iter().map(|e| e.0.clone()).collect(),
            exit_code,
        }
    }
}

/// Remove the summary of an earlier run beside `log` (none there is fine).
pub fn remove_stale(log: &Path) -> Result<(), String> {
    let p = path_for(log);
    match std::fs::remove_file(&p) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(format!(
            "cannot remove the previous run's summary {}: {e}",
            p.display()
        )),
    }
}

/// Write `s` to [`path_for`]`(log)` atomically (a temporary file in the same folder,
/// synced, given the log's permissions, then renamed over it); returns the path.
pub fn write(log: &Path, s: &RunSummary) -> Result<PathBuf, String> {
    let path = path_for(log);
    let fail = |e: &dyn std::fmt::Display| format!("writing the summary {}: {e}", path.display());
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| fail(&e))?;
    let mut text = serde_json::to_string_pretty(s).map_err(|e| fail(&e))?;
    text.push('\n');
    tmp.write_all(text.as_bytes())
        .and_then(|()| tmp.as_file().sync_all())
        .map_err(|e| fail(&e))?;
    // a temporary file is private (0600); the summary is as readable as its log
    if let Ok(meta) = std::fs::metadata(log) {
        std::fs::set_permissions(tmp.path(), meta.permissions()).map_err(|e| fail(&e))?;
    }
    tmp.persist(&path).map_err(|e| fail(&e.error))?;
    Ok(path)
}

/// Read a summary file (e.g. [`path_for`]`(log)`).
pub fn read(path: &Path) -> Result<RunSummary, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let s: RunSummary =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    if s.format != FORMAT {
        return Err(format!(
            "{}: format `{}`, not `{FORMAT}`",
            path.display(),
            s.format
        ));
    }
    Ok(s)
}

impl RunSummary {
    /// The units of the CSV's columns, as recorded.
    pub fn units(&self) -> Units {
        Units::from_pairs(
            self.columns
                .iter()
                .map(|c| (c.name.clone(), c.unit.clone())),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::IoError;

    fn report(zeroed: bool, left: bool, expired: bool) -> StopReport {
        StopReport {
            zeroed,
            zero_attempts: if zeroed { 2 } else { 5 },
            left_to_watchdog: left,
            watchdog_expired: expired,
            zero_failures: vec![IoError("hil_write_analog failed".into())],
            errors: Vec::new(),
        }
    }

    #[test]
    fn sidecar_path_replaces_the_extension() {
        assert_eq!(
            path_for(Path::new("flexjoint-run.csv")),
            Path::new("flexjoint-run.summary.json")
        );
        assert_eq!(
            path_for(Path::new("d/a.b.csv")),
            Path::new("d/a.b.summary.json")
        );
        assert_eq!(path_for(Path::new("log")), Path::new("log.summary.json"));
    }

    #[test]
    fn stop_records_name_the_outcome() {
        let r = StopRecord::new(
            &Ok(Stop::Completed),
            Some(100),
            1e-3,
            &report(true, false, false),
            0,
        );
        assert_eq!(r.text, "completed; output zeroed (2 write(s))");
        assert_eq!(
            (r.kind, r.outcome, r.danger),
            (StopKind::Completed, Outcome::Zeroed, false)
        );
        assert_eq!(r.t_s, Some(0.1));
        let r = StopRecord::new(
            &Ok(Stop::Signal(2)),
            Some(7),
            1e-3,
            &report(false, true, false),
            3,
        );
        assert_eq!(r.reason, "SIGINT (signal 2)");
        assert_eq!(r.signal, Some(2));
        assert_eq!((r.outcome, r.danger), (Outcome::WatchdogArmed, true));
        assert!(
            r.text
                .ends_with("watchdog left armed with its 0 V expiration state"),
            "{}",
            r.text
        );
        let r = StopRecord::new(
            &Ok(Stop::Trip("x".into())),
            Some(7),
            1e-3,
            &report(false, true, true),
            3,
        );
        assert_eq!(
            (r.kind, r.outcome, r.danger),
            (StopKind::Trip, Outcome::WatchdogExpired, false)
        );
        let r = StopRecord::new(
            &Err("starting hil: no".into()),
            None,
            1e-3,
            &report(false, false, false),
            3,
        );
        assert_eq!(
            (r.kind, r.outcome, r.danger),
            (StopKind::Error, Outcome::Unguarded, true)
        );
        assert_eq!(
            r.text,
            "error: starting hil: no; output NOT zeroed (5 attempts)"
        );
        assert_eq!(r.t_s, None);
    }

    #[test]
    fn written_atomically_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("run.csv");
        std::fs::write(&log, "t\n0\n").unwrap();
        std::fs::write(path_for(&log), "stale").unwrap();
        remove_stale(&log).unwrap();
        assert!(!path_for(&log).exists());
        remove_stale(&log).unwrap();
        let names: Vec<String> = ["t", "y", "u", "e_hat[1]", "sigma", "late_ns", "stop"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let fmu = Units::from_pairs([
            ("y", Some("rad".to_string())),
            ("u", Some("A".to_string())),
            ("e_hat", Some("V".to_string())),
            ("sigma", None),
        ]);
        let s = RunSummary {
            format: FORMAT.into(),
            version: VERSION,
            log: "run.csv".into(),
            rows: Some(1),
            log_error: None,
            columns: columns(&names, &fmu),
            run: RunInfo {
                fmu: "c.fmu".into(),
                fmi_version: 2,
                backend: "emulated".into(),
                period_s: 1e-3,
                duration_s: Some(1.0),
                fast: true,
                reference: "step:0.1".into(),
                log_every: 1,
                started_unix_s: 1,
            },
            stop: StopRecord::new(
                &Ok(Stop::Completed),
                Some(1),
                1e-3,
                &report(true, false, false),
                0,
            ),
            summary: None,
        };
        let p = write(&log, &s).unwrap();
        assert_eq!(p, path_for(&log));
        let back = read(&p).unwrap();
        assert_eq!(back, s);
        let units: Vec<Option<&str>> = back.columns.iter().map(|c| c.unit.as_deref()).collect();
        assert_eq!(
            units,
            [
                Some("s"),
                Some("rad"),
                Some("A"),
                Some("V"),
                None,
                Some("ns"),
                None
            ]
        );
        // no temporary file left behind
        let files: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(files.len(), 2, "{files:?}");
        // the summary is as readable as the log
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode(&p), mode(&log));
        }
        std::fs::write(&p, "{\"format\": \"other\"}").unwrap();
        assert!(read(&p).is_err());
    }
}
