//! The real-time thread allocates nothing for the live scope: the loop run with the
//! scope's hook (a page's stream open, tuning requests applied in the loop, one the FMU
//! refuses) makes exactly as many allocations on the loop's thread as the loop without
//! it, and a run three times as long makes no more (nothing per period). Counted by a
//! global allocator on the loop's thread only (the FMU's own allocations, such as the
//! design a new `k` runs, are its library's and not counted: runner/README.md).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use flexjoint::physics::{JointParams, JointState};
use flexjoint_run::controller::ControllerFmu;
use flexjoint_run::io::JointIo;
use flexjoint_run::io::emulated::{Disturbance, Emulated, EmulatedConfig};
use flexjoint_run::logging;
use flexjoint_run::runloop::{self, LoopConfig, PeriodHook, Stop};
use flexjoint_run::scope::shadow::Shadow;
use flexjoint_run::scope::{self, LiveOptions, tune};

/// The `log` backend of the runner's binary as far as the check instance needs it: the
/// FMU's messages captured on the thread that asks for them.
struct Capture;

impl log::Log for Capture {
    fn enabled(&self, _: &log::Metadata) -> bool {
        true
    }
    fn log(&self, r: &log::Record) {
        flexjoint_run::import::capture_message(r.args());
    }
    fn flush(&self) {}
}

static CAPTURE: Capture = Capture;

fn configured() -> Result<ControllerFmu, String> {
    let mut fmu = ControllerFmu::open(&common::controller_fmu())?;
    fmu.set_parameter("sample_period", "1e-3")?;
    fmu.initialize(0.0)?;
    Ok(fmu)
}

fn post(addr: std::net::SocketAddr, token: &str, body: &str) -> String {
    http(
        addr,
        &format!(
            "POST /api/tune?token={token} HTTP/1.1\r\nHost: {addr}\r\nOrigin: http://{addr}\r\nConnection: close\r\nContent-Length: {}\r\n\r\n{body}",
            body.len()
        ),
    )
}

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    let _ = ARMED.try_with(|a| {
        if a.get() {
            COUNT.with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(p, l, n) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Allocations on this thread during `f`.
fn count<R>(f: impl FnOnce() -> R) -> (u64, R) {
    COUNT.with(|c| c.set(0));
    ARMED.with(|a| a.set(true));
    let r = f();
    ARMED.with(|a| a.set(false));
    (COUNT.with(|c| c.get()), r)
}

fn http(addr: std::net::SocketAddr, req: &str) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    s.write_all(req.as_bytes()).unwrap();
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    out
}

/// One real-time run of `periods` (1 kHz, emulated joint); with the scope, a page's
/// stream is open, and before the loop starts a `u_max` change and a `k` change are
/// queued (the loop applies them at periods 0 and 1) and a `u_min` above `u_max` is
/// refused by the check instance. Returns the loop's allocations and the tuning log.
fn run(periods: u64, with_scope: bool, dir: &std::path::Path) -> (u64, String) {
    let mut fmu = configured().unwrap();
    let mut io = Emulated::new(EmulatedConfig {
        params: JointParams::quanser_2dsfj(),
        encoder_counts: 4096,
        noise_std: 0.0,
        seed: 1,
        disturbance: Disturbance::None,
        initial: JointState::default(),
    })
    .unwrap();
    let log = dir.join(format!("run-{periods}-{with_scope}.csv"));
    let (mut sink, writer) = logging::start(&log, fmu.output_names(), false).unwrap();
    let cfg = LoopConfig {
        period: 1e-3,
        duration: Some(periods as f64 * 1e-3),
        reference: "square:0.5:0.2".parse().unwrap(),
        max_current: 1.0,
        max_link_angle: 1.5,
        max_motor_angle: 1.5,
        // a loaded machine: stalls are skipped, never a trip (not what is tested)
        max_overruns: u32::MAX,
        max_skip: u64::MAX / 2,
        fast: false,
        log_every: 1,
        inject_fmu_error_at: None,
        inject_fmu_nan_at: None,
        inject_panic_at: None,
        // the OS sleep alone: what is counted does not depend on how the wait ends
        spin: flexjoint_run::rt::Spin::Off,
    };
    let mut scope = None;
    let mut reader = None;
    if with_scope {
        let limits = ["u_max=0.1..0.94", "u_min=-0.94..0.94", "k=1..50"].map(String::from);
        let tunables = tune::tunables(&limits, &mut fmu, 1.0).unwrap();
        let opts = LiveOptions {
            listen: "127.0.0.1:0".parse().unwrap(),
            period: 1e-3,
            outputs: fmu.output_names().to_vec(),
            tunables,
            u_limits: (-0.94, 0.94),
        };
        let tune_log = dir.join(format!("run-{periods}.tune.csv"));
        let shadow = Shadow::start(configured).unwrap();
        let (hook, live) =
            scope::start_live(opts, Some(shadow), &tune_log, Default::default()).unwrap();
        let addr = live.addr();
        let token = live.url().rsplit("token=").next().unwrap().to_string();
        let r = post(addr, &token, r#"{"name":"u_max","value":0.5}"#);
        assert!(r.starts_with("HTTP/1.1 202"), "{r}");
        // the check instance has u_max = 0.5 already: the FMU's own reason, at once
        let r = post(addr, &token, r#"{"name":"u_min","value":0.6}"#);
        assert!(r.starts_with("HTTP/1.1 422"), "{r}");
        assert!(
            r.contains("refused by the FMU: ") && r.contains("must be below u_max[1] = 0.5"),
            "{r}"
        );
        let r = post(addr, &token, r#"{"name":"k","value":20}"#);
        assert!(r.starts_with("HTTP/1.1 202"), "{r}");
        // a page's stream, read as it comes
        let mut s = TcpStream::connect(addr).unwrap();
        s.write_all(
            format!("GET /api/stream?token={token} HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes(),
        )
        .unwrap();
        reader = Some(std::thread::spawn(move || {
            let mut buf = vec![0u8; 1 << 16];
            let mut total = 0usize;
            while let Ok(n) = s.read(&mut buf) {
                if n == 0 {
                    break;
                }
                total += n;
            }
            total
        }));
        scope = Some((hook, live, tune_log));
    }
    io.start().unwrap();
    let hook = scope.as_mut().map(|(h, _, _)| h as &mut dyn PeriodHook);
    let (n, (stop, _sum)) = count(|| runloop::run_with(&cfg, &mut fmu, &mut io, &mut sink, hook));
    assert_eq!(stop, Stop::Completed);
    let _ = io.stop();
    drop(sink);
    writer.finish().unwrap();
    let mut tune_log = String::new();
    if let Some((_, live, path)) = scope {
        live.finish("completed");
        tune_log = std::fs::read_to_string(path).unwrap();
        let streamed = reader.unwrap().join().unwrap();
        assert!(streamed > 1000, "the stream carried {streamed} bytes");
    }
    (n, tune_log)
}

#[test]
fn the_loop_allocates_nothing_for_the_scope() {
    let _rt = common::rt_lock();
    log::set_logger(&CAPTURE).unwrap();
    log::set_max_level(log::LevelFilter::Warn);
    let dir = common::tmp("scope-alloc");
    let (without, _) = run(300, false, &dir);
    let (with, log) = run(300, true, &dir);
    let (longer, log3) = run(900, true, &dir);
    eprintln!(
        "allocations on the loop's thread: {without} without the scope, {with} with it, {longer} with it over three times the periods"
    );
    assert_eq!(with, without, "the scope allocated on the loop's thread");
    assert_eq!(longer, with, "allocations grow with the periods");
    eprintln!("tuning log:\n{log}");
    for l in [&log, &log3] {
        // k,t,name,value,status,request,apply_us,reason; the refusal is logged when the
        // scope thread drains it, before or after the loop's first outcome
        let rows: Vec<&str> = l.lines().skip(1).collect();
        assert_eq!(rows.len(), 3, "{l}");
        let applied: Vec<&str> = rows
            .iter()
            .copied()
            .filter(|r| r.contains(",applied,"))
            .collect();
        assert!(applied[0].starts_with("0,0,u_max,0.5,applied,1,"), "{l}");
        // k: at the next period the loop runs (1, or later after a stall of the machine)
        let f: Vec<&str> = applied[1].split(',').collect();
        let period: u64 = f[0].parse().unwrap();
        assert!(period >= 1, "{l}");
        assert!(
            (f[1].parse::<f64>().unwrap() - period as f64 * 1e-3).abs() < 1e-12,
            "{l}"
        );
        assert_eq!(&f[2..6], ["k", "20", "applied", "3"], "{l}");
        for a in &applied {
            // how long the FMU took to take the value in the loop (us)
            let us: f64 = a.split(',').nth(6).unwrap().parse().unwrap();
            assert!(us > 0.0, "{a}");
        }
        let refused = rows.iter().find(|r| r.contains(",refused,")).unwrap();
        let f: Vec<&str> = refused.splitn(8, ',').collect();
        assert_eq!(
            (f[2], f[3], f[5], f[6]),
            ("u_min", "0.6", "2", ""),
            "{refused}"
        );
        assert!(f[7].contains("must be below u_max[1] = 0.5"), "{refused}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
