//! One control cycle of the controller FMU through the C ABI, on the default
//! configuration (quanser-2dsfj: n = 4, m = 1, p = 1, r = 2, T_s = 1 ms):
//! `fmi2SetReal` of y and u_m, `fmi2DoStep` with h = T_s, `fmi2GetReal` of u.
//! Target: median <= 250 ns. (That the cycle allocates nothing is proved by
//! tests/fmu_alloc.rs; results in docs/benchmarks.md.)

use std::ffi::CString;
use std::hint::black_box;
use std::ptr::{null, null_mut};

use criterion::Criterion;
use criterion::measurement::Measurement;
use fmi_layer::abi::{CallbackFunctions, FMI2_CO_SIMULATION};
use udesmc::config::Config;

#[path = "../tests/common/fmi_c.rs"]
mod fmi_c;
use fmi_c::*;

fn vr(d: &fmi_layer::ModelDescription, name: &str) -> u32 {
    d.variables
        .iter()
        .find(|v| v.name == name)
        .expect("variable")
        .value_reference
}

mod common;

fn bench<M: Measurement + 'static>(c: &mut Criterion<M>, clock: &str) {
    let d = udesmc::fmu::description(&Config::default_quanser()).expect("default designs");
    let cb = CallbackFunctions {
        logger: None,
        allocate_memory: Some(test_alloc),
        free_memory: Some(test_free),
        step_finished: None,
        component_environment: null_mut(),
    };
    let name = CString::new("bench").unwrap();
    let guid = CString::new(d.guid.clone()).unwrap();
    let ts = 1e-3;
    let vr_in = [vr(&d, "y"), vr(&d, "u_m")];
    let vr_u = [vr(&d, "u")];
    // a bounded, varying input (the observer is stable, so the state stays bounded)
    let inputs: Vec<[f64; 2]> = (0..1000)
        .map(|k| {
            let x = k as f64 * ts;
            [
                0.02 * (7.0 * x).sin(),
                0.05 * (2.0 * std::f64::consts::PI * x).sin(),
            ]
        })
        .collect();
    unsafe {
        let inst = fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            null(),
            &cb,
            0,
            0,
        );
        assert!(!inst.is_null());
        assert_eq!(fmi2SetupExperiment(inst, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(inst), 0);
        assert_eq!(fmi2ExitInitializationMode(inst), 0);
        let mut t = 0.0;
        let mut k = 0usize;
        let mut u = [0.0];
        c.bench_function(&format!("fmi_cycle/{clock}"), |b| {
            b.iter(|| {
                let v = &inputs[k % inputs.len()];
                k += 1;
                let s1 = fmi2SetReal(inst, vr_in.as_ptr(), 2, black_box(v.as_ptr()));
                let s2 = fmi2DoStep(inst, t, ts, 1);
                let s3 = fmi2GetReal(inst, vr_u.as_ptr(), 1, u.as_mut_ptr());
                t += ts;
                black_box(s1 | s2 | s3);
                black_box(u[0])
            })
        });
        assert!(u[0].is_finite());
        assert_eq!(
            fmi2DoStep(inst, t, ts, 1),
            0,
            "still stepping after the benchmark"
        );
        fmi2FreeInstance(inst);
    }
}

wall_and_thread_cpu_main!(bench);
