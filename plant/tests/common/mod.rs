//! Independent reference integration for the tests: classic fixed-step RK4 written
//! from the equations of motion (not from the crate), with compensated summation.
#![allow(dead_code)]

/// Parameters as a plain array: [K_t, K_s, J_m, D_m, J_l, D_l, MgL].
pub type P = [f64; 7];

pub fn f(p: &P, x: &[f64; 4], i: f64) -> [f64; 4] {
    let [kt, ks, jm, dm, jl, dl, mgl] = *p;
    [
        x[1],
        (-dl * x[1] + ks * (x[2] - x[0]) - mgl * x[0].sin()) / jl,
        x[3],
        (-dm * x[3] - ks * (x[2] - x[0]) + kt * i) / jm,
    ]
}

/// RK4 with `n` steps of `h`; Kahan-compensated state update.
pub fn rk4(p: &P, x: &mut [f64; 4], comp: &mut [f64; 4], i: f64, h: f64, n: usize) {
    for _ in 0..n {
        let k1 = f(p, x, i);
        let mut t = [0.0; 4];
        for j in 0..4 {
            t[j] = x[j] + 0.5 * h * k1[j];
        }
        let k2 = f(p, &t, i);
        for j in 0..4 {
            t[j] = x[j] + 0.5 * h * k2[j];
        }
        let k3 = f(p, &t, i);
        for j in 0..4 {
            t[j] = x[j] + h * k3[j];
        }
        let k4 = f(p, &t, i);
        for j in 0..4 {
            let inc = h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]) - comp[j];
            let s = x[j] + inc;
            comp[j] = (s - x[j]) - inc;
            x[j] = s;
        }
    }
}
