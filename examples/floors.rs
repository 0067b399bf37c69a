//! Measure the closed-loop numbers quoted in the README (against the independent
//! nonlinear plant of tests/common): `cargo run --release --example floors`.

#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use udesmc::design::model::FlexibleJointParams;
use udesmc::design::{self, Discretization, ObserverSpec};

fn case_i(r: usize, w: f64, disc: Discretization, plant: TruePlant, counts: u32) -> String {
    let mut spec = spec_from(QUANSER, r, w);
    spec.observer = ObserverSpec::bandwidth(w, 4 + r, disc);
    match design::design(&spec) {
        Ok(d) => {
            let mut c = udesmc::runtime::Controller::new(&d);
            let sc = Scenario {
                plant,
                duration: 20.0,
                disturbance: &|_| 0.0,
                encoder_counts: counts,
                substeps: 10,
            };
            let run = run(&mut c, &sc);
            if run.finite {
                format!("{:.2e}", run.rms)
            } else {
                "lost".into()
            }
        }
        Err(design::DesignError::SampledDataUnstable { spectral_radius }) => {
            format!("refused (rho {spectral_radius:.4})")
        }
        Err(e) => format!("refused ({e})"),
    }
}

fn main() {
    let quanser = TruePlant::from_nominal(FlexibleJointParams::quanser_2dsfj(), 0.94);
    let corner = quanser.corner();
    println!("Case I, 2DSFJ corner plant, 0.94 A limit, RMS(y - y_m) in rad over 20 s");
    println!("| observer | design | encoder | 20 rad/s | 35 rad/s | 50 rad/s | 100 rad/s |");
    println!("|---|---|---|---|---|---|---|");
    for (r, name) in [
        (0, "Luenberger (r = 0)"),
        (1, "UDE r = 1"),
        (2, "UDE r = 2"),
    ] {
        for (disc, dname) in [
            (Discretization::Discrete, "discrete"),
            (Discretization::Continuous, "emulated continuous"),
        ] {
            for counts in [0, 4096] {
                let cells: Vec<String> = [20.0, 35.0, 50.0, 100.0]
                    .iter()
                    .map(|&w| case_i(r, w, disc, corner, counts))
                    .collect();
                let enc = if counts == 0 {
                    "ideal".to_string()
                } else {
                    format!("{counts}")
                };
                println!("| {name} | {dname} | {enc} | {} |", cells.join(" | "));
            }
        }
    }
    let mut r2 = Vec::new();
    let mut ratio = Vec::new();
    let mut lratio = Vec::new();
    for f in draws(7, 12) {
        let p = quanser.scaled(f);
        let get = |r| {
            let mut c = controller(&spec_from(QUANSER, r, 50.0));
            run(
                &mut c,
                &Scenario {
                    plant: p,
                    duration: 20.0,
                    disturbance: &|_| 0.0,
                    encoder_counts: 0,
                    substeps: 10,
                },
            )
            .rms
        };
        let (a, b, c) = (get(0), get(1), get(2));
        r2.push(c);
        ratio.push(b / c);
        lratio.push(a / c);
    }
    let mm = |v: &[f64]| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        (s[0], 0.5 * (s[5] + s[6]), s[11])
    };
    let (a, b, c) = mm(&r2);
    println!(
        "\n12 random plants (+/-10 %, seed 7), 50 rad/s: r = 2 RMS min {a:.2e} median {b:.2e} max {c:.2e}"
    );
    let (a, b, c) = mm(&ratio);
    println!("  r = 1 / r = 2: min {a:.2} median {b:.2} max {c:.2}");
    let (a, b, c) = mm(&lratio);
    println!("  Luenberger / r = 2: min {a:.1} median {b:.1} max {c:.1}");
    let dist = |t: f64| 0.25 * (2.0 * t).sin() + (0.5 * t).cos() - 1.0;
    let free =
        TruePlant::from_nominal(FlexibleJointParams::quanser_2dsfj(), f64::INFINITY).corner();
    print!("\nCase II (0.25 sin 2t + cos 0.5t - 1, no limit), 50 rad/s:");
    for r in 0..=2 {
        let mut spec = spec_from(QUANSER, r, 50.0);
        spec.u_min = vec![-1e6];
        spec.u_max = vec![1e6];
        let mut c = controller(&spec);
        let run = run(
            &mut c,
            &Scenario {
                plant: free,
                duration: 20.0,
                disturbance: &dist,
                encoder_counts: 0,
                substeps: 10,
            },
        );
        print!(" r = {r}: {:.2e} (max |u| {:.2} A);", run.rms, run.max_u);
    }
    println!();
    let t1 = include_str!("../configs/paper-table1.toml");
    let stiff =
        TruePlant::from_nominal(FlexibleJointParams::paper_table1(), f64::INFINITY).corner();
    print!("Table 1 set (stiff), 1000 rad/s, no limit:");
    for r in 0..=2 {
        let mut c = controller(&spec_from(t1, r, 1000.0));
        let run = run(
            &mut c,
            &Scenario {
                plant: stiff,
                duration: 20.0,
                disturbance: &|_| 0.0,
                encoder_counts: 0,
                substeps: 40,
            },
        );
        if run.finite {
            print!(" r = {r}: {:.2e} (max |u| {:.1} A);", run.rms, run.max_u);
        } else {
            print!(" r = {r}: lost;");
        }
    }
    println!();
}
