//! The flexible joint: parameters, state, equations of motion, the integrator,
//! the derived (phase-variable) outputs and the encoder model.
//!
//! # Equations
//!
//! A two-mass torsional system, motor and link coupled by a spring of stiffness
//! `K_s`, the link carrying a gravity-like load `MgL sin(q_l)`:
//!
//! ```text
//! link : J_l q_l'' = -D_l q_l' + K_s (q_m - q_l) - MgL sin(q_l)
//! motor: J_m q_m'' = -D_m q_m' - K_s (q_m - q_l) + K_t i
//! i    = clamp(u, -u_max, u_max) + d          (u_max = 0: no current limit)
//! ```
//!
//! `u` is the current command (A), `u_max` the amplifier limit, `d` an input
//! disturbance (A) added *after* the limit. The measured output is the link angle
//! `y = q_l`, seen through an incremental encoder ([`quantize`]).
//!
//! # Integrator
//!
//! Written as `x' = A x + B i + e_2 g(q_l)` with `x = [q_l, q_l', q_m, q_m']` and the
//! only nonlinearity `g = -(MgL/J_l) sin(q_l)` entering the link-velocity row.
//! The linear part is propagated exactly (matrix exponential), so the stiff motor
//! pole of the paper's Table 1 set (-4831.5 rad/s) costs nothing in stability or
//! accuracy. `g` is replaced over each substep by the cubic interpolating it at the
//! four Gauss-Lobatto nodes `c = 0, (5 -/+ sqrt 5)/10, 1`, and the variation-of-
//! constants integral of that cubic is again exact (one augmented matrix exponential
//! per node, cached per step size: see [`Propagator`]). The node values are implicit
//! (they depend on `q_l` at the nodes) and are found by fixed-point iteration, which
//! contracts by about `(MgL/J_l) h^2 / 2 ~ 5e-7` per sweep at `h = 1 ms`.
//! So the only approximation is the cubic interpolation of the slowly varying,
//! bounded term `g`: its local error is `O(h^5 g'''')` in the velocity. With
//! `MgL = 0` the scheme is exact up to rounding for any step.
//!
//! Substeps are `h_sub = h / n` with the smallest `n` such that
//! `h_sub <= min(MAX_SUBSTEP, 0.01 / omega_l)`, `omega_l = sqrt((K_s + |MgL|)/J_l)`.

// QUANSER_2DSFJ and PAPER_TABLE1: the `[plant]` tables of configs/*.toml; QUANSER_2DSFJ_U_MAX:
// `[controller] u_max` of configs/quanser-2dsfj.toml (build.rs).
include!(concat!(env!("OUT_DIR"), "/parameter_sets.rs"));

/// Largest substep of the integrator (s); longer communication steps are split.
pub const MAX_SUBSTEP: f64 = 1e-3;

/// Physical parameters of the joint (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointParams {
    /// Torque constant at the joint, `K_t` (N m/A).
    pub k_t: f64,
    /// Joint stiffness, `K_s` (N m/rad).
    pub k_s: f64,
    /// Motor-side inertia, `J_m` (kg m^2).
    pub j_m: f64,
    /// Motor-side viscous damping, `D_m` (N m s/rad).
    pub d_m: f64,
    /// Link inertia, `J_l` (kg m^2).
    pub j_l: f64,
    /// Link viscous damping, `D_l` (N m s/rad).
    pub d_l: f64,
    /// Gravity load amplitude, `MgL` (N m): link torque `-MgL sin(q_l)`.
    pub mgl: f64,
    /// Amplifier current limit (A); `0` (or `+inf`) means no limit.
    pub u_max: f64,
}

impl Default for JointParams {
    fn default() -> Self {
        Self::quanser_2dsfj()
    }
}

impl JointParams {
    /// Names accepted by [`JointParams::by_name`].
    pub const SET_NAMES: [&'static str; 2] = ["quanser-2dsfj", "paper-table1"];

    /// The set of six physical values (`[K_t, K_s, J_m, D_m, J_l, D_l]`, the `[plant]`
    /// table of a shipped configuration) with the gravity load of the paper's `-sin x1`
    /// term of (73): `MgL / J_l = 1 s^-2`, i.e. `MgL = J_l`.
    const fn from_set(v: [f64; 6], u_max: f64) -> Self {
        Self {
            k_t: v[0],
            k_s: v[1],
            j_m: v[2],
            d_m: v[3],
            j_l: v[4],
            d_l: v[5],
            mgl: v[4],
            u_max,
        }
    }

    /// `"quanser-2dsfj"` (the default): stage 1 of a Quanser 2-DOF serial flexible
    /// joint, the `[plant]` values of `configs/quanser-2dsfj.toml` (where they come from:
    /// README, "The two parameter sets"), `MgL = J_l`, and the amplifier's 0.94 A
    /// current limit (read from the configuration's `[controller] u_max`, which bounds
    /// the controller's output by the same limit). Linear poles 0, -1.17 +/- 6.28j,
    /// -68.6 rad/s.
    pub const fn quanser_2dsfj() -> Self {
        Self::from_set(QUANSER_2DSFJ, QUANSER_2DSFJ_U_MAX)
    }

    /// `"paper-table1"`: the paper's Table 1 as printed, the `[plant]` values of
    /// `configs/paper-table1.toml` (J11 -> `J_m`, B11 -> `D_m`, J12 -> `J_l`,
    /// B12 -> `D_l`, Ks1, Kt1), `MgL = J_l`, no current limit. The set is stiff: linear
    /// poles 0, -1.15 +/- 6.20j, -4831.5 rad/s.
    pub const fn paper_table1() -> Self {
        Self::from_set(PAPER_TABLE1, 0.0)
    }

    /// A named set (`"quanser-2dsfj"` or `"paper-table1"`).
    pub fn by_name(name: &str) -> Option<Self> {
        match name {
            "quanser-2dsfj" => Some(Self::quanser_2dsfj()),
            "paper-table1" => Some(Self::paper_table1()),
            _ => None,
        }
    }

    /// Check physical consistency: finite values, `J_m, J_l, K_s > 0`,
    /// `D_m, D_l >= 0`, `u_max >= 0` (`0` or `+inf` = no limit).
    pub fn validate(&self) -> Result<(), String> {
        let finite = [
            ("K_t", self.k_t),
            ("K_s", self.k_s),
            ("J_m", self.j_m),
            ("D_m", self.d_m),
            ("J_l", self.j_l),
            ("D_l", self.d_l),
            ("MgL", self.mgl),
        ];
        for (name, v) in finite {
            if !v.is_finite() {
                return Err(format!("{name} must be finite (got {v})"));
            }
        }
        for (name, v) in [("J_m", self.j_m), ("J_l", self.j_l), ("K_s", self.k_s)] {
            if v <= 0.0 {
                return Err(format!("{name} must be > 0 (got {v})"));
            }
        }
        for (name, v) in [("D_m", self.d_m), ("D_l", self.d_l)] {
            if v < 0.0 {
                return Err(format!("{name} must be >= 0 (got {v})"));
            }
        }
        if self.u_max.is_nan() || self.u_max < 0.0 {
            return Err(format!(
                "u_max must be >= 0 (0 = no current limit) (got {})",
                self.u_max
            ));
        }
        Ok(())
    }

    /// The current limit, `None` when `u_max` is `0` or infinite.
    pub fn current_limit(&self) -> Option<f64> {
        (self.u_max > 0.0 && self.u_max.is_finite()).then_some(self.u_max)
    }

    /// The current actually applied: `clamp(u, -u_max, u_max) + d`.
    pub fn applied_current(&self, u: f64, d: f64) -> f64 {
        match self.current_limit() {
            Some(m) => u.clamp(-m, m) + d,
            None => u + d,
        }
    }

    /// The linear part `x' = A x + B i` (without the `MgL sin(q_l)` term),
    /// `x = [q_l, q_l', q_m, q_m']`.
    pub fn linear_part(&self) -> ([[f64; 4]; 4], [f64; 4]) {
        let (kl, km) = (self.k_s / self.j_l, self.k_s / self.j_m);
        let a = [
            [0.0, 1.0, 0.0, 0.0],
            [-kl, -self.d_l / self.j_l, kl, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [km, 0.0, -km, -self.d_m / self.j_m],
        ];
        (a, [0.0, 0.0, 0.0, self.k_t / self.j_m])
    }

    /// Phase-variable form of the linear part (no `MgL` term):
    /// `y'''' = -a[0] y - a[1] y' - a[2] y'' - a[3] y''' + b i`, returns `(a, b)`.
    /// `a[0] = 0`, `a[1] = K_s (D_l + D_m) / (J_l J_m)`,
    /// `a[2] = (K_s (J_l + J_m) + D_l D_m) / (J_l J_m)`, `a[3] = D_l/J_l + D_m/J_m`,
    /// `b = K_s K_t / (J_l J_m)`. With [`link_derivatives`] the true lumped
    /// perturbation is `dz4 - (-a . z + b i)`.
    pub fn phase_variable_model(&self) -> ([f64; 4], f64) {
        let jj = self.j_l * self.j_m;
        let a = [
            0.0,
            self.k_s * (self.d_l + self.d_m) / jj,
            (self.k_s * (self.j_l + self.j_m) + self.d_l * self.d_m) / jj,
            self.d_l / self.j_l + self.d_m / self.j_m,
        ];
        (a, self.k_s * self.k_t / jj)
    }
}

/// The joint state `x = [q_l, q_l', q_m, q_m']` (rad, rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// Link angle `q_l` (rad).
    pub q_l: f64,
    /// Link velocity `q_l'` (rad/s).
    pub dq_l: f64,
    /// Motor angle at the joint side `q_m` (rad).
    pub q_m: f64,
    /// Motor velocity `q_m'` (rad/s).
    pub dq_m: f64,
}

impl JointState {
    /// `[q_l, q_l', q_m, q_m']`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.q_l, self.dq_l, self.q_m, self.dq_m]
    }

    /// From `[q_l, q_l', q_m, q_m']`.
    pub fn from_array(x: [f64; 4]) -> Self {
        Self {
            q_l: x[0],
            dq_l: x[1],
            q_m: x[2],
            dq_m: x[3],
        }
    }

    /// Whether all four components are finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }

    /// Total mechanical energy
    /// `J_l q_l'^2/2 + J_m q_m'^2/2 + K_s (q_m - q_l)^2/2 + MgL (1 - cos q_l)`;
    /// its rate is `-D_l q_l'^2 - D_m q_m'^2 + K_t i q_m'`.
    pub fn energy(&self, p: &JointParams) -> f64 {
        let defl = self.q_m - self.q_l;
        0.5 * p.j_l * self.dq_l * self.dq_l
            + 0.5 * p.j_m * self.dq_m * self.dq_m
            + 0.5 * p.k_s * defl * defl
            + p.mgl * (1.0 - libm::cos(self.q_l))
    }
}

/// The right-hand side `x'` of the equations of motion for the applied current `i`.
pub fn rhs(p: &JointParams, x: &JointState, current: f64) -> JointState {
    let defl = x.q_m - x.q_l;
    JointState {
        q_l: x.dq_l,
        dq_l: (-p.d_l * x.dq_l + p.k_s * defl - p.mgl * libm::sin(x.q_l)) / p.j_l,
        q_m: x.dq_m,
        dq_m: (-p.d_m * x.dq_m - p.k_s * defl + p.k_t * current) / p.j_m,
    }
}

/// Exact derivatives of the output `y = q_l`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkDerivatives {
    /// `z = [y, y', y'', y''']`.
    pub z: [f64; 4],
    /// `y''''`, which depends on the applied current through `q_m''`.
    pub dz4: f64,
}

/// `z = [y, y', y'', y''']` and `y''''` from the state and the applied current:
///
/// ```text
/// y''   = (-D_l q_l' + K_s (q_m - q_l) - MgL sin q_l) / J_l
/// y'''  = (-D_l y'' + K_s (q_m' - q_l') - MgL cos(q_l) q_l') / J_l
/// q_m'' = (-D_m q_m' - K_s (q_m - q_l) + K_t i) / J_m
/// y'''' = (-D_l y''' + K_s (q_m'' - y'') - MgL (cos(q_l) y'' - sin(q_l) q_l'^2)) / J_l
/// ```
pub fn link_derivatives(p: &JointParams, x: &JointState, current: f64) -> LinkDerivatives {
    let (s, c) = (libm::sin(x.q_l), libm::cos(x.q_l));
    let defl = x.q_m - x.q_l;
    let a_l = (-p.d_l * x.dq_l + p.k_s * defl - p.mgl * s) / p.j_l;
    let a_m = (-p.d_m * x.dq_m - p.k_s * defl + p.k_t * current) / p.j_m;
    let j_l = (-p.d_l * a_l + p.k_s * (x.dq_m - x.dq_l) - p.mgl * c * x.dq_l) / p.j_l;
    let dz4 =
        (-p.d_l * j_l + p.k_s * (a_m - a_l) - p.mgl * (c * a_l - s * x.dq_l * x.dq_l)) / p.j_l;
    LinkDerivatives {
        z: [x.q_l, x.dq_l, a_l, j_l],
        dz4,
    }
}

/// The encoder count of a quadrature counter reset at `q_l = 0`, with `counts`
/// edges per revolution: `floor(q / (2 pi / counts))` (the counter reports the
/// last edge passed, so the reading never exceeds the true angle). `counts = 0`
/// is not an encoder (returns 0). This is [`encoder_count_at_phase`] with phase 0.
pub fn encoder_count(q: f64, counts: u32) -> i64 {
    encoder_count_at_phase(q, counts, 0.0)
}

/// The encoder count of a quadrature counter reset at `q_l = 0` when the reset
/// position lies `phase` counts (`0 <= phase < 1`) past the last count edge:
/// the edges sit at `q = (k - phase) delta`, `delta = 2 pi / counts`, and the
/// count is `k = floor(q / delta + phase)`, the last edge passed. The reading is
/// 0 at the reset for every phase; its mean bias over `q` is
/// `(phase - 1/2) delta`, so averaged over a phase uniform in `[0, 1)` it is
/// zero. `counts = 0` is not an encoder (returns 0). The caller keeps `phase`
/// in `[0, 1)` (the FMU refuses other values).
pub fn encoder_count_at_phase(q: f64, counts: u32, phase: f64) -> i64 {
    if counts == 0 || !q.is_finite() {
        return 0;
    }
    let step = std::f64::consts::TAU / f64::from(counts);
    let edge = |k: f64| (k - phase) * step;
    let mut k = (q / step + phase).floor();
    // Make `edge(k) <= q < edge(k + 1)` hold exactly in floating point.
    if edge(k) > q {
        k -= 1.0;
    } else if edge(k + 1.0) <= q {
        k += 1.0;
    }
    k as i64
}

/// The angle the encoder reports: `floor(q / delta) * delta`, `delta = 2 pi / counts`
/// (floor, as a quadrature counter reset at `q = 0` counts; mean bias `-delta/2`).
/// `counts = 0` means an ideal sensor: returns `q`. The result is exactly
/// `k as f64 * delta` with `k * delta <= q < (k + 1) * delta` in floating point.
/// This is [`quantize_at_phase`] with phase 0.
pub fn quantize(q: f64, counts: u32) -> f64 {
    quantize_at_phase(q, counts, 0.0)
}

/// The angle an encoder with its reset `phase` counts past an edge reports:
/// `floor(q / delta + phase) * delta` ([`encoder_count_at_phase`] times `delta`),
/// so the reading changes when `q` crosses `(k - phase) delta`. `counts = 0`
/// means an ideal sensor: returns `q`.
pub fn quantize_at_phase(q: f64, counts: u32, phase: f64) -> f64 {
    if counts == 0 || !q.is_finite() {
        return q;
    }
    let step = std::f64::consts::TAU / f64::from(counts);
    encoder_count_at_phase(q, counts, phase) as f64 * step
}

/// The substep count and length used for a communication step `h`.
pub fn substeps(p: &JointParams, h: f64) -> (u32, f64) {
    let omega = ((p.k_s + p.mgl.abs()) / p.j_l).sqrt();
    let mut h_max = MAX_SUBSTEP;
    if omega.is_finite() && omega > 0.0 {
        h_max = h_max.min(0.01 / omega);
    }
    // A tiny relative slack so that h = 1e-3 (+ rounding) is one substep, not two.
    let n = ((h / h_max) * (1.0 - 1e-12)).ceil().max(1.0);
    let n = if n.is_finite() && n < 1e9 {
        n as u32
    } else {
        1_000_000_000
    };
    (n, h / f64::from(n))
}

const NA: usize = 9; // augmented size: 4 states, 1 current, 4 polynomial coefficients
type Mat<const N: usize> = [[f64; N]; N];

fn mat_mul<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            if aik != 0.0 {
                for j in 0..N {
                    c[i][j] += aik * b[k][j];
                }
            }
        }
    }
    c
}

fn one_norm<const N: usize>(a: &Mat<N>) -> f64 {
    (0..N)
        .map(|j| (0..N).map(|i| a[i][j].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

fn identity<const N: usize>() -> Mat<N> {
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

/// `exp(A) - I` by scaling and squaring with a Taylor series
/// (`||A/2^s||_1 <= 1/2`, summed to below 1e-20 relative). Keeping the identity
/// out (squaring as `S <- 2 S + S^2`) makes the increment `(e^{Ah} - I) x`
/// accurate relative to itself rather than to `x`, which matters for the slow,
/// nearly-integrating modes (no drift of equilibria by rounding).
fn expm_minus_identity<const N: usize>(a: &Mat<N>) -> Mat<N> {
    let norm = one_norm(a);
    let mut s = 0u32;
    let mut scale = 1.0;
    while norm * scale > 0.5 && s < 1000 {
        scale *= 0.5;
        s += 1;
    }
    let mut x = *a;
    x.iter_mut().flatten().for_each(|v| *v *= scale);
    let mut sum = x;
    let mut term = x;
    for k in 2..=40 {
        term = mat_mul(&term, &x);
        let inv_k = 1.0 / f64::from(k);
        term.iter_mut().flatten().for_each(|v| *v *= inv_k);
        for (srow, trow) in sum.iter_mut().zip(term.iter()) {
            for (sv, tv) in srow.iter_mut().zip(trow.iter()) {
                *sv += tv;
            }
        }
        if one_norm(&term) <= 1e-20 * one_norm(&sum) {
            break;
        }
    }
    for _ in 0..s {
        let sq = mat_mul(&sum, &sum);
        for (srow, qrow) in sum.iter_mut().zip(sq.iter()) {
            for (sv, qv) in srow.iter_mut().zip(qrow.iter()) {
                *sv = 2.0 * *sv + qv;
            }
        }
    }
    sum
}

/// Inverse of a small well-conditioned matrix (Gauss-Jordan, partial pivoting).
fn invert<const N: usize>(a: &Mat<N>) -> Mat<N> {
    let mut m = *a;
    let mut inv = identity::<N>();
    for col in 0..N {
        let piv = (col..N)
            .max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))
            .unwrap_or(col);
        m.swap(col, piv);
        inv.swap(col, piv);
        let d = 1.0 / m[col][col];
        for j in 0..N {
            m[col][j] *= d;
            inv[col][j] *= d;
        }
        for i in 0..N {
            if i != col {
                let f = m[i][col];
                if f != 0.0 {
                    for j in 0..N {
                        m[i][j] -= f * m[col][j];
                        inv[i][j] -= f * inv[col][j];
                    }
                }
            }
        }
    }
    inv
}

/// Gauss-Lobatto nodes on [0, 1] (4 points).
fn lobatto_nodes() -> [f64; 4] {
    let r = 5f64.sqrt();
    [0.0, (5.0 - r) / 10.0, (5.0 + r) / 10.0, 1.0]
}

fn dot4(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
}

/// A one-substep propagator for fixed parameters and substep `h`: the exact
/// linear maps and the interpolated-nonlinearity maps at the interior nodes
/// and at the end of the step. Built once per `(params, h)` (three 9x9 matrix
/// exponentials); stepping is a few 4x4 products, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Propagator {
    params: JointParams,
    h: f64,
    /// `MgL / J_l`.
    lg: f64,
    /// Node fractions `c_1, c_2` of the interior nodes (for the initial guess).
    c_mid: [f64; 2],
    /// Row `q_l` of `e^{A c_j h} - I` at the interior nodes.
    mid_phi: [[f64; 4]; 2],
    /// `q_l` response to a unit current at the interior nodes.
    mid_beta: [f64; 2],
    /// `q_l` response to the four node values of `g` at the interior nodes.
    mid_gamma: [[f64; 4]; 2],
    /// `e^{A h} - I`.
    end_phi: [[f64; 4]; 4],
    /// Response to a unit current at the end.
    end_beta: [f64; 4],
    /// Response to the four node values of `g` at the end (rows = states).
    end_gamma: [[f64; 4]; 4],
}

impl Propagator {
    /// Build the propagator for one substep of length `h > 0` (not split further).
    ///
    /// # Panics
    /// If `h` is not finite and positive.
    pub fn new(params: &JointParams, h: f64) -> Self {
        assert!(h.is_finite() && h > 0.0, "substep must be > 0, got {h}");
        let (a, b) = params.linear_part();
        let c = lobatto_nodes();
        // Basis sigma^m / m!, sigma = s / h: node values g_j = sum_m b_m c_j^m / m!.
        let mut v = [[0.0; 4]; 4];
        for (j, row) in v.iter_mut().enumerate() {
            let mut fact = 1.0;
            for (m, e) in row.iter_mut().enumerate() {
                if m > 0 {
                    fact *= m as f64;
                }
                *e = c[j].powi(m as i32) / fact;
            }
        }
        let vinv = invert(&v);
        let mut m_aug = [[0.0; NA]; NA];
        for i in 0..4 {
            m_aug[i][..4].copy_from_slice(&a[i]);
            m_aug[i][4] = b[i];
        }
        m_aug[1][5] = 1.0; // g enters the link-velocity row
        for k in 5..8 {
            m_aug[k][k + 1] = 1.0 / h;
        }
        let blocks = |tau: f64| {
            let mut mt = m_aug;
            mt.iter_mut().flatten().for_each(|e| *e *= tau);
            let e = expm_minus_identity(&mt);
            let mut phi = [[0.0; 4]; 4];
            let mut beta = [0.0; 4];
            let mut gamma = [[0.0; 4]; 4];
            for i in 0..4 {
                phi[i].copy_from_slice(&e[i][..4]);
                beta[i] = e[i][4];
                for j in 0..4 {
                    gamma[i][j] = (0..4).map(|m| e[i][5 + m] * vinv[m][j]).sum();
                }
            }
            (phi, beta, gamma)
        };
        let (p1, b1, g1) = blocks(c[1] * h);
        let (p2, b2, g2) = blocks(c[2] * h);
        let (pe, be, ge) = blocks(h);
        Self {
            params: *params,
            h,
            lg: params.mgl / params.j_l,
            c_mid: [c[1], c[2]],
            mid_phi: [p1[0], p2[0]],
            mid_beta: [b1[0], b2[0]],
            mid_gamma: [g1[0], g2[0]],
            end_phi: pe,
            end_beta: be,
            end_gamma: ge,
        }
    }

    /// The substep length this propagator was built for.
    pub fn h(&self) -> f64 {
        self.h
    }

    /// The parameters this propagator was built for.
    pub fn params(&self) -> &JointParams {
        &self.params
    }

    /// Advance `state` by one substep `h` with the applied current held constant.
    pub fn step(&self, state: &mut JointState, current: f64) {
        self.step_memo(state, current, &mut SinMemo::default());
    }

    /// [`Propagator::step`] with a [`SinMemo`] carried from step to step: the same
    /// result bit for bit, with fewer `sin` calls.
    ///
    /// `sin` is a pure function of its argument's bits, so two shortcuts change no
    /// result: (1) a sweep of the fixed-point iteration whose three node angles are
    /// bit-identical to those the current node values `g_1..g_3` were computed from
    /// would compute the same `g` again (difference 0, the iteration stops), so it stops
    /// without calling `sin`; (2) `g_0 = -(MgL/J_l) sin(q_l)` at the start of a substep
    /// takes `sin(q_l)` from the memo when the previous substep's last sweep already
    /// evaluated `sin` at exactly that angle (its end node).
    pub fn step_memo(&self, state: &mut JointState, current: f64, memo: &mut SinMemo) {
        let x0 = state.to_array();
        let mut g = [0.0; 4];
        if self.lg != 0.0 {
            // Initial guess: second-order Taylor expansion of q_l.
            let acc = rhs(&self.params, state, current).dq_l;
            let q_at = |c: f64| {
                let t = c * self.h;
                x0[0] + t * (x0[1] + 0.5 * t * acc)
            };
            // the angles g[1..4] were last evaluated at
            let mut args = [q_at(self.c_mid[0]), q_at(self.c_mid[1]), q_at(1.0)];
            g[0] = -self.lg * memo.sin(x0[0]);
            g[1] = -self.lg * node_sin(args[0]);
            g[2] = -self.lg * node_sin(args[1]);
            g[3] = -self.lg * node_sin(args[2]);
            let tol = 4.0 * f64::EPSILON * self.lg.abs();
            for _ in 0..30 {
                let q1 = x0[0]
                    + dot4(&self.mid_phi[0], &x0)
                    + self.mid_beta[0] * current
                    + dot4(&self.mid_gamma[0], &g);
                let q2 = x0[0]
                    + dot4(&self.mid_phi[1], &x0)
                    + self.mid_beta[1] * current
                    + dot4(&self.mid_gamma[1], &g);
                let q3 = x0[0]
                    + dot4(&self.end_phi[0], &x0)
                    + self.end_beta[0] * current
                    + dot4(&self.end_gamma[0], &g);
                let q = [q1, q2, q3];
                // Shortcut (1): the same angles give the same node values, bit for
                // bit, so this sweep's difference would be exactly 0 (finite values).
                if q.iter().zip(&args).all(|(a, b)| a.to_bits() == b.to_bits())
                    && g[1..].iter().all(|v| v.is_finite())
                {
                    break;
                }
                let s3 = node_sin(q3);
                let n1 = -self.lg * node_sin(q1);
                let n2 = -self.lg * node_sin(q2);
                let n3 = -self.lg * s3;
                memo.put(q3, s3);
                let diff = (n1 - g[1])
                    .abs()
                    .max((n2 - g[2]).abs())
                    .max((n3 - g[3]).abs());
                g[1] = n1;
                g[2] = n2;
                g[3] = n3;
                args = q;
                if diff <= tol {
                    break;
                }
            }
        }
        let mut x = [0.0; 4];
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = x0[i]
                + (dot4(&self.end_phi[i], &x0)
                    + self.end_beta[i] * current
                    + dot4(&self.end_gamma[i], &g));
        }
        *state = JointState::from_array(x);
    }
}

/// `x.sin()` (in unit tests also counted, to show what the shortcuts save).
#[inline(always)]
fn node_sin(x: f64) -> f64 {
    #[cfg(test)]
    tests::SIN_CALLS.with(|c| c.set(c.get() + 1));
    libm::sin(x)
}

/// The last `sin` the integrator evaluated, by the exact bits of its argument: a
/// cache, never a change of result (a hit returns what `sin` returned for the same
/// argument). See [`Propagator::step_memo`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SinMemo {
    entry: Option<(u64, f64)>,
}

impl SinMemo {
    /// `x.sin()`, from the memo when its argument has exactly the bits of `x`.
    #[inline]
    pub fn sin(&self, x: f64) -> f64 {
        match self.entry {
            Some((bits, s)) if bits == x.to_bits() => s,
            _ => node_sin(x),
        }
    }

    /// Remember `s = x.sin()`.
    #[inline]
    pub fn put(&mut self, x: f64, s: f64) {
        self.entry = Some((x.to_bits(), s));
    }
}

/// An integrator that caches its [`Propagator`] for the last `(params, substep)`.
/// This is what the FMU uses; a fixed communication step rebuilds nothing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Integrator {
    cache: Option<Propagator>,
    memo: SinMemo,
}

impl Integrator {
    /// A fresh integrator (empty cache).
    pub fn new() -> Self {
        Self {
            cache: None,
            memo: SinMemo::default(),
        }
    }

    /// Advance `state` by `h` (split into [`substeps`]) with the applied `current`
    /// held constant. `h <= 0` or non-finite does nothing.
    pub fn advance(&mut self, state: &mut JointState, params: &JointParams, current: f64, h: f64) {
        if !(h.is_finite() && h > 0.0) {
            return;
        }
        let (n, h_sub) = substeps(params, h);
        let prop = match &self.cache {
            Some(p) if p.h == h_sub && p.params == *params => p,
            _ => self.cache.insert(Propagator::new(params, h_sub)),
        };
        for _ in 0..n {
            prop.step_memo(state, current, &mut self.memo);
        }
    }
}

/// Advance `state` by `h` with the applied `current` held constant (uncached:
/// builds a [`Propagator`] each call; use an [`Integrator`] in a loop).
pub fn advance(state: &mut JointState, params: &JointParams, current: f64, h: f64) {
    Integrator::new().advance(state, params, current, h);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    thread_local! {
        /// `sin` calls of [`node_sin`] on this thread.
        pub(super) static SIN_CALLS: Cell<u32> = const { Cell::new(0) };
    }

    /// The substep as it was before the `sin` shortcuts of [`Propagator::step_memo`]:
    /// every sweep evaluates `sin` at its three node angles, `g_0` always calls `sin`.
    /// Returns the new state and the number of `sin` calls.
    fn plain_step(p: &Propagator, state: &JointState, current: f64) -> (JointState, u32) {
        let x0 = state.to_array();
        let mut g = [0.0; 4];
        let mut calls = 0;
        let mut sin = |x: f64| {
            calls += 1;
            libm::sin(x)
        };
        if p.lg != 0.0 {
            let acc = rhs(&p.params, state, current).dq_l;
            let q_at = |c: f64| {
                let t = c * p.h;
                x0[0] + t * (x0[1] + 0.5 * t * acc)
            };
            g[0] = -p.lg * sin(x0[0]);
            g[1] = -p.lg * sin(q_at(p.c_mid[0]));
            g[2] = -p.lg * sin(q_at(p.c_mid[1]));
            g[3] = -p.lg * sin(q_at(1.0));
            let tol = 4.0 * f64::EPSILON * p.lg.abs();
            for _ in 0..30 {
                let q1 = x0[0]
                    + dot4(&p.mid_phi[0], &x0)
                    + p.mid_beta[0] * current
                    + dot4(&p.mid_gamma[0], &g);
                let q2 = x0[0]
                    + dot4(&p.mid_phi[1], &x0)
                    + p.mid_beta[1] * current
                    + dot4(&p.mid_gamma[1], &g);
                let q3 = x0[0]
                    + dot4(&p.end_phi[0], &x0)
                    + p.end_beta[0] * current
                    + dot4(&p.end_gamma[0], &g);
                let n1 = -p.lg * sin(q1);
                let n2 = -p.lg * sin(q2);
                let n3 = -p.lg * sin(q3);
                let diff = (n1 - g[1])
                    .abs()
                    .max((n2 - g[2]).abs())
                    .max((n3 - g[3]).abs());
                g = [g[0], n1, n2, n3];
                if diff <= tol {
                    break;
                }
            }
        }
        let mut x = [0.0; 4];
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = x0[i]
                + (dot4(&p.end_phi[i], &x0) + p.end_beta[i] * current + dot4(&p.end_gamma[i], &g));
        }
        (JointState::from_array(x), calls)
    }

    /// A deterministic pseudo-random sequence in [0, 1) (no dependency needed).
    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn sin_shortcuts_change_no_bit_and_save_calls() {
        let mut seed = 7;
        for (params, h) in [
            (JointParams::quanser_2dsfj(), 1e-3),
            (JointParams::paper_table1(), 1e-3),
            (
                JointParams {
                    mgl: 40.0 * JointParams::quanser_2dsfj().j_l,
                    ..JointParams::quanser_2dsfj()
                },
                1e-3,
            ),
            (JointParams::quanser_2dsfj(), 3.7e-4),
        ] {
            let (n, h_sub) = substeps(&params, h);
            let prop = Propagator::new(&params, h_sub);
            let mut plain = JointState {
                q_l: 0.3,
                ..JointState::default()
            };
            let mut fast = plain;
            let mut memo = SinMemo::default();
            let (mut plain_calls, mut fast_calls) = (0u32, 0u32);
            for k in 0..20_000 {
                // a square-wave current with noise: the closed loop's kind of input
                let current = if (k / 1500) % 2 == 0 { 0.6 } else { -0.6 } + 0.2 * lcg(&mut seed);
                for _ in 0..n {
                    let (next, c) = plain_step(&prop, &plain, current);
                    plain = next;
                    plain_calls += c;
                    let c0 = SIN_CALLS.with(|c| c.get());
                    prop.step_memo(&mut fast, current, &mut memo);
                    fast_calls += SIN_CALLS.with(|c| c.get()) - c0;
                    assert_eq!(
                        plain.to_array().map(f64::to_bits),
                        fast.to_array().map(f64::to_bits),
                        "step {k}: {plain:?} vs {fast:?}"
                    );
                }
            }
            assert!(plain.is_finite());
            eprintln!(
                "MgL/J_l = {}, h = {h}: {plain_calls} sin calls before, {fast_calls} with the \
                 shortcuts",
                prop.lg
            );
            assert!(
                fast_calls < plain_calls,
                "no sin call saved: {fast_calls} vs {plain_calls}"
            );
        }
    }
}
