//! Closed-loop performance floors of the core issue, against an independent
//! nonlinear plant simulation (tests/common).

mod common;
use common::*;
use udesmc::design::model::FlexibleJointParams;

fn case_i(r: usize, w: f64, plant: TruePlant, counts: u32) -> Run {
    let mut c = controller(&spec_from(QUANSER, r, w));
    run(
        &mut c,
        &Scenario {
            plant,
            duration: 20.0,
            disturbance: &|_| 0.0,
            encoder_counts: counts,
            substeps: 10,
        },
    )
}

#[test]
fn explore() {
    let nominal = TruePlant::from_nominal(FlexibleJointParams::quanser_2dsfj(), 0.94);
    for r in 0..=2 {
        for w in [20.0, 50.0, 100.0] {
            let a = case_i(r, w, nominal.corner(), 0);
            let b = case_i(r, w, nominal.corner(), 4096);
            println!(
                "r={r} w={w}: ideal {:.3e} (max u {:.3}), 4096: {:.3e}",
                a.rms, a.max_u, b.rms
            );
        }
    }
}
