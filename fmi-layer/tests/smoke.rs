//! The basic control cycle through the exported C functions.

mod common;
use common::*;
use std::ffi::CString;

fmi_layer::export_fmi2!(common::Toy);

#[test]
fn control_cycle() {
    let sink = Sink::default();
    let cb = callbacks(&sink);
    let name = CString::new("toy1").unwrap();
    let guid = guid();
    let res = CString::new("file:///tmp/res%20dir").unwrap();
    unsafe {
        let c = fmi2Instantiate(name.as_ptr(), 1, guid.as_ptr(), res.as_ptr(), &cb, 0, 0);
        assert!(!c.is_null(), "{:?}", sink.messages());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2SetReal(c, [K].as_ptr(), 1, [2.0].as_ptr()), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        let mut t = 0.0;
        for _ in 0..10 {
            assert_eq!(
                fmi2SetReal(c, [U, BIAS].as_ptr(), 2, [1.0, 0.5].as_ptr()),
                OK
            );
            assert_eq!(fmi2DoStep(c, t, 0.1, 1), OK);
            t += 0.1;
        }
        let mut y = [0.0];
        assert_eq!(fmi2GetReal(c, [Y].as_ptr(), 1, y.as_mut_ptr()), OK);
        assert!((y[0] - 2.5).abs() < 1e-12, "y = {}", y[0]);
        let mut s = [std::ptr::null()];
        assert_eq!(fmi2GetString(c, [RES].as_ptr(), 1, s.as_mut_ptr()), OK);
        assert_eq!(
            std::ffi::CStr::from_ptr(s[0]).to_str().unwrap(),
            "/tmp/res dir"
        );
        assert_eq!(fmi2Terminate(c), OK);
        fmi2FreeInstance(c);
    }
    assert!(sink.messages().is_empty(), "{:?}", sink.messages());
}
