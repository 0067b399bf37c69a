//! The fixed parameter sets of the controller's call-sequence targets
//! (`Target::fixed_designs` of `fmi2.rs` and `fmi3.rs`): a sequence sets a parameter of
//! the design only to its start values, to NaN (refused), or to one of the start set's
//! variants with one parameter scaled by 1.25, zeroed or negated. The parameter sets a
//! sequence can reach are then the start set and `3 x` the number of parameters (33 for
//! the controller's 11 Float64 parameters), each designed once per process (the FMU's
//! design cache holds 64): a design of a new random parameter set took most of the
//! targets' time, and the `config` and `*_state` targets design arbitrary parameters.

/// One parameter: its value references (one for an FMI 3.0 array, one per element in
/// FMI 2.0) and its start values.
pub struct Param {
    pub vrs: Vec<u32>,
    pub start: Vec<f64>,
}

/// The value references and values of one set call for parameter `i` of `params`, of
/// kind `kind` (any byte): `i` alone to its start values or to NaN, or every parameter to
/// its start values but `i`, scaled by 1.25, zeroed or negated.
pub fn call(params: &[Param], i: usize, kind: u8) -> (Vec<u32>, Vec<f64>) {
    let p = &params[i];
    match kind % 5 {
        0 => (p.vrs.clone(), p.start.clone()),
        1 => (p.vrs.clone(), vec![f64::NAN; p.start.len()]),
        k => {
            let vrs = params.iter().flat_map(|q| q.vrs.iter().copied()).collect();
            let vals = params
                .iter()
                .enumerate()
                .flat_map(|(j, q)| {
                    q.start.iter().map(move |&x| match (j == i, k) {
                        (false, _) => x,
                        (true, 2) => x * 1.25,
                        (true, 3) => 0.0,
                        (true, _) => -x,
                    })
                })
                .collect();
            (vrs, vals)
        }
    }
}

/// An Int32/Integer parameter's value under `fixed_designs` (kind any byte): its start
/// value, or -1 or `i32::MAX`, which the controller refuses (at the set or the design).
pub fn integer(start: i32, kind: u8) -> i32 {
    [start, -1, i32::MAX][usize::from(kind % 3)]
}
