//! `flexjoint-run scope LOG.csv`: a recorded run in the same page. The log is read
//! once; the page asks for the columns it draws (`GET /api/range?t0=&t1=&n=`) and gets
//! the min and max of every signal per column, so that the whole run is zoomable
//! without losing a peak, however long it is.

use std::path::Path;

use serde_json::{Value, json};

/// The signals of a replay, as the page names them (the live stream's names).
pub const SIGNALS: [&str; 10] = [
    "y", "y_m", "u_m", "u", "est", "e_hat", "sigma", "late_us", "work_us", "skipped",
];

/// A recorded run.
#[derive(Debug)]
pub struct Replay {
    t: Vec<f64>,
    /// One column per [`SIGNALS`] entry (NaN where the log has none).
    cols: Vec<Vec<f64>>,
    outputs: Vec<String>,
    stop: Option<String>,
    events: Vec<Value>,
    rms: f64,
    overruns: u64,
}

fn column(names: &[String], n: &str) -> Option<usize> {
    names.iter().position(|c| c == n)
}

impl Replay {
    /// Read the CSV log at `path` (and its tuning log `LOG.tune.csv`, if there is one).
    pub fn load(path: &Path) -> Result<Replay, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| format!("{} is empty", path.display()))?
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let need = |n: &str| {
            column(&header, n).ok_or_else(|| {
                format!(
                    "{}: no `{n}` column (is this a flexjoint-run log?)",
                    path.display()
                )
            })
        };
        let (it, iy, iu, ium, iym) = (
            need("t")?,
            need("y")?,
            need("u")?,
            need("u_m")?,
            need("y_m")?,
        );
        let opt = |n: &str| column(&header, n);
        let (ix, ie, isg) = (opt("x_hat[1]"), opt("e_hat[1]"), opt("sigma"));
        let (ilate, iwork, iover, iskip) = (
            opt("late_ns"),
            opt("work_ns"),
            opt("overruns"),
            opt("skipped"),
        );
        let mut t = Vec::new();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); SIGNALS.len()];
        // how the run stopped: its summary file beside the log (crate::sidecar)
        let stop = crate::sidecar::read(&crate::sidecar::path_for(path))
            .ok()
            .map(|s| s.stop.text);
        let (mut sum_e2, mut n_e2, mut overruns) = (0.0, 0u64, 0u64);
        for (i, line) in lines.enumerate() {
            if line.trim().is_empty() || line.starts_with('#') {
                continue;
            }
            let v: Vec<f64> = line
                .split(',')
                .map(|x| x.trim().parse::<f64>().unwrap_or(f64::NAN))
                .collect();
            if v.len() != header.len() {
                return Err(format!(
                    "{} line {}: {} fields, the header has {}",
                    path.display(),
                    i + 2,
                    v.len(),
                    header.len()
                ));
            }
            let at = |j: Option<usize>| j.map_or(f64::NAN, |j| v[j]);
            let ti = v[it];
            if !ti.is_finite() || t.last().is_some_and(|&l| ti < l) {
                return Err(format!(
                    "{} line {}: time {ti} is not finite and increasing",
                    path.display(),
                    i + 2
                ));
            }
            t.push(ti);
            let row = [
                v[iy],
                v[iym],
                v[ium],
                v[iu],
                v[iy] - at(ix),
                at(ie),
                at(isg),
                at(ilate) / 1e3,
                at(iwork) / 1e3,
                at(iskip),
            ];
            for (c, x) in cols.iter_mut().zip(row) {
                c.push(x);
            }
            let e = v[iy] - v[iym];
            if e.is_finite() {
                sum_e2 += e * e;
                n_e2 += 1;
            }
            if let Some(o) = iover {
                overruns = overruns.max(v[o] as u64);
            }
        }
        let outputs = header
            .iter()
            .filter(|n| n.starts_with("x_hat[") || n.starts_with("e_hat[") || *n == "sigma")
            .cloned()
            .collect();
        let events = load_tune_log(&super::collector::tune_log_path(path));
        Ok(Replay {
            t,
            cols,
            outputs,
            stop,
            events,
            rms: if n_e2 > 0 {
                (sum_e2 / n_e2 as f64).sqrt()
            } else {
                f64::NAN
            },
            overruns,
        })
    }

    /// Rows read.
    pub fn rows(&self) -> usize {
        self.t.len()
    }

    /// The state the page reads (`GET /api/state`).
    pub fn info_json(&self) -> Value {
        let (t0, t1) = (
            self.t.first().copied().unwrap_or(0.0),
            self.t.last().copied().unwrap_or(0.0),
        );
        let period = if self.t.len() > 1 {
            (t1 - t0) / (self.t.len() - 1) as f64
        } else {
            0.0
        };
        let skipped: f64 = self.cols[9].iter().filter(|x| x.is_finite()).sum();
        json!({
            "mode": "replay",
            "period": period,
            "t_start": t0,
            "t_end": t1,
            "rows": self.t.len(),
            "outputs": self.outputs,
            "u_limits": Value::Null,
            "tunables": [],
            "events": self.events,
            "run": {
                "k": self.t.len(),
                "t": t1,
                "rms": if self.rms.is_finite() { json!(self.rms) } else { Value::Null },
                "overruns": self.overruns,
                "skipped": skipped as u64,
                "dropped": 0,
                "stopped": self.stop.clone().unwrap_or_else(|| "(no summary file beside the log)".into()),
            },
        })
    }

    /// The min and max of every signal in each of `n` equal columns of `[t0, t1]`
    /// (clamped to the run); a column without a sample is `null`.
    pub fn range_json(&self, t0: f64, t1: f64, n: usize) -> Value {
        let (first, last) = match (self.t.first(), self.t.last()) {
            (Some(&a), Some(&b)) => (a, b),
            _ => return json!({"t0": 0, "t1": 0, "n": n, "cols": {}}),
        };
        let t0 = if t0.is_finite() { t0.max(first) } else { first };
        let t1 = if t1.is_finite() { t1.min(last) } else { last };
        let t1 = if t1 > t0 { t1 } else { t0 + 1e-9 };
        let dt = (t1 - t0) / n as f64;
        let start = self.t.partition_point(|&x| x < t0);
        let end = self.t.partition_point(|&x| x <= t1);
        let mut mins = vec![vec![f64::INFINITY; n]; SIGNALS.len()];
        let mut maxs = vec![vec![f64::NEG_INFINITY; n]; SIGNALS.len()];
        for i in start..end {
            let c = (((self.t[i] - t0) / dt) as usize).min(n - 1);
            for (s, col) in self.cols.iter().enumerate() {
                let x = col[i];
                if x.is_finite() {
                    mins[s][c] = mins[s][c].min(x);
                    maxs[s][c] = maxs[s][c].max(x);
                }
            }
        }
        let nums = |v: &[f64]| -> Value {
            Value::Array(
                v.iter()
                    .map(|x| {
                        if x.is_finite() {
                            json!(*x as f32)
                        } else {
                            Value::Null
                        }
                    })
                    .collect(),
            )
        };
        let mut cols = serde_json::Map::new();
        for (s, name) in SIGNALS.iter().enumerate() {
            cols.insert(
                (*name).into(),
                json!({"min": nums(&mins[s]), "max": nums(&maxs[s])}),
            );
        }
        json!({"t0": t0, "t1": t1, "n": n, "samples": end - start, "cols": cols})
    }
}

/// The events of a tuning log (`k,t,name,value,status,request,apply_us,reason`; a log
/// written before `apply_us` has no such column), as the live page gets them; none if
/// there is no such file.
fn load_tune_log(path: &Path) -> Vec<Value> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    let mut lines = text.lines();
    let with_apply = lines
        .next()
        .is_some_and(|h| h.split(',').any(|c| c == "apply_us"));
    let n = if with_apply { 8 } else { 7 };
    lines
        .filter_map(|l| {
            // the reason, quoted, is the last field and may hold commas
            let f: Vec<&str> = l.splitn(n, ',').collect();
            if f.len() < 6 {
                return None;
            }
            let apply = with_apply.then(|| f.get(6)).flatten();
            Some(json!({
                "k": f[0].parse::<u64>().ok()?,
                "t": f[1].parse::<f64>().ok()?,
                "name": f[2],
                "value": f[3].parse::<f64>().ok()?,
                "status": f[4],
                "id": f[5].parse::<u64>().ok()?,
                "apply_us": apply.and_then(|a| a.parse::<f64>().ok()),
                "reason": f.get(n - 1).filter(|_| f.len() == n).map(|r| unquote(r)).filter(|r| !r.is_empty()),
            }))
        })
        .collect()
}

/// A CSV field as written by the collector: quotes around it, inner quotes doubled.
fn unquote(field: &str) -> String {
    let inner = field
        .strip_prefix('"')
        .and_then(|f| f.strip_suffix('"'))
        .unwrap_or(field);
    inner.replace("\"\"", "\"")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_max_per_column_keeps_the_peaks() {
        let dir = std::env::temp_dir().join(format!("fjr-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("run.csv");
        let mut s =
            String::from("t,y,u,u_m,y_m,x_hat[1],sigma,late_ns,work_ns,overruns,skipped,stop\n");
        for k in 0..1000 {
            // one spike at k = 501: a column of 100 samples must still show it
            let y = if k == 501 { 5.0 } else { 0.0 };
            s += &format!("{},{y},0.1,0,0,0,0,1000,20000,0,0,0\n", k as f64 * 1e-3);
        }
        std::fs::write(&p, s).unwrap();
        std::fs::write(
            dir.join("run.tune.csv"),
            "k,t,name,value,status,request,apply_us,reason\n250,0.25,k,20,applied,1,812.5,\n\
             300,0.3,u_min,0.5,refused,2,,\"u_min[1] = 0.5 must be below u_max[1] = 0.3 (a \"\"range\"\", set both)\"\n",
        )
        .unwrap();
        let r = Replay::load(&p).unwrap();
        assert_eq!(r.rows(), 1000);
        let v = r.range_json(f64::NEG_INFINITY, f64::INFINITY, 10);
        let ymax = &v["cols"]["y"]["max"];
        assert_eq!(ymax[5], json!(5.0), "{ymax}");
        assert_eq!(ymax[4], json!(0.0));
        assert_eq!(v["cols"]["late_us"]["min"][0], json!(1.0));
        assert_eq!(v["cols"]["e_hat"]["min"][0], Value::Null, "no e_hat column");
        let info = r.info_json();
        assert_eq!(info["mode"], "replay");
        // no LOG.summary.json beside this log: said so (a run's own is read in the
        // browser test's replay, tests/browser/scope.test.mjs)
        assert_eq!(info["run"]["stopped"], "(no summary file beside the log)");
        assert_eq!(info["events"][0]["k"], 250);
        assert_eq!(info["events"][0]["status"], "applied");
        assert_eq!(info["events"][0]["apply_us"], json!(812.5));
        assert_eq!(
            info["events"][1]["apply_us"],
            Value::Null,
            "never reached the loop"
        );
        assert_eq!(
            info["events"][1]["reason"],
            "u_min[1] = 0.5 must be below u_max[1] = 0.3 (a \"range\", set both)"
        );
        // zoomed in: only the columns around the spike
        let z = r.range_json(0.5, 0.51, 10);
        assert_eq!(z["samples"], 11);
        assert_eq!(z["cols"]["y"]["max"][1], json!(5.0));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_tune_log_from_before_apply_us_still_loads() {
        let dir = std::env::temp_dir().join(format!("fjr-replay-old-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("old.tune.csv");
        std::fs::write(
            &p,
            "k,t,name,value,status,request,reason\n7,0.007,u_min,0.4,refused,3,\"fmi2SetReal returned fmi2Error\"\n",
        )
        .unwrap();
        let ev = load_tune_log(&p);
        assert_eq!(ev.len(), 1);
        assert_eq!(ev[0]["reason"], "fmi2SetReal returned fmi2Error");
        assert_eq!(ev[0]["apply_us"], Value::Null);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn not_a_log_is_refused() {
        let dir = std::env::temp_dir().join(format!("fjr-replay-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.csv");
        std::fs::write(&p, "a,b\n1,2\n").unwrap();
        assert!(Replay::load(&p).unwrap_err().contains("no `t` column"));
        std::fs::write(&p, "t,y,u,u_m,y_m\n1,0,0,0,0\n0.5,0,0,0,0\n").unwrap();
        assert!(Replay::load(&p).unwrap_err().contains("increasing"));
        std::fs::write(&p, "t,y,u,u_m,y_m\n1,0,0\n").unwrap();
        assert!(Replay::load(&p).unwrap_err().contains("fields"));
        assert!(Replay::load(&dir.join("missing.csv")).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
