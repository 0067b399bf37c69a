//! The FMU-state calls both FMI versions' harnesses make (save, restore, a serialization
//! round trip, get-and-free, deserialize-and-free), written once over either version's
//! six functions ([`StateFns`]): `fmi2GetFMUstate` ... `fmi2DeSerializeFMUstate` or
//! `fmi3GetFMUState` ... `fmi3DeserializeFMUState`. `B` is the byte type of the
//! serialized state (`fmi2Byte` = `c_char`, `fmi3Byte` = `u8`).
#![allow(dead_code)]

use std::ffi::{c_int, c_void};
use std::ptr::null_mut;

/// An instance or FMU-state pointer of either version.
type P = *mut c_void;

/// One version's six FMU-state functions.
pub struct StateFns<B> {
    pub get: unsafe extern "C" fn(P, *mut P) -> c_int,
    pub set: unsafe extern "C" fn(P, P) -> c_int,
    pub free: unsafe extern "C" fn(P, *mut P) -> c_int,
    pub size: unsafe extern "C" fn(P, P, *mut usize) -> c_int,
    pub serialize: unsafe extern "C" fn(P, P, *mut B, usize) -> c_int,
    pub deserialize: unsafe extern "C" fn(P, *const B, usize, *mut P) -> c_int,
}

/// `fmi*OK`.
const OK: c_int = 0;

impl<B: Copy + Default> StateFns<B> {
    /// Save the instance's state into `slot` (freeing what it held) when the get succeeds.
    ///
    /// # Safety
    /// `c` is a live instance; `slot` NULL or one of its FMU states.
    pub unsafe fn save(&self, c: P, slot: &mut P) -> c_int {
        let mut st: P = null_mut();
        unsafe {
            let r = (self.get)(c, &mut st);
            if r == OK {
                if !slot.is_null() {
                    assert_eq!((self.free)(c, slot), OK);
                }
                *slot = st;
            }
            r
        }
    }

    /// Restore `slot`; with nothing saved, a get-and-free (the reference model keeps its
    /// state too).
    ///
    /// # Safety
    /// As for [`StateFns::save`].
    pub unsafe fn restore(&self, c: P, slot: P) -> c_int {
        unsafe {
            if slot.is_null() {
                return self.get_and_free(c);
            }
            (self.set)(c, slot)
        }
    }

    /// Get a state and free it again; the get's status.
    ///
    /// # Safety
    /// `c` is a live instance.
    pub unsafe fn get_and_free(&self, c: P) -> c_int {
        let mut st: P = null_mut();
        unsafe {
            let r = (self.get)(c, &mut st);
            if !st.is_null() {
                assert_eq!((self.free)(c, &mut st), OK);
            }
            r
        }
    }

    /// The bytes of a live state.
    ///
    /// # Safety
    /// `st` is a live state of `c`.
    pub unsafe fn bytes(&self, c: P, st: P) -> Vec<B> {
        let mut size = 0usize;
        unsafe {
            assert_eq!((self.size)(c, st, &mut size), OK);
            let mut blob = vec![B::default(); size];
            assert_eq!((self.serialize)(c, st, blob.as_mut_ptr(), size), OK);
            blob
        }
    }

    /// Get, serialize, deserialize and set the state again (both states freed); the get's
    /// status (every later step must succeed).
    ///
    /// # Safety
    /// `c` is a live instance.
    pub unsafe fn round_trip(&self, c: P) -> c_int {
        let mut st: P = null_mut();
        unsafe {
            let r = (self.get)(c, &mut st);
            if r != OK {
                return r;
            }
            let blob = self.bytes(c, st);
            let mut back: P = null_mut();
            assert_eq!(
                (self.deserialize)(c, blob.as_ptr(), blob.len(), &mut back),
                OK
            );
            assert_eq!((self.set)(c, back), OK);
            assert_eq!((self.free)(c, &mut back), OK);
            assert_eq!((self.free)(c, &mut st), OK);
            OK
        }
    }

    /// Deserialize `blob` into a new state and free it; the deserialization's status.
    ///
    /// # Safety
    /// `c` is a live instance.
    pub unsafe fn deserialize_and_free(&self, c: P, blob: &[B]) -> c_int {
        let mut st: P = null_mut();
        unsafe {
            let r = (self.deserialize)(c, blob.as_ptr(), blob.len(), &mut st);
            if !st.is_null() {
                assert_eq!((self.free)(c, &mut st), OK);
            }
            r
        }
    }
}

/// The [`StateFns`] of the `fmi2*` symbols this test binary exports.
#[macro_export]
macro_rules! fmi2_state_fns {
    () => {
        fmu_state_calls::StateFns::<std::ffi::c_char> {
            get: fmi2GetFMUstate,
            set: fmi2SetFMUstate,
            free: fmi2FreeFMUstate,
            size: fmi2SerializedFMUstateSize,
            serialize: fmi2SerializeFMUstate,
            deserialize: fmi2DeSerializeFMUstate,
        }
    };
}

/// The [`StateFns`] of the `fmi3*` symbols this test binary exports.
#[macro_export]
macro_rules! fmi3_state_fns {
    () => {
        fmu_state_calls::StateFns::<u8> {
            get: fmi3GetFMUState,
            set: fmi3SetFMUState,
            free: fmi3FreeFMUState,
            size: fmi3SerializedFMUStateSize,
            serialize: fmi3SerializeFMUState,
            deserialize: fmi3DeserializeFMUState,
        }
    };
}
