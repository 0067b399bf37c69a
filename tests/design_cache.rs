//! The controller FMU designs each parameter set once per process
//! (`udesmc::fmu::designs`): the same parameters give the same design object, other
//! parameters (even a sign of zero) a new one, a refusal is kept with its message, and
//! an instance that designs from the cache is bit-identical to one that designed itself.
//! One test in its own binary: no other test evicts entries meanwhile.

use std::sync::Arc;

use udesmc::config::Config;
use udesmc::fmu::Params;
use udesmc::fmu::designs::{CAPACITY, design_of, retuned_of};

#[test]
fn each_parameter_set_is_designed_once_and_kept_bit_for_bit() {
    let text = include_str!("../configs/quanser-2dsfj.toml");
    let p = Params::from_config(&Config::from_toml_str(text).unwrap()).unwrap();
    let spec = p.spec().unwrap();
    let a = design_of(&p, &spec).unwrap();
    let b = design_of(&p, &spec).unwrap();
    assert!(Arc::ptr_eq(&a, &b), "the same parameters designed twice");
    let fresh = udesmc::design::design(&spec).unwrap();
    assert_eq!(
        format!("{fresh:?}"),
        format!("{a:?}"),
        "the cached design is the design"
    );

    let mut q = p.clone();
    q.k[0] *= 2.0;
    let c = design_of(&q, &q.spec().unwrap()).unwrap();
    assert!(!Arc::ptr_eq(&a, &c), "other gains: a new design");
    assert_ne!(format!("{:?}", c.spec), format!("{:?}", a.spec));

    // a refusal is kept, with its message
    let mut bad = p.clone();
    bad.a.iter_mut().for_each(|x| *x = 0.0);
    let e1 = design_of(&bad, &bad.spec().unwrap()).unwrap_err();
    let e2 = design_of(&bad, &bad.spec().unwrap()).unwrap_err();
    assert_eq!(e1, e2);
    assert_eq!(
        e1,
        udesmc::design::design(&bad.spec().unwrap())
            .unwrap_err()
            .to_string()
    );

    // -0.0 and 0.0 are different keys
    let mut z = p.clone();
    let i =
        z.a.iter()
            .position(|x| *x == 0.0)
            .expect("a zero entry in A");
    z.a[i] = -0.0;
    let d = design_of(&z, &z.spec().unwrap()).unwrap();
    assert!(!Arc::ptr_eq(&a, &d));

    // a retuned design is kept under its parameters' key and is their design
    let mut t = p.clone();
    t.k[0] *= 3.0;
    let tuned = retuned_of(&a, &t, &t.spec().unwrap()).unwrap();
    assert!(Arc::ptr_eq(
        &tuned,
        &design_of(&t, &t.spec().unwrap()).unwrap()
    ));
    assert!(Arc::ptr_eq(
        &tuned,
        &retuned_of(&a, &t, &t.spec().unwrap()).unwrap()
    ));
    assert_eq!(
        format!("{:?}", udesmc::design::design(&t.spec().unwrap()).unwrap()),
        format!("{tuned:?}"),
        "the retuned design is the design"
    );
    let mut huge = p.clone();
    huge.k[0] = 1e300;
    let e1 = retuned_of(&a, &huge, &huge.spec().unwrap()).unwrap_err();
    assert_eq!(
        e1,
        udesmc::design::design(&huge.spec().unwrap())
            .unwrap_err()
            .to_string()
    );
    assert_eq!(e1, design_of(&huge, &huge.spec().unwrap()).unwrap_err());

    // the least recently used set is dropped once CAPACITY others were designed
    assert!(Arc::ptr_eq(&a, &design_of(&p, &spec).unwrap()));
    for j in 0..CAPACITY {
        let mut r = p.clone();
        r.k[0] *= 1.0 + (j + 1) as f64 / 16.0;
        design_of(&r, &r.spec().unwrap()).unwrap();
    }
    assert!(!Arc::ptr_eq(&a, &design_of(&p, &spec).unwrap()));
}
