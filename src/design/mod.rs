//! Design math: from a specification (nominal model, reference model, gains,
//! observer choice, sample period) to the discrete controller-observer, with
//! every check of the paper's assumptions run once, here.
//!
//! The controller is a sampled system: `y` is sampled, `u` is held between
//! samples. The observer is designed on the exact zero-order-hold model of the
//! augmented plant (poles `z = exp(s T_s)`), or, as the paper does, in
//! continuous time and emulated with an exact ZOH step; both pass the same
//! sampled-data stability check.

// The checks are written `!(x <= tol)` on purpose: a NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod checks;
pub mod error;
pub mod linalg;
pub mod model;
pub mod observer;
pub mod reference;
pub mod report;

use nalgebra::Complex;

pub use error::DesignError;
use linalg::Mat;
use model::StateSpace;

/// Largest state dimension `n` supported by the runtime controller.
pub const MAX_N: usize = 8;
/// Largest number of inputs `m`.
pub const MAX_M: usize = 4;
/// Largest number of outputs `p`.
pub const MAX_P: usize = 4;
/// Largest filter order `r`.
pub const MAX_R: usize = 4;

/// How the observer is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Discretization {
    /// Placed for the exact ZOH model of the augmented plant at `z = exp(s T_s)`.
    Discrete,
    /// The paper's continuous observer (poles `s`), emulated with an exact ZOH step
    /// (`y` and `u` held over the sample period).
    Continuous,
}

/// The observer part of a specification.
#[derive(Debug, Clone, PartialEq)]
pub enum ObserverSpec {
    /// Continuous-time design poles `s_i` (`n + m r` of them).
    Poles {
        /// The poles, closed under conjugation.
        poles: Vec<Complex<f64>>,
        /// Discrete design or emulated continuous observer.
        discretization: Discretization,
    },
    /// The paper's parameters `L` (n x 1) and `tau_1..tau_r` (eq. 37, 67), emulated.
    Paper {
        /// Output-injection gain of the state part.
        l: Vec<f64>,
        /// Filter coefficients.
        tau: Vec<f64>,
    },
    /// An explicit discrete observer gain `L_d` ((n + m r) x p) for the exact ZOH
    /// model of the augmented plant: `w+ = (Phi - L_d C_bar) w + Gamma u + L_d y`
    /// (the user's own tuning, e.g. a steady-state Kalman filter / LQE gain).
    DiscreteGain {
        /// `L_d`, (n + m r) x p.
        l_d: Mat,
    },
}

impl ObserverSpec {
    /// All `dim` poles at `-bandwidth` rad/s.
    pub fn bandwidth(bandwidth: f64, dim: usize, discretization: Discretization) -> Self {
        ObserverSpec::Poles {
            poles: vec![Complex::new(-bandwidth, 0.0); dim],
            discretization,
        }
    }
}

/// A complete, resolved design specification.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSpec {
    /// Nominal model `(A, B, C)`.
    pub plant: StateSpace,
    /// Reference model `A_m` (n x n), same state basis.
    pub a_m: Mat,
    /// Reference model `B_m` (n x m).
    pub b_m: Mat,
    /// Sliding gains `k_1..k_m` (k = diag).
    pub k: Vec<f64>,
    /// Sample period `T_s` (s).
    pub sample_period: f64,
    /// Filter order `r` (0 = Luenberger baseline).
    pub filter_order: usize,
    /// Observer design.
    pub observer: ObserverSpec,
    /// Lower saturation of each input.
    pub u_min: Vec<f64>,
    /// Upper saturation of each input.
    pub u_max: Vec<f64>,
    /// Initial state estimate `x_hat(0)`.
    pub x_hat_0: Vec<f64>,
}

/// The paper's continuous observer parameters for a design (eq. 37, 67).
#[derive(Debug, Clone, PartialEq)]
pub struct PaperParameters {
    /// `L` (n x p).
    pub l: Mat,
    /// `tau_1..tau_r` (single input and output only).
    pub tau: Option<Vec<f64>>,
    /// The full continuous augmented gain `L_bar`.
    pub l_bar: Mat,
}

/// The result of a successful design: everything the runtime needs, plus what the report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// The specification it came from.
    pub spec: DesignSpec,
    /// Matching gain `M` of eq. 9 (m x n).
    pub m_gain: Mat,
    /// Matching gain `N` of eq. 10 (m x m).
    pub n_gain: Mat,
    /// `(B^T B)^-1 k` (m x m), the sliding-variable gain of eq. 45.
    pub k_sigma: Mat,
    /// `(B^T B)^-1` (m x m): `k_sigma` is its columns scaled by `k` (for retuning `k`).
    pub btb_inv: Mat,
    /// The augmented model.
    pub augmented: observer::Augmented,
    /// Discrete augmented model `Phi` (exact ZOH).
    pub phi: Mat,
    /// Discrete augmented input matrix `Gamma`.
    pub gamma: Mat,
    /// Observer update `w+ = F w + G_u u + G_y y`: `F`.
    pub f: Mat,
    /// `G_u`.
    pub g_u: Mat,
    /// `G_y`.
    pub g_y: Mat,
    /// Discrete observer gain `L_d` (`F = Phi - L_d C_bar`), when designed discretely.
    pub l_discrete: Option<Mat>,
    /// The paper's continuous parameters (for the requested continuous poles), single output.
    pub paper: Option<PaperParameters>,
    /// Requested discrete observer poles (`exp(s T_s)`), empty for the paper-parameter input.
    pub requested_poles: Vec<Complex<f64>>,
    /// Achieved eigenvalues of the observer error dynamics (discrete).
    pub achieved_poles: Vec<Complex<f64>>,
    /// Worst relative pole error of the placement (0 when not a placement).
    pub pole_error: f64,
    /// Spectral radius of the nominal sampled-data closed loop.
    pub closed_loop_spectral_radius: f64,
    /// Reference model, discrete: `x_m+ = Phi_m x_m + Gamma_m u_m`.
    pub phi_m: Mat,
    /// `Gamma_m`.
    pub gamma_m: Mat,
    /// `B^T A_m` (m x n), for the `z_hat` update.
    pub bt_am: Mat,
    /// `B^T B_m` (m x m).
    pub bt_bm: Mat,
    /// Section 6 certificate of the discrete error dynamics.
    pub certificate: Option<checks::Certificate>,
    /// Section 6 certificate of the continuous observer (eq. 63), single output.
    pub continuous_certificate: Option<checks::Certificate>,
    /// Non-fatal remarks for the report.
    pub warnings: Vec<String>,
}

fn invalid(s: impl Into<String>) -> DesignError {
    DesignError::InvalidSpec(s.into())
}

/// The runtime's size limits on `n`, `m`, `p` and the filter order `r`, the first check
/// of [`design`]; [`Config::spec`](crate::config::Config::spec) makes it before it
/// builds anything from these sizes (`n + m r` observer poles, reference poles).
pub fn check_sizes(n: usize, m: usize, p: usize, filter_order: usize) -> Result<(), DesignError> {
    if n > MAX_N || m > MAX_M || p > MAX_P {
        return Err(invalid(format!(
            "dimensions n = {n}, m = {m}, p = {p} exceed the runtime limits n <= {MAX_N}, m <= {MAX_M}, p <= {MAX_P}"
        )));
    }
    if filter_order > MAX_R {
        return Err(invalid(format!(
            "filter_order must be 0..={MAX_R}, got {filter_order}"
        )));
    }
    Ok(())
}

fn validate(spec: &DesignSpec) -> Result<(), DesignError> {
    let (n, m, p) = (spec.plant.n(), spec.plant.m(), spec.plant.p());
    check_sizes(n, m, p, spec.filter_order)?;
    if !(spec.sample_period.is_finite() && spec.sample_period > 0.0) {
        return Err(invalid(format!(
            "sample_period must be finite and > 0, got {}",
            spec.sample_period
        )));
    }
    if spec.a_m.shape() != (n, n) || spec.b_m.shape() != (n, m) {
        return Err(invalid(format!(
            "A_m must be {n}x{n} and B_m {n}x{m}, got {:?} and {:?}",
            spec.a_m.shape(),
            spec.b_m.shape()
        )));
    }
    if spec
        .a_m
        .iter()
        .chain(spec.b_m.iter())
        .any(|v| !v.is_finite())
    {
        return Err(invalid("A_m and B_m must be finite"));
    }
    for (name, v) in [
        ("k", &spec.k),
        ("u_min", &spec.u_min),
        ("u_max", &spec.u_max),
    ] {
        if v.len() != m {
            return Err(invalid(format!(
                "{name} must have m = {m} entries, got {}",
                v.len()
            )));
        }
    }
    if spec.k.iter().any(|k| !(k.is_finite() && *k > 0.0)) {
        return Err(invalid(format!(
            "every sliding gain k must be finite and > 0, got {:?}",
            spec.k
        )));
    }
    for i in 0..m {
        let (lo, hi) = (spec.u_min[i], spec.u_max[i]);
        if lo.is_nan() || hi.is_nan() || lo >= hi {
            return Err(invalid(format!(
                "u_min[{}] = {lo} must be below u_max[{}] = {hi}",
                i + 1,
                i + 1
            )));
        }
    }
    if spec.x_hat_0.len() != n || spec.x_hat_0.iter().any(|v| !v.is_finite()) {
        return Err(invalid(format!("x_hat_0 must have n = {n} finite entries")));
    }
    let dim = n + m * spec.filter_order;
    match &spec.observer {
        ObserverSpec::Poles { poles, .. } => {
            if poles.len() != dim {
                return Err(invalid(format!(
                    "{} observer poles given, the augmented model has n + m r = {dim}",
                    poles.len()
                )));
            }
            if let Some(bad) = poles
                .iter()
                .find(|s| !(s.re.is_finite() && s.im.is_finite() && s.re < 0.0))
            {
                return Err(invalid(format!(
                    "observer pole {bad} must be finite with negative real part"
                )));
            }
            conjugate_closed(poles)?;
        }
        ObserverSpec::DiscreteGain { l_d } => {
            if l_d.shape() != (dim, p) {
                return Err(invalid(format!(
                    "L_d must be (n + m r) x p = {dim} x {p}, got {} x {}",
                    l_d.nrows(),
                    l_d.ncols()
                )));
            }
            if l_d.iter().any(|v| !v.is_finite()) {
                return Err(invalid("L_d must be finite"));
            }
        }
        ObserverSpec::Paper { l, tau } => {
            if m != 1 || p != 1 {
                return Err(invalid(
                    "the paper's (L, tau) parameters are defined for a single input and output",
                ));
            }
            if l.len() != n || l.iter().any(|v| !v.is_finite()) {
                return Err(invalid(format!("L must have n = {n} finite entries")));
            }
            if tau.len() != spec.filter_order {
                return Err(invalid(format!(
                    "tau must have filter_order = {} entries, got {}",
                    spec.filter_order,
                    tau.len()
                )));
            }
            if tau.iter().any(|t| !(t.is_finite() && *t > 0.0)) {
                return Err(DesignError::TauNotPositive { tau: tau.clone() });
            }
        }
    }
    Ok(())
}

/// Refuse a pole set that is not closed under complex conjugation (each complex pole
/// needs its conjugate, as many times as it appears itself).
fn conjugate_closed(poles: &[Complex<f64>]) -> Result<(), DesignError> {
    let mut used = vec![false; poles.len()];
    for i in 0..poles.len() {
        if used[i] {
            continue;
        }
        used[i] = true;
        let s = poles[i];
        let tol = 1e-9 * s.norm().max(1.0);
        if s.im.abs() <= 1e-12 * s.norm().max(1.0) {
            continue;
        }
        match (0..poles.len()).find(|&j| !used[j] && (poles[j] - s.conj()).norm() <= tol) {
            Some(j) => used[j] = true,
            None => {
                return Err(invalid(format!(
                    "observer pole {s} has no complex-conjugate partner {} (complex poles come in pairs)",
                    s.conj()
                )));
            }
        }
    }
    Ok(())
}

/// Run the design and every check; refuse with the first condition that fails.
pub fn design(spec: &DesignSpec) -> Result<Design, DesignError> {
    validate(spec)?;
    let plant = &spec.plant;
    let (n, m, p) = (plant.n(), plant.m(), plant.p());
    let r = spec.filter_order;
    let ts = spec.sample_period;
    let mut warnings = Vec::new();

    // Assumption 2 (i), (ii)
    let rank = linalg::controllable_dimension(&plant.a, &plant.b);
    if rank < n {
        return Err(DesignError::Uncontrollable { rank, n });
    }
    let rank = linalg::controllable_dimension(&plant.a.transpose(), &plant.c.transpose());
    if rank < n {
        return Err(DesignError::Unobservable { rank, n });
    }
    // B full column rank, matching conditions (9), (10)
    let (m_gain, n_gain) = reference::matching(plant, &spec.a_m, &spec.b_m)?;
    // Assumption 2 (iii)
    if r > 0 && p < m {
        return Err(DesignError::TooFewOutputs { m, p });
    }
    if p >= m {
        match checks::invariant_zeros(plant) {
            checks::ZeroStructure::Zeros(zeros) if zeros.is_empty() => {}
            checks::ZeroStructure::Zeros(zeros) => {
                return Err(DesignError::InvariantZeros { zeros });
            }
            checks::ZeroStructure::Degenerate => {
                return Err(DesignError::DegenerateSystemMatrix { full: n + m });
            }
        }
    }
    // augmented model and its observability
    let aug = observer::augment(plant, r);
    let dim = aug.a.nrows();
    let rank = linalg::controllable_dimension(&aug.a.transpose(), &aug.c.transpose());
    if rank < dim {
        return Err(DesignError::AugmentedUnobservable { rank, dim, r });
    }
    let (phi, gamma) = linalg::c2d_zoh(&aug.a, &aug.b, ts);

    // observer
    let continuous_poles: Option<Vec<Complex<f64>>> = match &spec.observer {
        ObserverSpec::Poles { poles, .. } => Some(poles.clone()),
        ObserverSpec::Paper { .. } | ObserverSpec::DiscreteGain { .. } => None,
    };
    let paper = if p == 1 {
        match &spec.observer {
            ObserverSpec::Paper { l, tau } => {
                let lm = Mat::from_column_slice(n, 1, l);
                let l_bar = observer::paper_gain(plant, &lm, tau);
                Some(PaperParameters {
                    l: lm,
                    tau: Some(tau.clone()),
                    l_bar,
                })
            }
            ObserverSpec::Poles { poles, .. } => {
                let l_bar = observer::place_observer(&aug.a, &aug.c, poles)
                    .map_err(placement_error(r, dim))?;
                let achieved = linalg::eigenvalues(&(&aug.a - &l_bar * &aug.c));
                let err = checks::pole_error(&achieved, poles);
                if !(err <= 1e-6) {
                    warnings.push(format!(
                        "continuous design (for the paper's parameters) achieved its poles only to {err:.2e}"
                    ));
                }
                let tau = if m == 1 {
                    observer::paper_parameters(plant, &l_bar, r).map(|(_, t)| t)
                } else {
                    None
                };
                Some(PaperParameters {
                    l: l_bar.view((0, 0), (n, 1)).into_owned(),
                    tau,
                    l_bar,
                })
            }
            // a discrete gain has no continuous twin
            ObserverSpec::DiscreteGain { .. } => None,
        }
    } else {
        None
    };

    let discretization = match &spec.observer {
        ObserverSpec::Poles { discretization, .. } => *discretization,
        ObserverSpec::Paper { .. } => Discretization::Continuous,
        ObserverSpec::DiscreteGain { .. } => Discretization::Discrete,
    };
    let (f, g_u, g_y, l_discrete, requested_poles, achieved_poles, pole_error) =
        match discretization {
            Discretization::Discrete
                if matches!(spec.observer, ObserverSpec::DiscreteGain { .. }) =>
            {
                let ObserverSpec::DiscreteGain { l_d } = &spec.observer else {
                    unreachable!("matched above")
                };
                let f = &phi - l_d * &aug.c;
                let achieved = linalg::eigenvalues(&f);
                let radius = achieved.iter().map(|z| z.norm()).fold(0.0, f64::max);
                if !(radius < 1.0) {
                    return Err(DesignError::ObserverUnstable {
                        spectral_radius: radius,
                    });
                }
                (
                    f,
                    gamma.clone(),
                    l_d.clone(),
                    Some(l_d.clone()),
                    Vec::new(),
                    achieved,
                    0.0,
                )
            }
            Discretization::Discrete => {
                let poles = continuous_poles.clone().unwrap_or_default();
                let zs: Vec<Complex<f64>> =
                    poles.iter().map(|s| linalg::exp_complex(s * ts)).collect();
                let l = if p == 1 {
                    observer::place_observer(&phi, &aug.c, &zs).map_err(placement_error(r, dim))?
                } else {
                    let alpha = zs.iter().map(|z| z.norm()).fold(0.0, f64::max);
                    observer::riccati_observer(&phi, &aug.c, alpha).ok_or_else(|| {
                        DesignError::Numerical(
                            "the observer Riccati equation did not converge".into(),
                        )
                    })?
                };
                let f = &phi - &l * &aug.c;
                let achieved = linalg::eigenvalues(&f);
                let err = if p == 1 {
                    checks::pole_error(&achieved, &zs)
                } else {
                    // Riccati design: every eigenvalue must lie within the requested radius
                    let alpha = zs.iter().map(|z| z.norm()).fold(0.0, f64::max);
                    let worst = achieved.iter().map(|z| z.norm()).fold(0.0, f64::max);
                    ((worst - alpha) / alpha).max(0.0)
                };
                if !(err <= 1e-6) {
                    return Err(DesignError::PolesNotAchieved {
                        relative_error: err,
                    });
                }
                (f, gamma.clone(), l.clone(), Some(l), zs, achieved, err)
            }
            Discretization::Continuous => {
                let pp = paper.as_ref().ok_or_else(|| {
                    invalid("the emulated continuous observer needs a single output (p = 1)")
                })?;
                if let Some(tau) = &pp.tau {
                    if tau.iter().any(|t| !(*t > 0.0)) {
                        return Err(DesignError::TauNotPositive { tau: tau.clone() });
                    }
                }
                let a_o = &aug.a - &pp.l_bar * &aug.c;
                let mut inputs = Mat::zeros(dim, m + p);
                inputs.view_mut((0, 0), (dim, m)).copy_from(&aug.b);
                inputs.view_mut((0, m), (dim, p)).copy_from(&pp.l_bar);
                let (f, g) = linalg::c2d_zoh(&a_o, &inputs, ts);
                let g_u = g.view((0, 0), (dim, m)).into_owned();
                let g_y = g.view((0, m), (dim, p)).into_owned();
                let achieved = linalg::eigenvalues(&f);
                let (req, err) = match &continuous_poles {
                    Some(poles) => {
                        let zs: Vec<Complex<f64>> =
                            poles.iter().map(|s| linalg::exp_complex(s * ts)).collect();
                        let err = checks::pole_error(&achieved, &zs);
                        if !(err <= 1e-6) {
                            return Err(DesignError::PolesNotAchieved {
                                relative_error: err,
                            });
                        }
                        (zs, err)
                    }
                    None => (Vec::new(), 0.0),
                };
                (f, g_u, g_y, None, req, achieved, err)
            }
        };
    if let Some(tau) = paper.as_ref().and_then(|pp| pp.tau.as_ref()) {
        if discretization == Discretization::Discrete && tau.iter().any(|t| !(*t > 0.0)) {
            warnings.push(format!(
                "the continuous twin of this design has non-positive filter coefficients tau = {tau:?}; the discrete design is unaffected"
            ));
        }
    }

    // sliding-mode law (45): u = M x_hat + N u_m - (B^T B)^-1 k sigma_hat - e_hat_1
    let btb = plant.b.transpose() * &plant.b;
    let btb_inv = btb.try_inverse().ok_or(DesignError::RankDeficientB)?;
    let k_sigma = &btb_inv * Mat::from_diagonal(&nalgebra::DVector::from_vec(spec.k.clone()));
    let bt_am = plant.b.transpose() * &spec.a_m;
    let bt_bm = plant.b.transpose() * &spec.b_m;
    let (phi_m, gamma_m) = linalg::c2d_zoh(&spec.a_m, &spec.b_m, ts);

    let mut d = Design {
        spec: spec.clone(),
        m_gain,
        n_gain,
        k_sigma,
        btb_inv,
        augmented: aug,
        phi,
        gamma,
        f,
        g_u,
        g_y,
        l_discrete,
        paper,
        requested_poles,
        achieved_poles,
        pole_error,
        closed_loop_spectral_radius: f64::NAN,
        phi_m,
        gamma_m,
        bt_am,
        bt_bm,
        certificate: None,
        continuous_certificate: None,
        warnings,
    };
    let rho = linalg::spectral_radius(&closed_loop_matrix(&d));
    d.closed_loop_spectral_radius = rho;
    if !(rho < 1.0) {
        return Err(DesignError::SampledDataUnstable {
            spectral_radius: rho,
        });
    }
    // Section 6 certificates
    let (_, g_e) = linalg::c2d_zoh(&d.augmented.a, &d.augmented.e, ts);
    d.certificate = checks::discrete_certificate(&d.f, &g_e);
    if let Some(pp) = &d.paper {
        let a_o = &d.augmented.a - &pp.l_bar * &d.augmented.c;
        if linalg::eigenvalues(&a_o).iter().all(|z| z.re < 0.0) {
            d.continuous_certificate = checks::continuous_certificate(&a_o, &d.augmented.e);
        }
    }
    Ok(d)
}

impl Design {
    /// The design of `spec`, a specification that differs from this design's own at most
    /// in the tunable parameters `k`, `u_min`, `u_max`: exactly what [`design`] returns
    /// for `spec` (the same value bit for bit, or the same refusal), computing again
    /// only what depends on them: the specification's checks, `k_sigma = (B^T B)^-1 k`
    /// of the sliding-mode law (45) and the sampled-data closed-loop check. The
    /// observer, the discretized models and the Section 6 certificates do not depend on
    /// `k` or the limits and are this design's. (The controller FMU checks a `k` tuned
    /// during a run with this.)
    pub fn retuned(&self, spec: &DesignSpec) -> Result<Design, DesignError> {
        debug_assert!(
            DesignSpec {
                k: self.spec.k.clone(),
                u_min: self.spec.u_min.clone(),
                u_max: self.spec.u_max.clone(),
                ..spec.clone()
            } == self.spec,
            "retuned: the specification differs in more than k, u_min, u_max"
        );
        validate(spec)?;
        let mut d = self.clone();
        d.spec = spec.clone();
        d.k_sigma = &d.btb_inv * Mat::from_diagonal(&nalgebra::DVector::from_vec(spec.k.clone()));
        let rho = linalg::spectral_radius(&closed_loop_matrix(&d));
        d.closed_loop_spectral_radius = rho;
        if !(rho < 1.0) {
            return Err(DesignError::SampledDataUnstable {
                spectral_radius: rho,
            });
        }
        Ok(d)
    }
}

fn placement_error(r: usize, dim: usize) -> impl Fn(linalg::PlacementError) -> DesignError {
    move |e| match e {
        linalg::PlacementError::Uncontrollable { rank, .. } => {
            DesignError::AugmentedUnobservable { rank, dim, r }
        }
        linalg::PlacementError::BadPoles(s) => DesignError::InvalidSpec(s),
    }
}

/// The nominal sampled-data closed loop: the exact ZOH model of `(A, B, C)` (no
/// perturbation), and this controller without saturation, on the state
/// `[x; w_hat; z_hat]`. Its spectral radius must be below 1.
pub fn closed_loop_matrix(d: &Design) -> Mat {
    let plant = &d.spec.plant;
    let (n, m) = (plant.n(), plant.m());
    let dim = d.f.nrows();
    let ts = d.spec.sample_period;
    let r = d.spec.filter_order;
    let (phi_p, gam_p) = linalg::c2d_zoh(&plant.a, &plant.b, ts);
    let total = n + dim + m;
    // u = Kw w + Kz z
    let mut u_row = Mat::zeros(m, total);
    let kx = &d.m_gain - &d.k_sigma * plant.b.transpose();
    u_row.view_mut((0, n), (m, n)).copy_from(&kx);
    if r > 0 {
        for i in 0..m {
            u_row[(i, n + n + i)] -= 1.0;
        }
    }
    u_row
        .view_mut((0, n + dim), (m, m))
        .copy_from(&(-&d.k_sigma));
    let mut t = Mat::zeros(total, total);
    // x+ = Phi_p x + Gamma_p u
    t.view_mut((0, 0), (n, n)).copy_from(&phi_p);
    // w+ = F w + G_u u + G_y C x
    t.view_mut((n, 0), (dim, n)).copy_from(&(&d.g_y * &plant.c));
    t.view_mut((n, n), (dim, dim)).copy_from(&d.f);
    let top = &gam_p * &u_row;
    let mid = &d.g_u * &u_row;
    let x_rows = t.view((0, 0), (n, total)).into_owned() + top;
    let w_rows = t.view((n, 0), (dim, total)).into_owned() + mid;
    // z+ = z - (T/2) B^T A_m (x_hat + x_hat+)   (u_m = 0)
    let mut sel_w = Mat::zeros(n, total);
    for i in 0..n {
        sel_w[(i, n + i)] = 1.0;
    }
    let xhat_next = w_rows.view((0, 0), (n, total)).into_owned();
    let mut z_rows = Mat::zeros(m, total);
    for i in 0..m {
        z_rows[(i, n + dim + i)] = 1.0;
    }
    z_rows -= &d.bt_am * (sel_w + xhat_next) * (ts / 2.0);
    let mut out = Mat::zeros(total, total);
    out.view_mut((0, 0), (n, total)).copy_from(&x_rows);
    out.view_mut((n, 0), (dim, total)).copy_from(&w_rows);
    out.view_mut((n + dim, 0), (m, total)).copy_from(&z_rows);
    out
}
