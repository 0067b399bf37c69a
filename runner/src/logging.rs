//! The CSV log and the live status line. The real-time thread only pushes fixed-size
//! [`Record`]s into a bounded, preallocated channel (`try_send`, never blocking); a
//! normal-priority thread polls it, formats the rows and writes the file, and draws the
//! one-line status on a terminal. If the writer falls behind the channel fills and
//! rows are dropped (counted, reported), the loop never waits for the disk.
//!
//! The file holds a header and numeric rows only (any CSV reader opens it): a period
//! that trips a safety stop is logged too (column `stop` = 1; what it did not get to
//! compute is NaN), and how the run stopped goes to the summary file beside the log
//! ([`crate::sidecar`]). A status line that cannot be written (the terminal went away)
//! is dropped, and no further one is drawn.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Most FMU outputs a record holds (`u`, `y_m`, 4 `x_hat`, up to 8 `e_hat`, `sigma`).
pub const MAX_OUT: usize = 16;

/// Rows the channel holds (16 s at 1 kHz).
pub const CHANNEL_ROWS: usize = 16_384;

/// One period of the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    /// Sample time (s since the start of the loop).
    pub t: f64,
    /// Measured link angle (rad).
    pub y: f64,
    /// Reference `u_m`.
    pub u_m: f64,
    /// The FMU outputs in [`crate::controller::ControllerFmu::output_names`] order
    /// (`u`, `y_m`, `x_hat[i]`, `e_hat[j]`, `sigma`); unused entries NaN.
    pub out: [f64; MAX_OUT],
    /// Motor angle (rad) if measured, else NaN.
    pub q_m: f64,
    /// True link angle (rad) if known (emulation), else NaN.
    pub q_l_true: f64,
    /// Latency of the sample: the start of the sensor read used minus the deadline
    /// (ns); the wake-up latency, unless a read that stalled past the next deadline
    /// was dropped and the sensors read again.
    pub late_ns: i64,
    /// Duration of that read (ns): the sample was latched between `late_ns` and
    /// `late_ns + read_ns` after `t`, always less than one period.
    pub read_ns: i64,
    /// Work of the period: wake-up to the end of `fmi2DoStep` (ns).
    pub work_ns: i64,
    /// Overruns so far.
    pub overruns: u64,
    /// Periods skipped before this one (missed deadlines after a stall; the FMU was
    /// advanced over them in one `fmi2DoStep`).
    pub skipped: u64,
    /// 1 for the period that tripped a safety stop (values it did not reach are NaN), else 0.
    pub stop: u8,
}

/// The sending side, owned by the loop.
#[derive(Debug)]
pub struct LogSink {
    tx: SyncSender<Record>,
    dropped: u64,
    blocking: bool,
}

impl LogSink {
    /// Let [`Self::push`] wait for the writer instead of dropping rows: for an offline
    /// (`--fast`) run, which has no deadline and must log every row it is asked to,
    /// and which since the loop takes well under a microsecond a period outruns the
    /// CSV writer. Never for a real-time run.
    pub fn set_blocking(&mut self, blocking: bool) {
        self.blocking = blocking;
    }

    /// Queue a row; never blocks unless [`Self::set_blocking`] (a full channel drops
    /// the row and counts it).
    pub fn push(&mut self, r: Record) {
        if self.blocking {
            if self.tx.send(r).is_err() {
                self.dropped += 1;
            }
            return;
        }
        match self.tx.try_send(r) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped += 1;
            }
        }
    }

    /// Rows dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// The writer thread.
#[derive(Debug)]
pub struct LogWriter {
    handle: JoinHandle<Result<u64, String>>,
    path: PathBuf,
}

impl LogWriter {
    /// Wait for the writer to drain the channel (drop the [`LogSink`] first: that
    /// closes it) and close the file; returns the number of rows written.
    pub fn finish(self) -> Result<u64, String> {
        self.handle
            .join()
            .map_err(|_| "the log writer thread panicked".to_string())?
    }

    /// The log file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The log's columns for the FMU outputs `out_names`
/// ([`crate::controller::ControllerFmu::output_names`]): `t,y,u,u_m,y_m`, the estimates,
/// `q_m,q_l_true,late_ns,read_ns,work_ns,overruns,skipped,stop`.
pub fn columns(out_names: &[String]) -> Vec<String> {
    let mut c: Vec<String> = ["t", "y", "u", "u_m", "y_m"].map(String::from).to_vec();
    c.extend(out_names.iter().skip(2).cloned());
    c.extend(
        [
            "q_m", "q_l_true", "late_ns", "read_ns", "work_ns", "overruns", "skipped", "stop",
        ]
        .map(String::from),
    );
    c
}

/// Create the log file (header written now, so a bad path fails before the loop) and
/// start the writer. `out_names` are the FMU outputs of [`Record::out`]; `status`
/// draws the live line on stderr.
pub fn start(
    path: &Path,
    out_names: &[String],
    status: bool,
) -> Result<(LogSink, LogWriter), String> {
    if out_names.len() > MAX_OUT {
        return Err(format!(
            "the FMU has {} outputs; the log holds {MAX_OUT}",
            out_names.len()
        ));
    }
    let file =
        File::create(path).map_err(|e| format!("cannot create the log {}: {e}", path.display()))?;
    let mut w = BufWriter::with_capacity(1 << 16, file);
    let header = columns(out_names).join(",") + "\n";
    w.write_all(header.as_bytes())
        .and_then(|_| w.flush())
        .map_err(|e| format!("cannot write the log {}: {e}", path.display()))?;
    let (tx, rx) = sync_channel::<Record>(CHANNEL_ROWS);
    let n_out = out_names.len();
    let p = path.to_path_buf();
    let handle = std::thread::Builder::new()
        .name("flexjoint-log".into())
        .spawn(move || writer_thread(rx, w, n_out, status, &p))
        .map_err(|e| format!("cannot start the log writer: {e}"))?;
    Ok((
        LogSink {
            tx,
            dropped: 0,
            blocking: false,
        },
        LogWriter {
            handle,
            path: path.to_path_buf(),
        },
    ))
}

/// Append `v` in the shortest form that reads back exactly: plain for moderate
/// magnitudes, scientific otherwise (Rust's `{}` never uses an exponent).
fn num(line: &mut String, v: f64) {
    use std::fmt::Write as _;
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-3..1e7).contains(&a) {
        let _ = write!(line, "{v}");
    } else {
        let _ = write!(line, "{v:e}");
    }
}

fn write_row(
    w: &mut impl Write,
    r: &Record,
    n_out: usize,
    line: &mut String,
) -> std::io::Result<()> {
    use std::fmt::Write as _;
    line.clear();
    // t, y, u, u_m, y_m, the estimates, q_m, q_l_true
    let head = [r.t, r.y, r.out[0], r.u_m, r.out[1]];
    let tail = [r.q_m, r.q_l_true];
    for (i, v) in head.iter().chain(&r.out[2..n_out]).chain(&tail).enumerate() {
        if i > 0 {
            line.push(',');
        }
        num(line, *v);
    }
    let _ = writeln!(
        line,
        ",{},{},{},{},{},{}",
        r.late_ns, r.read_ns, r.work_ns, r.overruns, r.skipped, r.stop
    );
    w.write_all(line.as_bytes())
}

fn writer_thread(
    rx: Receiver<Record>,
    mut w: BufWriter<File>,
    n_out: usize,
    mut status: bool,
    path: &Path,
) -> Result<u64, String> {
    let mut rows = 0u64;
    let mut line = String::with_capacity(512);
    let mut last: Option<Record> = None;
    let mut last_status = Instant::now();
    let err = |e: std::io::Error| format!("writing the log {}: {e}", path.display());
    loop {
        // Poll: the real-time side never has to wake this thread up.
        let mut disconnected = false;
        loop {
            match rx.try_recv() {
                Ok(r) => {
                    write_row(&mut w, &r, n_out, &mut line).map_err(err)?;
                    rows += 1;
                    last = Some(r);
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    disconnected = true;
                    break;
                }
            }
        }
        if status && last_status.elapsed() >= Duration::from_millis(250) {
            if let Some(r) = &last {
                let text = format!(
                    "\r\x1b[K t = {:8.3} s   e = {:+.3e} rad   u = {:+.4} A   overruns = {}",
                    r.t,
                    r.y - r.out[1],
                    r.out[0],
                    r.overruns
                );
                // the terminal went away: drop the line, draw no more
                status = crate::out::err_raw(&text);
            }
            last_status = Instant::now();
        }
        if disconnected {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if status && last.is_some() {
        crate::out::err_raw("\n");
    }
    w.flush().map_err(err)?;
    Ok(rows)
}

/// Bins of the latency histograms (1 us each; the last bin collects the rest).
pub const HIST_BINS: usize = 20_000;

/// A histogram of durations in 1 us bins with the exact maximum.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Box<[u32]>,
    n: u64,
    max_ns: i64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// Empty, allocated once (before the loop).
    pub fn new() -> Self {
        Histogram {
            bins: vec![0; HIST_BINS].into_boxed_slice(),
            n: 0,
            max_ns: 0,
        }
    }

    /// Add one duration (negative values count as 0).
    pub fn add(&mut self, ns: i64) {
        let ns = ns.max(0);
        let b = ((ns / 1000) as usize).min(HIST_BINS - 1);
        self.bins[b] += 1;
        self.n += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Samples.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// The exact maximum (ns).
    pub fn max_ns(&self) -> i64 {
        self.max_ns
    }

    /// The `q` quantile (0..=1), as the upper edge of its 1 us bin (ns), capped at the maximum.
    pub fn quantile_ns(&self, q: f64) -> i64 {
        if self.n == 0 {
            return 0;
        }
        let target = ((q * self.n as f64).ceil() as u64).clamp(1, self.n);
        let mut cum = 0u64;
        for (i, &c) in self.bins.iter().enumerate() {
            cum += u64::from(c);
            if cum >= target {
                return (((i + 1) * 1000) as i64).min(self.max_ns);
            }
        }
        self.max_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_quantiles() {
        let mut h = Histogram::new();
        for i in 0..1000 {
            h.add(i * 1000 + 500);
        }
        assert_eq!(h.count(), 1000);
        assert_eq!(h.quantile_ns(0.5), 500_000);
        assert_eq!(h.quantile_ns(0.99), 990_000);
        assert_eq!(h.max_ns(), 999_500);
        h.add(1_000_000_000);
        assert_eq!(h.max_ns(), 1_000_000_000);
    }

    #[test]
    fn log_file_has_header_and_rows() {
        let dir = std::env::temp_dir().join(format!("fjr-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("l.csv");
        let names: Vec<String> = ["u", "y_m", "x_hat[1]", "sigma"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let (mut sink, w) = start(&p, &names, false).unwrap();
        let mut out = [f64::NAN; MAX_OUT];
        out[..4].copy_from_slice(&[0.1, 0.2, 0.3, 0.4]);
        for k in 0..3 {
            sink.push(Record {
                t: k as f64,
                y: 1.0,
                u_m: 0.5,
                out,
                q_m: f64::NAN,
                q_l_true: 2.0,
                late_ns: 7,
                read_ns: 5,
                work_ns: 8,
                overruns: 0,
                skipped: 0,
                stop: u8::from(k == 2),
            });
        }
        drop(sink);
        assert_eq!(w.finish().unwrap(), 3);
        let text = std::fs::read_to_string(&p).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "t,y,u,u_m,y_m,x_hat[1],sigma,q_m,q_l_true,late_ns,read_ns,work_ns,overruns,skipped,stop"
        );
        assert_eq!(
            lines.next().unwrap(),
            "0,1,0.1,0.5,0.2,0.3,0.4,NaN,2,7,5,8,0,0,0"
        );
        assert_eq!(
            lines.next().unwrap(),
            "1,1,0.1,0.5,0.2,0.3,0.4,NaN,2,7,5,8,0,0,0"
        );
        assert_eq!(
            lines.next().unwrap(),
            "2,1,0.1,0.5,0.2,0.3,0.4,NaN,2,7,5,8,0,0,1"
        );
        assert_eq!(lines.next(), None, "header and rows only");
        std::fs::remove_dir_all(&dir).ok();
    }
}
