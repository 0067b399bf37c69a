//! The emulated joint: the plant FMU's own physics ([`flexjoint::physics`]) in-process,
//! with encoder quantization, the amplifier's current limit, optional seeded
//! measurement noise and an optional input disturbance.

use flexjoint::physics::{Integrator, JointParams, JointState, encoder_count, quantize};

use super::{EncoderSample, IoError, JointIo, Reading, StopReport};

/// An input disturbance `d(t)` (A), added to the current after the amplifier limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Disturbance {
    /// None.
    None,
    /// The paper's Case II: `0.25 sin(2t) + cos(0.5t) - 1`.
    CaseII,
    /// A constant (A).
    Const(f64),
    /// `amp sin(2 pi hz t)`.
    Sine {
        /// Amplitude (A).
        amp: f64,
        /// Frequency (Hz).
        hz: f64,
    },
}

impl Disturbance {
    /// The value at `t`.
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            Disturbance::None => 0.0,
            Disturbance::CaseII => 0.25 * (2.0 * t).sin() + (0.5 * t).cos() - 1.0,
            Disturbance::Const(c) => c,
            Disturbance::Sine { amp, hz } => amp * (std::f64::consts::TAU * hz * t).sin(),
        }
    }
}

impl std::str::FromStr for Disturbance {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("bad disturbance `{s}`: expected none, case2, const:A or sine:AMP:HZ");
        let num = |x: &str| -> Result<f64, String> {
            x.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(bad)
        };
        let parts: Vec<&str> = s.split(':').collect();
        match parts.as_slice() {
            ["none"] => Ok(Disturbance::None),
            ["case2"] => Ok(Disturbance::CaseII),
            ["const", a] => Ok(Disturbance::Const(num(a)?)),
            ["sine", a, f] => {
                let hz = num(f)?;
                // as for the reference (crate::reference::MAX_SINE_HZ): 2 pi HZ t must
                // stay finite, or the joint is driven by NaN
                if hz.abs() > crate::reference::MAX_SINE_HZ {
                    return Err(format!(
                        "bad disturbance `{s}`: |HZ| must be at most {:e}",
                        crate::reference::MAX_SINE_HZ
                    ));
                }
                Ok(Disturbance::Sine { amp: num(a)?, hz })
            }
            _ => Err(bad()),
        }
    }
}

/// Options of the emulated joint.
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatedConfig {
    /// Physical parameters (with the amplifier limit `u_max`).
    pub params: JointParams,
    /// Encoder counts per revolution (4X); 0 = ideal sensor.
    pub encoder_counts: u32,
    /// Standard deviation of Gaussian noise added to the link angle before quantization (rad).
    pub noise_std: f64,
    /// Seed of the noise generator.
    pub seed: u64,
    /// Input disturbance.
    pub disturbance: Disturbance,
    /// Initial state.
    pub initial: JointState,
}

/// A small deterministic generator (SplitMix64) with Box-Muller normals.
#[derive(Debug, Clone)]
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn uniform(&mut self) -> f64 {
        // (0, 1]
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The emulated joint. Its time is the loop's sample time: [`JointIo::read`] at `t`
/// advances the joint from its last time to `t` with the last commanded current held.
#[derive(Debug, Clone)]
pub struct Emulated {
    cfg: EmulatedConfig,
    state: JointState,
    time: f64,
    u: f64,
    integrator: Integrator,
    /// The last step the joint was advanced by (see [`steady_step`]).
    last_h: f64,
    rng: Rng,
    started: bool,
}

/// The step from the joint's time to the sample time `t`: `h`, or `last` when `h` is
/// `last` up to the rounding of the sample times (4 ulp of `t`). Consecutive
/// differences of the sample times `k T_s` wobble in their last bits; without this the
/// integrator, which caches its propagator for one step length, would rebuild it (three
/// 9x9 matrix exponentials, about 34 000 instructions) nearly every period. The joint's
/// time is still set to `t`, so the difference never accumulates.
pub fn steady_step(h: f64, last: f64, t: f64) -> f64 {
    if (h - last).abs() <= 4.0 * f64::EPSILON * t.abs() {
        last
    } else {
        h
    }
}

impl Emulated {
    /// A joint at rest in `cfg.initial`.
    pub fn new(cfg: EmulatedConfig) -> Result<Self, String> {
        cfg.params.validate()?;
        if !(cfg.noise_std >= 0.0 && cfg.noise_std.is_finite()) {
            return Err(format!("noise std must be >= 0, got {}", cfg.noise_std));
        }
        Ok(Emulated {
            state: cfg.initial,
            rng: Rng(cfg.seed),
            cfg,
            time: 0.0,
            u: 0.0,
            integrator: Integrator::new(),
            last_h: 0.0,
            started: false,
        })
    }

    /// The true joint state.
    pub fn state(&self) -> &JointState {
        &self.state
    }

    /// The current actually applied now (limit + disturbance).
    pub fn applied_current(&self) -> f64 {
        self.cfg
            .params
            .applied_current(self.u, self.cfg.disturbance.at(self.time))
    }
}

impl JointIo for Emulated {
    fn name(&self) -> String {
        "emulated".into()
    }

    fn start(&mut self) -> Result<(), IoError> {
        self.u = 0.0;
        self.started = true;
        Ok(())
    }

    fn read(&mut self, t: f64) -> Result<Reading, IoError> {
        let h = steady_step(t - self.time, self.last_h, t);
        if h > 0.0 {
            self.last_h = h;
            let i = self.applied_current();
            self.integrator
                .advance(&mut self.state, &self.cfg.params, i, h);
            self.time = t;
        }
        if !self.state.is_finite() {
            return Err(IoError("emulated joint state is not finite".into()));
        }
        let mut q = self.state.q_l;
        if self.cfg.noise_std > 0.0 {
            q += self.cfg.noise_std * self.rng.normal();
        }
        let c = self.cfg.encoder_counts;
        Ok(Reading {
            y: quantize(q, c),
            q_m: Some(self.state.q_m),
            q_l_true: Some(self.state.q_l),
            link_encoder: (c > 0).then(|| EncoderSample {
                channel: 0,
                counts: encoder_count(q, c),
                rad: quantize(q, c),
            }),
            motor_encoder: None,
        })
    }

    fn write(&mut self, u: f64) -> Result<(), IoError> {
        if !self.started {
            return Err(IoError("write before start".into()));
        }
        self.u = u;
        Ok(())
    }

    fn heartbeat(&mut self) -> Result<(), IoError> {
        Ok(())
    }

    fn stop(&mut self) -> StopReport {
        self.u = 0.0;
        self.started = false;
        StopReport {
            zeroed: true,
            zero_attempts: 1,
            ..StopReport::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> EmulatedConfig {
        EmulatedConfig {
            params: JointParams::quanser_2dsfj(),
            encoder_counts: 4096,
            noise_std: 0.0,
            seed: 1,
            disturbance: Disturbance::None,
            initial: JointState::default(),
        }
    }

    #[test]
    fn quantizes_and_moves_under_current() {
        let mut e = Emulated::new(cfg()).unwrap();
        e.start().unwrap();
        e.write(0.5).unwrap();
        let mut last = 0.0;
        for k in 1..=500 {
            last = e.read(k as f64 * 1e-3).unwrap().y;
        }
        assert!(last > 0.01, "{last}");
        let step = std::f64::consts::TAU / 4096.0;
        assert!(((last / step) - (last / step).round()).abs() < 1e-9);
        assert!(e.stop().zeroed);
    }

    #[test]
    fn a_steady_period_keeps_one_step_length() {
        // the differences of k * 1e-3 wobble in their last bits ...
        let steps: Vec<f64> = (1..20_000)
            .map(|k| k as f64 * 1e-3 - (k - 1) as f64 * 1e-3)
            .collect();
        assert!(steps.iter().any(|&h| h != 1e-3));
        // ... and steady_step keeps the first of them
        let mut last = 0.0;
        let mut distinct = std::collections::BTreeSet::new();
        for (k, &h) in steps.iter().enumerate() {
            last = steady_step(h, last, (k + 1) as f64 * 1e-3);
            distinct.insert(last.to_bits());
        }
        assert_eq!(distinct.len(), 1);
        // a real change of the step is taken
        assert_eq!(steady_step(2e-3, 1e-3, 5.0), 2e-3);
    }

    #[test]
    fn disturbances_parse() {
        assert_eq!("none".parse::<Disturbance>().unwrap(), Disturbance::None);
        assert_eq!("case2".parse::<Disturbance>().unwrap().at(0.0), 0.0);
        assert_eq!(
            "const:0.1".parse::<Disturbance>().unwrap(),
            Disturbance::Const(0.1)
        );
        assert!("sine:1".parse::<Disturbance>().is_err());
        // a huge frequency made 2 pi HZ t infinite: a NaN disturbance at t = 1e9
        assert!("sine:1:3e302".parse::<Disturbance>().is_err());
        assert!("sine:1:-3e302".parse::<Disturbance>().is_err());
        let d: Disturbance = "sine:1:1e6".parse().unwrap();
        assert!(d.at(1e9).is_finite());
    }
}
