//! Smoke test of the exported C ABI (the shims of `fmi_layer::export_fmi2!`):
//! a short co-simulation through `fmi2*` calls, against the physics directly.

use std::ffi::{CString, c_int, c_void};

use flexjoint::fmu::{description, vr};
use flexjoint::physics::{Integrator, JointParams, JointState};
use fmi_layer::fmi2::abi::{CallbackFunctions, FMI2_CO_SIMULATION};

// The fmi2* functions: the macro call of the shipped binary (fmus/plant-fmi2/src/lib.rs),
// expanded into this test binary (the flexjoint rlib exports nothing).
fmi_layer::export_fmi2!(flexjoint::fmu::FlexibleJointFmu);

unsafe extern "C" fn alloc(n: usize, size: usize) -> *mut c_void {
    let _ = (n, size);
    std::ptr::null_mut()
}
unsafe extern "C" fn free(_p: *mut c_void) {}

const OK: c_int = 0;

#[test]
fn co_simulation_through_the_c_abi() {
    let cb = CallbackFunctions {
        logger: None,
        allocate_memory: Some(alloc),
        free_memory: Some(free),
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let name = CString::new("plant").unwrap();
    let guid = CString::new(description().guid).unwrap();
    let bad_guid = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    let res = CString::new("file:///tmp").unwrap();
    let p = JointParams::paper_table1();
    unsafe {
        let bad = fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            bad_guid.as_ptr(),
            res.as_ptr(),
            &cb,
            0,
            0,
        );
        assert!(bad.is_null(), "wrong GUID is refused");
        let c = fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            res.as_ptr(),
            &cb,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 1.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        let pr = [
            vr::K_T,
            vr::K_S,
            vr::J_M,
            vr::D_M,
            vr::J_L,
            vr::D_L,
            vr::MGL,
            vr::U_MAX,
            vr::Q_L_0,
        ];
        let pv = [
            p.k_t, p.k_s, p.j_m, p.d_m, p.j_l, p.d_l, p.mgl, p.u_max, 0.2,
        ];
        assert_eq!(fmi2SetReal(c, pr.as_ptr(), pr.len(), pv.as_ptr()), OK);
        // an impossible value is refused by the model's check
        assert_ne!(fmi2SetReal(c, [vr::J_M].as_ptr(), 1, [-1.0].as_ptr()), OK);
        // encoder_phase: a fraction of a count in [0, 1); anything else is refused
        // and leaves every value of the call untouched
        let ph = [vr::ENCODER_PHASE];
        assert_eq!(fmi2SetReal(c, ph.as_ptr(), 1, [0.25].as_ptr()), OK);
        for bad in [1.0, -0.01, f64::NAN] {
            let both = [vr::MGL, vr::ENCODER_PHASE];
            assert_ne!(fmi2SetReal(c, both.as_ptr(), 2, [0.5, bad].as_ptr()), OK);
            let mut got = [0.0; 2];
            assert_eq!(fmi2GetReal(c, both.as_ptr(), 2, got.as_mut_ptr()), OK);
            assert_eq!(got, [p.mgl, 0.25], "refused {bad}: nothing changed");
        }
        assert_eq!(
            fmi2SetInteger(c, [vr::ENCODER_COUNTS].as_ptr(), 1, [4096].as_ptr()),
            OK
        );
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        let mut s = JointState {
            q_l: 0.2,
            ..Default::default()
        };
        let mut integ = Integrator::new();
        let mut t = 0.0;
        for k in 0..1000 {
            let u = if k < 500 { 10.0 } else { -5.0 };
            assert_eq!(
                fmi2SetReal(c, [vr::U, vr::D].as_ptr(), 2, [u, 0.1].as_ptr()),
                OK
            );
            assert_eq!(fmi2DoStep(c, t, 1e-3, 1), OK);
            integ.advance(&mut s, &p, u + 0.1, 1e-3);
            t += 1e-3;
        }
        let mut out = [0.0; 2];
        assert_eq!(
            fmi2GetReal(c, [vr::Q_L, vr::Y].as_ptr(), 2, out.as_mut_ptr()),
            OK
        );
        assert_eq!(out[0], s.q_l);
        assert_eq!(
            out[1],
            flexjoint::physics::quantize_at_phase(s.q_l, 4096, 0.25)
        );
        assert_eq!(fmi2Terminate(c), OK);
        fmi2FreeInstance(c);
        // a communication point that does not match the FMU time is an error
        let c = fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            res.as_ptr(),
            &cb,
            0,
            0,
        );
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        assert_eq!(fmi2DoStep(c, 0.0, 1e-3, 1), OK);
        assert_ne!(fmi2DoStep(c, 0.5, 1e-3, 1), OK);
        fmi2FreeInstance(c);
    }
}

/// `y` after 200 steps of 1 ms at u = 1 A from an instance made with `cb` and `res`
/// (`None`: the instance was refused).
fn run(cb: &CallbackFunctions, res: &[u8]) -> Option<f64> {
    let name = CString::new("plant").unwrap();
    let guid = CString::new(description().guid).unwrap();
    let res = CString::new(res).unwrap();
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            res.as_ptr(),
            cb,
            0,
            1,
        );
        if c.is_null() {
            return None;
        }
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        let mut t = 0.0;
        for _ in 0..200 {
            assert_eq!(fmi2SetReal(c, [vr::U].as_ptr(), 1, [1.0].as_ptr()), OK);
            assert_eq!(fmi2DoStep(c, t, 1e-3, 1), OK);
            t += 1e-3;
        }
        let mut y = [f64::NAN];
        assert_eq!(fmi2GetReal(c, [vr::Q_L].as_ptr(), 1, y.as_mut_ptr()), OK);
        assert_eq!(fmi2Terminate(c), OK);
        fmi2FreeInstance(c);
        Some(y[0])
    }
}

#[test]
fn null_memory_callbacks_and_null_logger_are_accepted() {
    let none = CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let with = CallbackFunctions {
        allocate_memory: Some(alloc),
        free_memory: Some(free),
        ..none
    };
    let reference = run(&with, b"file:///tmp").expect("instantiated");
    assert!(reference > 0.0);
    assert_eq!(run(&none, b"file:///tmp"), Some(reference));
    for one in [
        CallbackFunctions {
            allocate_memory: Some(alloc),
            ..none
        },
        CallbackFunctions {
            free_memory: Some(free),
            ..none
        },
    ] {
        assert_eq!(run(&one, b"file:///tmp"), Some(reference));
    }
}

#[test]
fn resource_location_plain_path_accepted_anything_else_refused() {
    let cb = CallbackFunctions {
        logger: None,
        allocate_memory: Some(alloc),
        free_memory: Some(free),
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let reference = run(&cb, b"file:///tmp/FlexibleJoint/resources").unwrap();
    // a plain absolute path of the platform (Windows: with a drive)
    let plain: &[u8] = if cfg!(windows) {
        b"C:\\tmp\\FlexibleJoint\\resources"
    } else {
        b"/tmp/FlexibleJoint/resources"
    };
    assert_eq!(run(&cb, plain), Some(reference));
    let mut refused = vec![&b"resources"[..], b"", b"http://example.com/r"];
    // a host names a UNC share on Windows (\\server\r, which the plant does not read)
    if cfg!(not(windows)) {
        refused.push(b"file://server/r");
    }
    for bad in refused {
        assert_eq!(run(&cb, bad), None, "{}", String::from_utf8_lossy(bad));
    }
}

// ------------------------------------------------------------------ non-finite outputs

const ERROR: c_int = 3;

/// Every Real output, in value-reference order (`y` .. `dz4`).
const OUTPUTS: [u32; 10] = [
    vr::Y,
    vr::Q_L,
    vr::DQ_L,
    vr::Q_M,
    vr::DQ_M,
    vr::Z1,
    vr::Z2,
    vr::Z3,
    vr::Z4,
    vr::DZ4,
];

/// The outputs' bits, read with fmi2OK (asserted finite).
unsafe fn output_bits(c: *mut c_void) -> Vec<u64> {
    let mut o = [f64::NAN; OUTPUTS.len()];
    assert_eq!(
        unsafe { fmi2GetReal(c, OUTPUTS.as_ptr(), OUTPUTS.len(), o.as_mut_ptr()) },
        OK
    );
    assert!(o.iter().all(|x| x.is_finite()), "fmi2OK with {o:?}");
    o.map(f64::to_bits).to_vec()
}

/// An initialized instance without a current limit (`u_max = 0`).
unsafe fn unlimited() -> *mut c_void {
    let cb = CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let name = CString::new("plant").unwrap();
    let guid = CString::new(description().guid).unwrap();
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            c"file:///tmp".as_ptr(),
            &cb,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2SetReal(c, [vr::U_MAX].as_ptr(), 1, [0.0].as_ptr()), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        c
    }
}

/// Steps `k0..k1` of 1 ms at `u = 0.5 sin(k/50)`, returning the outputs after each.
unsafe fn run_steps(c: *mut c_void, k0: usize, k1: usize) -> Vec<Vec<u64>> {
    (k0..k1)
        .map(|k| unsafe {
            let u = 0.5 * (k as f64 / 50.0).sin();
            assert_eq!(fmi2SetReal(c, [vr::U].as_ptr(), 1, [u].as_ptr()), OK);
            assert_eq!(fmi2DoStep(c, k as f64 * 1e-3, 1e-3, 1), OK);
            output_bits(c)
        })
        .collect()
}

/// The fuzz finding of `plant3_calls` (docs/fuzzing.md) through FMI 2.0: a current of 1e280 A
/// with no limit keeps the state finite over one step but overflows `dz4`. The step
/// returns fmi2Error, every output is what it was before the step, further steps are
/// refused (state Error) until fmi2SetFMUstate, after which the instance continues
/// bit for bit as a twin that never diverged. Before the fix the step returned fmi2OK
/// and `dz4` read inf with fmi2OK.
#[test]
fn a_step_that_makes_an_output_non_finite_is_an_error_with_the_last_good_state_kept() {
    unsafe {
        let c = unlimited();
        run_steps(c, 0, 50);
        let mut saved: *mut c_void = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut saved), OK);
        let good = output_bits(c);
        assert_eq!(fmi2SetReal(c, [vr::U].as_ptr(), 1, [1e280].as_ptr()), OK);
        let after_set = output_bits(c);
        assert_eq!(fmi2DoStep(c, 0.05, 1e-3, 1), ERROR);
        assert_eq!(
            output_bits(c),
            after_set,
            "the last good state, nothing made up"
        );
        assert_eq!(fmi2DoStep(c, 0.05, 1e-3, 1), ERROR, "state Error");
        assert_eq!(fmi2SetFMUstate(c, saved), OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut saved), OK);
        assert_eq!(output_bits(c), good);
        let twin = unlimited();
        run_steps(twin, 0, 50);
        assert_eq!(run_steps(c, 50, 100), run_steps(twin, 50, 100));
        fmi2FreeInstance(c);
        fmi2FreeInstance(twin);
    }
}

/// A set after which an output would not be finite is refused with fmi2Error and changes
/// nothing: a huge current with no limit (`dz4` through `q_m''`), `u + d` overflowing,
/// and in initialization mode an initial angle or a link inertia that overflows `z[3]`.
/// Before the fix each was accepted and read back as inf with fmi2OK.
#[test]
fn a_set_that_would_make_an_output_non_finite_is_refused() {
    unsafe {
        let c = unlimited();
        run_steps(c, 0, 10);
        let before = output_bits(c);
        for (vrs, vals) in [
            (&[vr::U][..], &[1e306][..]),
            (&[vr::U, vr::D][..], &[1.7e308, 1.7e308][..]),
            (&[vr::D][..], &[-1e306][..]),
        ] {
            assert_eq!(
                fmi2SetReal(c, vrs.as_ptr(), vrs.len(), vals.as_ptr()),
                ERROR,
                "{vals:?}"
            );
            let mut ud = [f64::NAN; 2];
            assert_eq!(
                fmi2GetReal(c, [vr::U, vr::D].as_ptr(), 2, ud.as_mut_ptr()),
                OK
            );
            assert_eq!(ud[1], 0.0, "{vals:?} changed d");
            assert_eq!(output_bits(c), before, "{vals:?} changed an output");
        }
        // a large current that keeps every output finite is still accepted
        assert_eq!(fmi2SetReal(c, [vr::U].as_ptr(), 1, [1e100].as_ptr()), OK);
        fmi2FreeInstance(c);

        let cb = CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let guid = CString::new(description().guid).unwrap();
        let c = fmi2Instantiate(
            c"plant".as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            c"file:///tmp".as_ptr(),
            &cb,
            0,
            0,
        );
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2SetReal(c, [vr::Q_L_0].as_ptr(), 1, [1.0].as_ptr()), OK);
        let before = output_bits(c);
        for (r, v) in [(vr::Q_L_0, 1e307), (vr::J_L, 1e-310)] {
            assert_eq!(fmi2SetReal(c, [r].as_ptr(), 1, [v].as_ptr()), ERROR, "{v}");
            assert_eq!(output_bits(c), before, "{v} changed an output");
        }
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        fmi2FreeInstance(c);
    }
}
