//! `flexjoint-run`: runs the `UdeSmcController` FMU (loaded from the `.fmu` file itself)
//! in a fixed-period real-time loop against the flexible joint: Quanser HIL hardware
//! ([`io::hil`], `libhil.so` loaded at run time) or an in-process emulation of the joint
//! ([`io::emulated`], the plant FMU's physics).
//!
//! - [`cli`]: the command line and the exit codes;
//! - [`import`]: the one FMU importer (FMI 2.0 and FMI 3.0 co-simulation: safe
//!   unpacking, one variable table, one instance interface, direct C calls): used by the
//!   controller, the plant of `--backend fmu`, the scope's check instance and the batch
//!   master alike;
//! - [`controller`]: the controller FMU with the value references the loop uses;
//! - [`cosim`]: `flexjoint-run cosim`, the native batch co-simulation (JSON lines);
//! - [`io`]: the one I/O trait and its backends;
//! - [`rt`]: clocks, absolute-deadline sleeping, memory locking, scheduling, signals;
//! - [`runloop`]: the loop, the safety stops and the summary;
//! - [`scope`]: the live scope and online tuning in the browser (`--scope`), and the
//!   replay of a run's log (`flexjoint-run scope LOG.csv`);
//! - [`logging`]: the CSV log (written by a non-real-time thread) and the live status line;
//! - [`sidecar`]: the run's summary file beside the log (`LOG.summary.json`: the stop
//!   record, the summary, the columns' units);
//! - [`units`]: the units an FMU's `modelDescription.xml` declares;
//! - [`reference`](mod@reference): reference signals;
//! - [`plot`]: `flexjoint-run plot`;
//! - [`check`]: `flexjoint-run check` (the wiring check);
//! - [`out`]: printing that never panics on a broken stdout/stderr.

#![warn(missing_docs)]

pub mod check;
pub mod cli;
pub mod controller;
pub mod cosim;
pub mod import;
pub mod io;
pub mod logging;
pub mod out;
pub mod plot;
pub mod reference;
pub mod rt;
pub mod runloop;
pub mod scope;
pub mod sidecar;
pub mod units;
