//! The command line (clap, derive) and the exit codes:
//! 0 completed, 3 safety trip (reason printed; also whenever the output could not be
//! zeroed at the stop), 128 + signal number for a stop signal (129 SIGHUP, 130 SIGINT,
//! 131 SIGQUIT, 143 SIGTERM; on Windows the console events take the code of the signal
//! each stands for: 130 Ctrl-C, 131 Ctrl-Break, 129 console closed, 143 logoff and
//! shutdown), 2 bad usage or configuration, 1 anything else.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use flexjoint::physics::{JointParams, JointState};

use crate::controller::ControllerFmu;
use crate::io::emulated::{Disturbance, Emulated, EmulatedConfig};
use crate::io::fmu_plant::{FmuPlant, FmuPlantConfig};
use crate::io::hil::{Hil, HilConfig, LinkEncoder, default_digital_expiration_channels};
use crate::io::{JointIo, StopReport};
use crate::out;
use crate::reference::Reference;
use crate::runloop::{self, LoopConfig, Stop};
use crate::scope::LiveScope;
use crate::scope::hook::ScopeHook;
use crate::units::Units;
use crate::{logging, rt, sidecar};

/// Exit code: bad usage or configuration.
pub const EXIT_CONFIG: u8 = 2;
/// Exit code: anything else that went wrong.
pub const EXIT_OTHER: u8 = 1;
/// Exit code: a safety trip, or an output that could not be zeroed at the stop.
pub const EXIT_TRIP: u8 = 3;

/// Runs the UdeSmcController FMU in real time against the flexible joint: Quanser HIL
/// hardware (`--backend hil`), a plant FMU (`--backend fmu --plant-fmu PLANT.fmu`,
/// software in the loop) or an emulated joint (the default).
///
/// Exit codes: 0 completed, 3 safety trip (or the output could not be zeroed), 129
/// SIGHUP, 130 SIGINT, 131 SIGQUIT, 143 SIGTERM (Windows: 130 Ctrl-C, 131 Ctrl-Break,
/// 129 console closed, 143 logoff or shutdown), 2 bad usage or configuration, 1
/// anything else. Every stop drives the output to zero, then stops the watchdog and
/// closes the card (if no zero write succeeds, the watchdog is left armed), and writes
/// the log.
#[derive(Debug, Parser)]
#[command(
    name = "flexjoint-run",
    version,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    /// `plot` or `check`; without a subcommand, run.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// The run options.
    #[command(flatten)]
    pub run: RunArgs,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Draw a run log the way the paper's Fig. 6 and 7 do (PNG).
    Plot(PlotArgs),
    /// Wiring check: open the I/O with the run's start sequence and watchdog, hold the
    /// output at 0 V, and show each encoder live (counts, rad) and the link angle y as
    /// the controller would see it; turn the link by hand. Stops like a run.
    Check(Box<CheckArgs>),
    /// Serve a recorded run (a run's CSV log) in the live scope's page, zoomable over
    /// the whole run (see runner/README.md, "Live scope and tuning"); until Ctrl-C.
    Scope(ScopeArgs),
    /// Batch co-simulation of the controller FMU against a plant FMU, both loaded
    /// natively: one JSON spec per line on stdin, one JSON result per line on stdout
    /// (see runner/README.md, "Batch co-simulation").
    Cosim(CosimArgs),
}

/// `flexjoint-run cosim < specs.jsonl > results.jsonl`.
#[derive(Debug, Args)]
pub struct CosimArgs {
    /// Read the specs from this file instead of stdin.
    #[arg(long, value_name = "FILE.jsonl")]
    pub input: Option<PathBuf>,
    /// Print the FMUs' warnings and errors on stderr as well (they are always in the
    /// `reason` of a refused or failed co-simulation).
    #[arg(long, short)]
    pub verbose: bool,
}

/// `flexjoint-run scope LOG.csv [--listen ADDR:PORT]`.
#[derive(Debug, Args)]
pub struct ScopeArgs {
    /// The CSV log of a run (its tuning log LOG.tune.csv is read too, if there is one).
    pub log: PathBuf,
    /// Listen on this address (another than the loopback only with a warning).
    #[arg(long, value_name = "ADDR:PORT", default_value = crate::scope::DEFAULT_LISTEN)]
    pub listen: String,
}

/// `flexjoint-run check [RUN OPTIONS]`: the run's I/O options (the FMU is not loaded).
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Readout lines per second.
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    pub rate: f64,
    /// The I/O options, as for a run.
    #[command(flatten)]
    pub run: RunArgs,
}

/// `flexjoint-run plot LOG.csv -o run.png`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The CSV log of a run.
    pub log: PathBuf,
    /// The PNG to write.
    #[arg(short, long, default_value = "run.png")]
    pub output: PathBuf,
    /// Image width (px).
    #[arg(long, default_value_t = 1400)]
    pub width: u32,
    /// Image height (px).
    #[arg(long, default_value_t = 1100)]
    pub height: u32,
    /// A TrueType font for the labels [default: DejaVu Sans / Liberation Sans if installed].
    #[arg(long, value_name = "FILE.ttf")]
    pub font: Option<PathBuf>,
    /// Take the axis units from this FMU's modelDescription.xml [default: the units
    /// the run recorded in LOG.summary.json beside the log].
    #[arg(long, value_name = "FILE.fmu")]
    pub fmu: Option<PathBuf>,
}

/// Which I/O backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// In-process flexible joint (the plant FMU's physics).
    Emulated,
    /// Quanser HIL hardware through libhil.so (Windows: hil.dll).
    Hil,
    /// A plant FMU (FMI 2.0 co-simulation) as the joint: software in the loop
    /// (--plant-fmu).
    Fmu,
}

/// What the HIL link encoder measures (`--link-encoder`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LinkEncoderArg {
    /// The link angle itself.
    Absolute,
    /// The link relative to the motor (across the spring); y = motor angle + reading.
    Deflection,
}

/// Which emulated plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlantSet {
    /// Quanser 2-DOF serial flexible joint, stage 1 (0.94 A current limit).
    #[value(name = "quanser-2dsfj")]
    Quanser2dsfj,
    /// The paper's Table 1 as printed (stiff; no current limit).
    #[value(name = "paper-table1")]
    PaperTable1,
}

/// Options of a run.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The controller FMU.
    #[arg(
        long,
        value_name = "FILE.fmu",
        default_value = "target/fmu/UdeSmcController.fmu"
    )]
    pub fmu: PathBuf,
    /// The I/O backend.
    #[arg(long, value_enum, default_value_t = Backend::Emulated)]
    pub backend: Backend,
    /// Loop period (s); the FMU's sample_period is set to it.
    #[arg(long, value_name = "S", default_value_t = 1e-3)]
    pub period: f64,
    /// Stop after this long (s) [default: until a stop signal / Ctrl-C; required with --fast].
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Reference u_m(t): square:AMP:PERIOD, sine:AMP:HZ (HZ <= 1e6), step:AMP or csv:FILE.
    #[arg(long, value_name = "SPEC", default_value = "square:0.5:10")]
    pub reference: String,
    /// Set an FMU parameter (repeatable), e.g. --set observer_bandwidth=30 --set filter_order=1.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// The CSV log to write (header and numeric rows); how the run stopped, the summary
    /// and the columns' units go to FILE.summary.json beside it.
    #[arg(long, value_name = "FILE.csv", default_value = "flexjoint-run.csv")]
    pub log: PathBuf,
    /// Log every N-th period (periods 0, N, 2N, ...); 0 = no per-period rows, only the
    /// header (the summary file is written either way). The period that trips a safety
    /// stop is always logged.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub log_every: u64,
    /// Safety: |u| above this trips a stop (A).
    #[arg(long, value_name = "A", default_value_t = 1.0)]
    pub max_current: f64,
    /// Safety: |link angle| above this trips a stop (rad).
    #[arg(long, value_name = "RAD", default_value_t = 1.5)]
    pub max_link_angle: f64,
    /// Safety: |motor angle| above this trips a stop (rad; when measured).
    #[arg(long, value_name = "RAD", default_value_t = 1.5)]
    pub max_motor_angle: f64,
    /// Safety: this many consecutive overruns trip a stop.
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub max_overruns: u32,
    /// Safety: a stall that misses more than N periods trips a stop; up to N missed
    /// periods are skipped (the FMU advanced over them in one step).
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub max_skip: u64,
    /// SCHED_FIFO priority (1..=99), if permitted (Linux; Windows raises the priority
    /// class, the thread priority and MMCSS, see runner/README.md).
    #[arg(long, value_name = "P", default_value_t = 80)]
    pub priority: i32,
    /// Sleep to this many microseconds before each deadline and spin on the clock for
    /// the rest [default: a margin learned from the measured OS wake-up latencies].
    #[arg(long, value_name = "US", conflicts_with = "no_spin")]
    pub spin_us: Option<f64>,
    /// Do not spin: the OS sleep alone wakes the loop (less CPU, more jitter).
    #[arg(long)]
    pub no_spin: bool,
    /// Pin the loop to this CPU.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Do not try mlockall / SCHED_FIFO.
    #[arg(long)]
    pub no_rt: bool,
    /// No live status line.
    #[arg(long, short)]
    pub quiet: bool,
    /// Print the FMU's info messages (the controller design report).
    #[arg(long, short)]
    pub verbose: bool,
    /// Serve the live scope during the run: the signals, the timing and the run's state
    /// in the browser, tuning (--tune) and a stop button, at the URL printed at start (its
    /// token is the access key). Listens on 127.0.0.1:8765 unless an address is named
    /// (another than the loopback only with a warning; port 0: any free port).
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = crate::scope::DEFAULT_LISTEN)]
    pub scope: Option<String>,
    /// With --scope: let the page set this tunable FMU parameter within LO..HI
    /// (repeatable), e.g. --tune k=1..50 --tune u_max=0..0.94; current limits (u_min,
    /// u_max) never beyond --max-current. Without --tune nothing is tunable.
    #[arg(long, value_name = "NAME=LO..HI", requires = "scope")]
    pub tune: Vec<String>,

    // ---- emulated backend
    /// Emulated and FMU backends: run as an offline simulation, as fast as possible.
    #[arg(long, help_heading = "Emulated backend")]
    pub fast: bool,
    /// Encoder counts per revolution (4X quadrature); 0 = ideal sensor (emulated only).
    #[arg(long, value_name = "N", default_value_t = 4096)]
    pub encoder_counts: u32,
    /// Emulated: the plant parameter set.
    #[arg(long, value_enum, default_value_t = PlantSet::Quanser2dsfj, help_heading = "Emulated backend")]
    pub plant: PlantSet,
    /// Emulated: amplifier current limit (A; 0 = none) [default: the plant set's].
    #[arg(long, value_name = "A", help_heading = "Emulated backend")]
    pub amp_limit: Option<f64>,
    /// Emulated: std of Gaussian measurement noise on the link angle (rad).
    #[arg(
        long,
        value_name = "RAD",
        default_value_t = 0.0,
        help_heading = "Emulated backend"
    )]
    pub noise_std: f64,
    /// Emulated: noise seed.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1,
        help_heading = "Emulated backend"
    )]
    pub seed: u64,
    /// Emulated: input disturbance: none, case2 (0.25 sin 2t + cos 0.5t - 1), const:A, sine:AMP:HZ.
    #[arg(
        long,
        value_name = "SPEC",
        default_value = "none",
        help_heading = "Emulated backend"
    )]
    pub disturbance: String,

    // ---- FMU backend (software in the loop)
    /// FMU backend: the plant FMU (FMI 2.0 or FMI 3.0 co-simulation) that plays the joint.
    #[arg(long, value_name = "PLANT.fmu", help_heading = "FMU backend")]
    pub plant_fmu: Option<PathBuf>,
    /// FMU backend: the plant's Real (FMI 3.0: Float64) input that receives the command u (A).
    #[arg(
        long,
        value_name = "NAME",
        default_value = "u",
        help_heading = "FMU backend"
    )]
    pub plant_input: String,
    /// FMU backend: the plant's Real (FMI 3.0: Float64) output that is the measured link angle y (rad); an FMI 3.0 array element as z[1].
    // (the doc is the --help text, where z[1] is not a link)
    #[allow(rustdoc::broken_intra_doc_links)]
    #[arg(
        long,
        value_name = "NAME",
        default_value = "y",
        help_heading = "FMU backend"
    )]
    pub plant_output: String,
    /// FMU backend: set a plant parameter (or input) before initialization
    /// (repeatable), e.g. --plant-set encoder_counts=4096.
    #[arg(long, value_name = "NAME=VALUE", help_heading = "FMU backend")]
    pub plant_set: Vec<String>,

    // ---- HIL backend
    /// HIL: the Quanser HIL library to load [default: libhil.so on Linux; on Windows
    /// hil.dll where the Quanser SDK / QUARC installs it, see runner/README.md].
    #[arg(long, value_name = "PATH", help_heading = "HIL backend")]
    pub hil_lib: Option<PathBuf>,
    /// HIL: card type (q8_usb, q2_usb, qube_servo3_usb, ...).
    #[arg(
        long,
        value_name = "TYPE",
        default_value = "q8_usb",
        help_heading = "HIL backend"
    )]
    pub card: String,
    /// HIL: card identifier.
    #[arg(
        long,
        value_name = "ID",
        default_value = "0",
        help_heading = "HIL backend"
    )]
    pub card_id: String,
    /// HIL: hil_set_card_specific_options string.
    #[arg(
        long,
        value_name = "OPTS",
        default_value = "",
        help_heading = "HIL backend"
    )]
    pub card_options: String,
    /// HIL: link encoder channel.
    #[arg(
        long,
        value_name = "CH",
        default_value_t = 0,
        help_heading = "HIL backend"
    )]
    pub encoder_channel: u32,
    /// HIL: negate the link encoder.
    #[arg(long, help_heading = "HIL backend")]
    pub encoder_invert: bool,
    /// HIL: what the link encoder measures: `absolute` (the link angle q_l) or
    /// `deflection` (q_l - q_m across the spring, as on Quanser's flexible-joint
    /// modules; y is then the motor angle plus the reading, and --motor-encoder-channel
    /// is required).
    #[arg(long, value_enum, value_name = "KIND", default_value_t = LinkEncoderArg::Absolute, help_heading = "HIL backend")]
    pub link_encoder: LinkEncoderArg,
    /// HIL: motor encoder channel (enables the motor-angle limit).
    #[arg(long, value_name = "CH", help_heading = "HIL backend")]
    pub motor_encoder_channel: Option<u32>,
    /// HIL: motor encoder counts per revolution at the joint side [default: --encoder-counts].
    #[arg(long, value_name = "N", help_heading = "HIL backend")]
    pub motor_encoder_counts: Option<u32>,
    /// HIL: negate the motor encoder.
    #[arg(long, requires = "motor_encoder_channel", help_heading = "HIL backend")]
    pub motor_encoder_invert: bool,
    /// HIL: analog output channel driving the amplifier.
    #[arg(
        long,
        value_name = "CH",
        default_value_t = 0,
        help_heading = "HIL backend"
    )]
    pub analog_channel: u32,
    /// HIL: amplifier scale, command volts per ampere. Required with `--backend hil`:
    /// it depends on the amplifier, and no default is safe.
    #[arg(long, value_name = "V/A", help_heading = "HIL backend")]
    pub volts_per_amp: Option<f64>,
    /// HIL: analog output range minimum (V).
    #[arg(long, value_name = "V", default_value_t = -10.0, allow_negative_numbers = true, help_heading = "HIL backend")]
    pub output_min: f64,
    /// HIL: analog output range maximum (V).
    #[arg(
        long,
        value_name = "V",
        default_value_t = 10.0,
        help_heading = "HIL backend"
    )]
    pub output_max: f64,
    /// HIL: hardware watchdog timeout (s).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.1,
        help_heading = "HIL backend"
    )]
    pub watchdog_timeout: f64,
    /// HIL: digital channels set to go tristate on watchdog expiration: `auto` (q8_usb:
    /// 0-7, q8: 0-31, as Quanser documents a 0 V analog expiration state needs on
    /// Q8-series cards; none for other cards), `none`, or a list `0,1,2`.
    #[arg(
        long,
        value_name = "LIST",
        default_value = "auto",
        help_heading = "HIL backend"
    )]
    pub digital_expiration_channels: String,

    /// Test hook: make fmi2DoStep fail at this sample.
    #[arg(long, value_name = "K", hide = true)]
    pub inject_fmu_error_at: Option<u64>,
    /// Test hook: replace the FMU's u by NaN at this sample.
    #[arg(long, value_name = "K", hide = true)]
    pub inject_fmu_nan_at: Option<u64>,
    /// Test hook: panic in the loop at this sample (after its write).
    #[arg(long, value_name = "K", hide = true)]
    pub inject_panic_at: Option<u64>,
    /// Test hook (Windows): deliver a console control event, EVENT@SECONDS after the
    /// start (ctrl-c, ctrl-break, close, logoff, shutdown), as Windows delivers it.
    #[arg(long, value_name = "EVENT@S", hide = true)]
    pub inject_console_event: Option<String>,
}

/// A failure before or around the loop, with its exit code.
#[derive(Debug)]
struct Failure {
    code: u8,
    msg: String,
}

fn config(msg: impl Into<String>) -> Failure {
    Failure {
        code: EXIT_CONFIG,
        msg: msg.into(),
    }
}

fn other(msg: impl Into<String>) -> Failure {
    Failure {
        code: EXIT_OTHER,
        msg: msg.into(),
    }
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // --help / --version exit 0, usage errors exit 2
            let text = e.render().to_string();
            if e.use_stderr() {
                out::err(format_args!("{}", text.trim_end()));
            } else {
                out::out_raw(&text);
            }
            return ExitCode::from(if e.use_stderr() { EXIT_CONFIG } else { 0 });
        }
    };
    let result = match cli.command {
        Some(Command::Plot(p)) => crate::plot::plot_file(
            &p.log,
            &p.output,
            p.width,
            p.height,
            p.font.as_deref(),
            p.fmu.as_deref(),
        )
        .map(|()| {
            out::out(format_args!("wrote {}", p.output.display()));
            0
        })
        .map_err(|e| Failure {
            code: if e.is_input { EXIT_CONFIG } else { EXIT_OTHER },
            msg: e.msg,
        }),
        Some(Command::Check(c)) => check(&c),
        Some(Command::Scope(s)) => replay(&s),
        Some(Command::Cosim(c)) => cosim(&c),
        None => run(&cli.run),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            out::err(format_args!("flexjoint-run: error: {}", f.msg));
            ExitCode::from(f.code)
        }
    }
}

fn positive(name: &str, v: f64) -> Result<f64, Failure> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(config(format!(
            "{name} must be a finite number > 0, got {v}"
        )))
    }
}

/// A minimal `log` backend for the FMU's messages (the `fmi` crate forwards them).
struct StderrLog {
    verbose: bool,
}

impl log::Log for StderrLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Warn || (self.verbose && m.level() <= log::Level::Info)
    }

    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) && !crate::import::capture_message(r.args()) {
            // called from the FMU's C logger callback: must not panic
            out::err(format_args!("FMU {}: {}", r.level(), r.args()));
        }
    }

    fn flush(&self) {}
}

/// The `log` backend of `flexjoint-run cosim`: the FMUs' warnings and errors go into
/// the reason of the co-simulation that logged them (and to stderr with `--verbose`).
struct CaptureLog {
    verbose: bool,
}

impl log::Log for CaptureLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Warn
    }

    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            // called from the FMU's C logger callback: must not panic
            let (target, level, text) = (r.target(), r.level(), r.args());
            crate::import::capture_message(&format_args!("{target} {level}: {text}"));
            if self.verbose {
                out::err(format_args!("FMU {target} {level}: {text}"));
            }
        }
    }

    fn flush(&self) {}
}

/// `flexjoint-run cosim`.
fn cosim(c: &CosimArgs) -> Result<u8, Failure> {
    let logger: &'static CaptureLog = Box::leak(Box::new(CaptureLog { verbose: c.verbose }));
    if log::set_logger(logger).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
    let mut master = crate::cosim::Master::new();
    let stdout = std::io::stdout();
    let output = std::io::BufWriter::new(stdout.lock());
    let result = match &c.input {
        Some(p) => {
            let f = std::fs::File::open(p)
                .map_err(|e| config(format!("cannot open {}: {e}", p.display())))?;
            crate::cosim::run_batch(&mut master, std::io::BufReader::new(f), output)
        }
        None => crate::cosim::run_batch(&mut master, std::io::stdin().lock(), output),
    };
    result.map(|_| 0).map_err(|e| other(format!("cosim: {e}")))
}

fn install_logger(verbose: bool) {
    let logger: &'static StderrLog = Box::leak(Box::new(StderrLog { verbose }));
    if log::set_logger(logger).is_ok() {
        log::set_max_level(if verbose {
            log::LevelFilter::Info
        } else {
            log::LevelFilter::Warn
        });
    }
}

fn build_io(a: &RunArgs) -> Result<Box<dyn JointIo>, Failure> {
    if a.backend != Backend::Fmu && a.plant_fmu.is_some() {
        return Err(config("--plant-fmu is for --backend fmu"));
    }
    match a.backend {
        Backend::Fmu => {
            let path = a.plant_fmu.as_ref().ok_or_else(|| {
                config("--backend fmu needs --plant-fmu PLANT.fmu (the plant FMU that plays the joint)")
            })?;
            if a.amp_limit.is_some() || a.noise_std != 0.0 || a.disturbance != "none" {
                return Err(config(
                    "--amp-limit, --noise-std and --disturbance are for the emulated joint; with --backend fmu set the plant FMU's own parameters and inputs with --plant-set NAME=VALUE",
                ));
            }
            let mut set = Vec::new();
            for s in &a.plant_set {
                let (n, v) = s
                    .split_once('=')
                    .ok_or_else(|| config(format!("--plant-set `{s}`: expected NAME=VALUE")))?;
                set.push((n.trim().to_string(), v.trim().to_string()));
            }
            let cfg = FmuPlantConfig {
                input: a.plant_input.clone(),
                output: a.plant_output.clone(),
                set,
            };
            Ok(Box::new(FmuPlant::new(path, &cfg).map_err(config)?))
        }
        Backend::Emulated => {
            let mut params = match a.plant {
                PlantSet::Quanser2dsfj => JointParams::quanser_2dsfj(),
                PlantSet::PaperTable1 => JointParams::paper_table1(),
            };
            if let Some(l) = a.amp_limit {
                if l.is_nan() || l < 0.0 {
                    return Err(config(format!("--amp-limit must be >= 0, got {l}")));
                }
                params.u_max = l;
            }
            let disturbance: Disturbance = a.disturbance.parse().map_err(config)?;
            let e = Emulated::new(EmulatedConfig {
                params,
                encoder_counts: a.encoder_counts,
                noise_std: a.noise_std,
                seed: a.seed,
                disturbance,
                initial: JointState::default(),
            })
            .map_err(config)?;
            Ok(Box::new(e))
        }
        Backend::Hil => {
            if a.fast {
                return Err(config(
                    "--fast is for the emulated and fmu backends (offline simulation), not for hardware",
                ));
            }
            let cfg = HilConfig {
                lib: a.hil_lib.clone(),
                card_type: a.card.clone(),
                card_id: a.card_id.clone(),
                card_options: a.card_options.clone(),
                encoder_channel: a.encoder_channel,
                encoder_counts: a.encoder_counts,
                encoder_invert: a.encoder_invert,
                link_encoder: match a.link_encoder {
                    LinkEncoderArg::Absolute => LinkEncoder::Absolute,
                    LinkEncoderArg::Deflection => LinkEncoder::Deflection,
                },
                motor_encoder: a
                    .motor_encoder_channel
                    .map(|ch| (ch, a.motor_encoder_counts.unwrap_or(a.encoder_counts))),
                motor_encoder_invert: a.motor_encoder_invert,
                analog_channel: a.analog_channel,
                volts_per_amp: a.volts_per_amp.ok_or_else(|| {
                    config(
                        "--volts-per-amp is required with --backend hil (the amplifier's command volts per ampere; no default is safe)",
                    )
                })?,
                output_range: (a.output_min, a.output_max),
                watchdog_timeout: a.watchdog_timeout,
                digital_expiration_channels: digital_channels(
                    &a.card,
                    &a.digital_expiration_channels,
                )?,
            };
            cfg.validate(a.max_current).map_err(config)?;
            Ok(Box::new(Hil::new(cfg).map_err(config)?))
        }
    }
}

/// `--spin-us` / `--no-spin`: the wait's spin setting.
fn spin_setting(a: &RunArgs, period: f64) -> Result<rt::Spin, Failure> {
    if a.no_spin {
        return Ok(rt::Spin::Off);
    }
    match a.spin_us {
        None => Ok(rt::Spin::Auto),
        Some(us) if us.is_finite() && us >= 0.0 && us * 1e-6 < period => {
            Ok(rt::Spin::Fixed((us * 1e3).round() as i64))
        }
        Some(us) => Err(config(format!(
            "--spin-us must be >= 0 and below the period ({} us), got {us}",
            period * 1e6
        ))),
    }
}

/// `--digital-expiration-channels`: `auto`, `none` or a comma-separated list.
fn digital_channels(card: &str, spec: &str) -> Result<Vec<u32>, Failure> {
    match spec.trim() {
        "auto" => default_digital_expiration_channels(card).ok_or_else(|| {
            config(format!(
                "--card {card}: a Q8-series card needs its digital outputs set to go tristate on watchdog expiration, and the runner does not know its digital channels: pass --digital-expiration-channels 0,1,... (or `none`)"
            ))
        }),
        "none" => Ok(Vec::new()),
        list => list
            .split(',')
            .map(|c| {
                c.trim().parse::<u32>().map_err(|_| {
                    config(format!(
                        "--digital-expiration-channels `{spec}`: expected auto, none or a list of channel numbers"
                    ))
                })
            })
            .collect(),
    }
}

/// Panic messages recorded while the I/O is live (see [`PanicsHeld`]).
static HELD_PANICS: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// While the output may be energized, a panic must not delay the stop sequence: the
/// default panic hook prints first, and with `RUST_BACKTRACE=1` resolving the backtrace
/// takes longer than the 0.1 s watchdog timeout (measured on the mock HIL: the watchdog
/// expired before the zero write). This hook only records the message; it is printed
/// by [`PanicsHeld::release`], after the stop sequence, and the previous hook restored.
struct PanicsHeld {
    previous: Box<dyn Fn(&std::panic::PanicHookInfo<'_>) + Sync + Send + 'static>,
}

impl PanicsHeld {
    fn install() -> PanicsHeld {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(|info| {
            let msg = info.to_string();
            if let Ok(mut held) = HELD_PANICS.lock() {
                held.push(msg);
            }
        }));
        PanicsHeld { previous }
    }

    fn release(self) {
        std::panic::set_hook(self.previous);
        let held = match HELD_PANICS.lock() {
            Ok(mut h) => std::mem::take(&mut *h),
            Err(_) => Vec::new(),
        };
        for m in held {
            out::err(format_args!("flexjoint-run: {m}"));
        }
    }
}

/// Stop the I/O and print what the stop achieved; the report decides the exit code.
fn stop_io(io: &mut dyn JointIo, watchdog_timeout: f64) -> StopReport {
    let rep = io.stop();
    for e in &rep.zero_failures {
        out::err(format_args!("flexjoint-run: {e}"));
    }
    for e in &rep.errors {
        out::err(format_args!(
            "flexjoint-run: error while stopping the I/O: {e}"
        ));
    }
    if !rep.zeroed {
        if rep.left_to_watchdog && rep.watchdog_expired {
            out::err(format_args!(
                "flexjoint-run: the output could NOT be zeroed by a write ({} attempts): the hardware watchdog had already expired, so the card holds the output at its 0 V expiration state and refuses writes until the watchdog is cleared; the card was left open. Check the amplifier.",
                rep.zero_attempts
            ));
        } else if rep.left_to_watchdog {
            out::err(format_args!(
                "flexjoint-run: DANGER: the output could NOT be zeroed ({} attempts); the hardware watchdog was left ARMED and the card open: it drives the output to its 0 V expiration state within {watchdog_timeout} s. Check the amplifier.",
                rep.zero_attempts
            ));
        } else {
            out::err(format_args!(
                "flexjoint-run: DANGER: the output could NOT be zeroed ({} attempts) and no watchdog was armed: switch the amplifier off.",
                rep.zero_attempts
            ));
        }
    }
    rep
}

fn run(a: &RunArgs) -> Result<u8, Failure> {
    // ---- configuration (exit 2 on anything wrong)
    let period = positive("--period", a.period)?;
    if let Some(d) = a.duration {
        positive("--duration", d)?;
    }
    if a.fast && a.duration.is_none() {
        return Err(config("--fast needs --duration"));
    }
    positive("--max-current", a.max_current)?;
    positive("--max-link-angle", a.max_link_angle)?;
    positive("--max-motor-angle", a.max_motor_angle)?;
    if a.max_overruns == 0 {
        return Err(config("--max-overruns must be >= 1"));
    }
    if !(1..=99).contains(&a.priority) {
        return Err(config(format!(
            "--priority must be 1..=99, got {}",
            a.priority
        )));
    }
    let reference: Reference = a.reference.parse().map_err(config)?;
    if reference.max_abs() >= a.max_link_angle {
        return Err(config(format!(
            "the reference reaches {} rad, not below --max-link-angle {} rad",
            reference.max_abs(),
            a.max_link_angle
        )));
    }
    let mut sets = Vec::new();
    for s in &a.set {
        let (n, v) = s
            .split_once('=')
            .ok_or_else(|| config(format!("--set `{s}`: expected NAME=VALUE")))?;
        if n.trim() == "sample_period" {
            return Err(config(
                "--set sample_period: use --period (the loop period is the FMU's sample period)",
            ));
        }
        sets.push((n.trim().to_string(), v.trim().to_string()));
    }

    install_logger(a.verbose);
    rt::install_signal_handlers().map_err(other)?;
    if let Some(spec) = &a.inject_console_event {
        rt::inject_console_event(spec).map_err(config)?;
    }

    let mut fmu = configured_fmu(&a.fmu, period, &sets).map_err(config)?;
    for name in ["u_min", "u_max"] {
        let v = fmu.get_real_by_name(name).unwrap_or(f64::NAN);
        if v.abs() > a.max_current {
            out::err(format_args!(
                "warning: the FMU's {name} = {v} A exceeds --max-current {} A in magnitude: a command the FMU does not saturate will trip the stop",
                a.max_current
            ));
        }
    }

    // the units of the log's columns, for its summary file
    let md = fmu.extraction_dir().join("modelDescription.xml");
    let units = Units::from_model_description_file(&md).map_err(config)?;
    let columns = sidecar::columns(&logging::columns(fmu.output_names()), &units);

    let mut io = build_io(a)?;
    let backend_name = io.name();
    let status = !a.quiet && rt::stderr_is_tty();
    let (mut sink, writer) = logging::start(&a.log, fmu.output_names(), status).map_err(config)?;
    let mut scope = match &a.scope {
        Some(listen) => Some(start_scope(a, listen, period, &sets, &mut fmu)?),
        None => None,
    };
    sidecar::remove_stale(&a.log).map_err(config)?;
    let started_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    // offline: every requested row is written (the loop waits for the writer)
    sink.set_blocking(a.fast);

    let loop_cfg = LoopConfig {
        period,
        duration: a.duration,
        reference,
        max_current: a.max_current,
        max_link_angle: a.max_link_angle,
        max_motor_angle: a.max_motor_angle,
        max_overruns: a.max_overruns,
        max_skip: a.max_skip,
        fast: a.fast,
        inject_fmu_error_at: a.inject_fmu_error_at,
        inject_fmu_nan_at: a.inject_fmu_nan_at,
        inject_panic_at: a.inject_panic_at,
        log_every: a.log_every,
        spin: spin_setting(a, period)?,
    };

    // ---- real-time setup (warnings only)
    if !a.fast && !a.no_rt {
        match rt::setup_realtime(a.priority, a.cpu) {
            Ok(st) => {
                for c in &st.choices {
                    out::err(format_args!("flexjoint-run: real time: {c}"));
                }
                for w in &st.warnings {
                    out::err(format_args!("warning: {w}"));
                }
            }
            Err(e) => return Err(config(e)),
        }
    } else if let Some(c) = a.cpu {
        rt::pin_to_cpu(c).map_err(config)?;
    }

    // ---- start, loop, stop (the stop runs on every path from here on)
    out::err(format_args!(
        "flexjoint-run: {} backend, period {} s, {}",
        io.name(),
        period,
        match a.duration {
            Some(d) => format!("{d} s"),
            None => format!("until {}", rt::STOP_REQUESTS),
        }
    ));
    if !a.fast {
        let (_, sleeper) = rt::Waiter::new(loop_cfg.spin, 0);
        out::err(format_args!(
            "flexjoint-run: real time: timer: {sleeper}; {}",
            match loop_cfg.spin {
                rt::Spin::Off => "no spin (--no-spin)".to_string(),
                rt::Spin::Fixed(m) => format!("spin the last {:.1} us (--spin-us)", m as f64 / 1e3),
                rt::Spin::Auto => "spin before each deadline, the margin learned from the measured wake-up latencies".to_string(),
            }
        ));
    }
    let panics = PanicsHeld::install();
    let (stop, summary) = match io.start() {
        Err(e) => (Err(format!("starting {}: {e}", io.name())), None),
        Ok(()) => {
            let hook = scope
                .as_mut()
                .map(|(h, _)| h as &mut dyn runloop::PeriodHook);
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                runloop::run_with(&loop_cfg, &mut fmu, io.as_mut(), &mut sink, hook)
            }));
            match r {
                Ok((stop, sum)) => (Ok(stop), Some(sum)),
                Err(_) => (Err("the loop panicked".to_string()), None),
            }
        }
    };
    let rep = stop_io(io.as_mut(), a.watchdog_timeout);
    drop(io);
    panics.release();
    if let Err(e) = fmu.terminate() {
        out::err(format_args!("flexjoint-run: warning: {e}"));
    }
    drop(sink);
    let log_path = writer.path().to_path_buf();
    let rows = writer.finish();
    let mut code = exit_code(&stop, &rep, rows.is_ok());
    let record = sidecar::RunSummary {
        format: sidecar::FORMAT.into(),
        version: sidecar::VERSION,
        log: log_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        rows: rows.as_ref().ok().copied(),
        log_error: rows.as_ref().err().cloned(),
        columns,
        run: sidecar::RunInfo {
            fmu: a.fmu.display().to_string(),
            fmi_version: fmu.fmi_version(),
            backend: backend_name,
            period_s: period,
            duration_s: a.duration,
            fast: a.fast,
            reference: a.reference.clone(),
            log_every: a.log_every,
            started_unix_s,
        },
        stop: sidecar::StopRecord::new(
            &stop,
            summary.as_ref().map(|s| s.stop_period),
            period,
            &rep,
            code,
        ),
        summary: summary.as_ref().map(|s| sidecar::Stats::new(s, a.fast)),
    };
    let written = sidecar::write(&log_path, &record);
    if let Some((_, live)) = scope {
        live.finish(&record.stop.text);
    }
    // the output is stopped, the log and its summary written: a console-close handler
    // may return
    rt::stop_finished();

    if let Some(s) = &summary {
        out::out_raw(&s.render(a.fast));
    }
    match &rows {
        Ok(n) => out::out(format_args!("log: {} ({n} rows)", log_path.display())),
        Err(e) => out::err(format_args!("flexjoint-run: error: {e}")),
    }
    match &written {
        Ok(p) => out::out(format_args!("summary: {}", p.display())),
        Err(e) => {
            out::err(format_args!("flexjoint-run: error: {e}"));
            // a completed run whose record is lost did not fully succeed
            if code == 0 {
                code = EXIT_OTHER;
            }
        }
    }
    if let Ok(Stop::Trip(r)) = &stop {
        out::out(format_args!("stop: SAFETY TRIP: {r}"));
        out::err(format_args!("flexjoint-run: safety trip: {r}"));
    } else if let Ok(s) = &stop {
        out::out(format_args!(
            "stop: {}",
            match s {
                Stop::Completed => "completed".to_string(),
                Stop::Signal(sig) => rt::signal_name(*sig),
                Stop::Button => "stop button (scope page)".to_string(),
                Stop::Trip(_) => unreachable!(),
            }
        ));
    }
    if !rep.zeroed {
        out::out(format_args!(
            "stop: output NOT zeroed{}",
            if rep.left_to_watchdog && rep.watchdog_expired {
                "; watchdog expired (output at its 0 V expiration state), left armed"
            } else if rep.left_to_watchdog {
                "; watchdog left armed"
            } else {
                ""
            }
        ));
        if let Err(e) = &stop {
            out::err(format_args!("flexjoint-run: error: {e}"));
        }
        return Ok(EXIT_TRIP);
    }
    stop.map_err(other)?;
    Ok(code)
}

/// The exit code of a run that stopped with `stop` (`Err`: the start sequence failed
/// or the loop panicked), whose stop sequence reported `rep`; `log_ok`: the CSV log was
/// written in full.
fn exit_code(stop: &Result<Stop, String>, rep: &StopReport, log_ok: bool) -> u8 {
    if !rep.zeroed {
        return EXIT_TRIP;
    }
    match stop {
        Err(_) => EXIT_OTHER,
        Ok(Stop::Completed) if !rep.errors.is_empty() || !log_ok => EXIT_OTHER,
        Ok(s) => s.exit_code(),
    }
}

/// The controller FMU at `path` opened, its sample period and the `--set` values `sets`
/// set, and initialized (the design runs here): the run's instance, and the live scope's
/// check instance, configured by the same steps.
fn configured_fmu(
    path: &Path,
    period: f64,
    sets: &[(String, String)],
) -> Result<ControllerFmu, String> {
    let mut fmu = ControllerFmu::open(path)?;
    fmu.set_parameter("sample_period", &format!("{period:e}"))?;
    for (n, v) in sets {
        fmu.set_parameter(n, v)?;
    }
    fmu.initialize(0.0)
        .map_err(|e| format!("the FMU refused the configuration: {e}"))?;
    Ok(fmu)
}

/// `--scope`: the tunables checked against the FMU and `--max-current`, the check
/// instance started (when anything is tunable), the server started and its URL printed.
fn start_scope(
    a: &RunArgs,
    listen: &str,
    period: f64,
    sets: &[(String, String)],
    fmu: &mut ControllerFmu,
) -> Result<(ScopeHook, LiveScope), Failure> {
    if a.fast {
        return Err(config(
            "--scope is for real-time runs (an offline --fast run ends before a page could draw it; replay its log with `flexjoint-run scope LOG.csv`)",
        ));
    }
    let (addr, warning) = crate::scope::parse_listen(listen).map_err(config)?;
    if let Some(w) = warning {
        out::err(format_args!("flexjoint-run: {w}"));
    }
    let tunables = crate::scope::tune::tunables(&a.tune, fmu, a.max_current).map_err(config)?;
    let mut limit = |n: &str| fmu.get_real_by_name(n).unwrap_or(f64::NAN);
    let u_limits = (limit("u_min"), limit("u_max"));
    let opts = crate::scope::LiveOptions {
        listen: addr,
        period,
        outputs: fmu.output_names().to_vec(),
        tunables,
        u_limits,
    };
    let shadow = if opts.tunables.is_empty() {
        None
    } else {
        let (path, sets) = (a.fmu.clone(), sets.to_vec());
        let make = move || configured_fmu(&path, period, &sets);
        Some(crate::scope::shadow::Shadow::start(make).map_err(config)?)
    };
    let tune_log = crate::scope::collector::tune_log_path(&a.log);
    let (hook, live) =
        crate::scope::start_live(opts, shadow, &tune_log, Default::default()).map_err(config)?;
    out::err(format_args!("flexjoint-run: scope at {}", live.url()));
    Ok((hook, live))
}

/// `flexjoint-run scope LOG.csv`: serve the recorded run until a stop signal.
fn replay(s: &ScopeArgs) -> Result<u8, Failure> {
    let (addr, warning) = crate::scope::parse_listen(&s.listen).map_err(config)?;
    if let Some(w) = warning {
        out::err(format_args!("flexjoint-run: {w}"));
    }
    rt::install_signal_handlers().map_err(other)?;
    let (server, rows) = crate::scope::serve_replay(&s.log, addr).map_err(config)?;
    out::err(format_args!(
        "flexjoint-run: replay of {} ({rows} rows) at {} (until Ctrl-C)",
        s.log.display(),
        server.url()
    ));
    while rt::stop_signal() == 0 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    server.shutdown();
    Ok(0)
}

/// `flexjoint-run check`.
fn check(c: &CheckArgs) -> Result<u8, Failure> {
    let a = &c.run;
    if a.scope.is_some() {
        return Err(config(
            "--scope is for a run; the wiring check prints its readout on the terminal",
        ));
    }
    if !(c.rate.is_finite() && c.rate > 0.0) {
        return Err(config(format!("--rate must be > 0, got {}", c.rate)));
    }
    let period = positive("--period", a.period)?;
    if let Some(d) = a.duration {
        positive("--duration", d)?;
    }
    if a.fast {
        return Err(config("--fast: the wiring check runs in real time"));
    }
    positive("--max-current", a.max_current)?;
    install_logger(a.verbose);
    rt::install_signal_handlers().map_err(other)?;
    let mut io = build_io(a)?;
    if !a.no_rt {
        if let Ok(st) = rt::setup_realtime(a.priority, a.cpu) {
            for w in &st.warnings {
                out::err(format_args!("warning: {w}"));
            }
        }
    }
    out::err(format_args!(
        "flexjoint-run check: {} backend, output held at 0 V, {}; turn the link by hand",
        io.name(),
        match a.duration {
            Some(d) => format!("{d} s"),
            None => format!("until {}", rt::STOP_REQUESTS),
        }
    ));
    let panics = PanicsHeld::install();
    let result = match io.start() {
        Err(e) => Err(format!("starting {}: {e}", io.name())),
        Ok(()) => std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            crate::check::run(io.as_mut(), period, a.duration, c.rate)
        }))
        .map_err(|_| "the wiring check panicked".to_string()),
    };
    let rep = stop_io(io.as_mut(), a.watchdog_timeout);
    drop(io);
    panics.release();
    rt::stop_finished();
    if !rep.zeroed {
        return Ok(EXIT_TRIP);
    }
    match result {
        Err(e) => Err(other(e)),
        Ok(Stop::Completed) => {
            out::out(format_args!("stop: completed"));
            Ok(if rep.errors.is_empty() { 0 } else { EXIT_OTHER })
        }
        Ok(Stop::Signal(s)) => {
            out::out(format_args!("stop: {}", rt::signal_name(s)));
            Ok(Stop::Signal(s).exit_code())
        }
        Ok(Stop::Trip(r)) => {
            out::out(format_args!("stop: SAFETY TRIP: {r}"));
            out::err(format_args!("flexjoint-run: safety trip: {r}"));
            Ok(EXIT_TRIP)
        }
        // the check has no scope (refused above)
        Ok(Stop::Button) => Ok(Stop::Button.exit_code()),
    }
}
