//! The C boundary both FMI versions share: the instance and FMU-state handles with their
//! magic words, the panic guard every shim runs in, the conversion of raw pointers into
//! slices and strings, and the bodies of the six FMU-state functions
//! (`fmi2GetFMUstate` / `fmi3GetFMUState` and their siblings), written once for any
//! version's instance ([`Abi`]).
//!
//! With the two versions' `abi` modules (which convert their own arguments and call this
//! one), this is where the layer's `unsafe` code lives. What cannot be checked: a dangling
//! or random instance or FMU-state pointer (the magic word catches NULL, another model's
//! pointers and simple mix-ups, but reading through a wild pointer is undefined behaviour
//! in itself; a double free is caught only while the freed memory is not reused), arrays
//! shorter than their stated length, strings without a terminating NUL, and calls on one
//! instance from several threads at once (forbidden by both standards).

use std::ffi::{CStr, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::model::Model;

/// What the C boundary needs of one FMI version's instance type.
pub(crate) trait Abi: Sized {
    /// The model core.
    type Model: Model;
    /// The version's function enum (`Func`, `Func3`).
    type Func: Copy;
    /// The version's status enum (`Status`, `Status3`).
    type Status: Copy;
    /// A copy of an instance state (what an FMU-state handle holds).
    type Snapshot;
    /// The salts of the magic words of an instance handle and an FMU-state handle.
    const SALTS: (u64, u64);
    /// How the version spells an FMU state in messages: `FMUstate` (FMI 2.0), `FMUState`.
    const FMU_STATE: &'static str;
    /// The function that reports the serialized size (named in `fmi*SerializeFMU*state`'s refusal).
    const SIZE_FUNCTION: &'static str;
    /// `fmi*OK`.
    const OK: Self::Status;
    /// `fmi*Error`.
    const ERROR: Self::Status;
    /// `fmi*Fatal`.
    const FATAL: Self::Status;
    /// The status as the C ABI returns it.
    fn code(status: Self::Status) -> c_int;
    /// Unique in the process; tags the FMU states the instance creates.
    fn id(&self) -> u64;
    /// The allowed-state check (`Err`: the refusal, logged).
    fn check(&self, func: Self::Func) -> Result<(), Self::Status>;
    /// A panic was caught in `func`: log it, the instance is unusable from now on.
    fn on_panic(&mut self, func: Self::Func, what: &str);
    /// Log an error of `func` and return `fmi*Error`.
    fn fail(&self, func: Self::Func, message: &str) -> Self::Status;
    /// A copy of the instance state.
    fn snapshot(&self) -> Self::Snapshot;
    /// Make `snap` the instance state.
    fn restore(&mut self, snap: &Self::Snapshot);
    /// The serialized form of `snap` but its CRC-32 ([`crate::envelope::encode_into`]),
    /// in `out`.
    fn encode_snapshot(&self, snap: &Self::Snapshot, out: &mut Vec<u8>);
    /// What [`Abi::encode_snapshot`] writes for a [`Abi::snapshot`] taken now, without
    /// taking it.
    fn serialize_current(&self, out: &mut Vec<u8>);
    /// The serialized form of `snap`: the envelope, sealed with its CRC-32.
    fn serialize(&self, snap: &Self::Snapshot) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode_snapshot(snap, &mut out);
        crate::envelope::seal(&mut out);
        out
    }
    /// Parse a serialized state; nothing is modified.
    fn deserialize(&self, bytes: &[u8]) -> Result<Self::Snapshot, String>;
}

/// A magic word per model type: FNV-1a of the model identifier and a salt.
const fn magic(id: &str, salt: u64) -> u64 {
    let b = id.as_bytes();
    let mut h = 0xcbf2_9ce4_8422_2325u64 ^ salt;
    let mut i = 0;
    while i < b.len() {
        h = (h ^ b[i] as u64).wrapping_mul(0x0000_0100_0000_01b3);
        i += 1;
    }
    h | 1 // never 0, the "freed" value
}

/// What an instance pointer (`fmi2Component`, `fmi3Instance`) points to.
#[repr(C)]
struct Handle<I: Abi> {
    magic: u64,
    inst: I,
}

impl<I: Abi> Handle<I> {
    const MAGIC: u64 = magic(<I::Model as Model>::MODEL_IDENTIFIER, I::SALTS.0);
}

/// What an FMU-state pointer (`fmi2FMUstate`, `fmi3FMUState`) points to.
#[repr(C)]
struct StateHandle<I: Abi> {
    magic: u64,
    owner: u64,
    snap: I::Snapshot,
    /// `snap` serialized by its owner ([`Abi::serialize`]), once asked for: the size
    /// function and the serialization of one state then serialize it once, not twice.
    /// Cleared whenever `snap` is replaced ([`StateHandle::set`]).
    blob: Option<Vec<u8>>,
}

impl<I: Abi> StateHandle<I> {
    const MAGIC: u64 = magic(<I::Model as Model>::MODEL_IDENTIFIER, I::SALTS.1);

    /// Replace the state (and forget its serialization).
    fn set(&mut self, snap: I::Snapshot) {
        self.snap = snap;
        self.blob = None;
    }

    /// The serialized state, computed by `owner` (the instance that owns this state: the
    /// serialization depends on nothing else) on the first call after a [`set`](Self::set).
    fn blob(&mut self, owner: &I) -> &[u8] {
        self.blob.get_or_insert_with(|| owner.serialize(&self.snap))
    }
}

/// A new instance handle for `inst` (NULL for `None`), freed by [`free_instance`].
pub(crate) fn into_handle<I: Abi>(inst: Option<I>) -> *mut c_void {
    match inst {
        Some(inst) => Box::into_raw(Box::new(Handle {
            magic: Handle::<I>::MAGIC,
            inst,
        }))
        .cast::<c_void>(),
        None => std::ptr::null_mut(),
    }
}

/// The instance behind `c`, or `None` for NULL / wrong magic.
///
/// # Safety
/// `c` is NULL or a pointer returned by [`into_handle`] for `I` and not yet freed
/// (anything else is detected only on a best-effort basis, see the module docs).
unsafe fn handle<'a, I: Abi>(c: *mut c_void) -> Option<&'a mut Handle<I>> {
    if c.is_null() || !c.cast::<Handle<I>>().is_aligned() {
        return None;
    }
    let h = c.cast::<Handle<I>>();
    // SAFETY: per the contract `c` points to a live Handle<I>; its first field
    // is the magic word (repr(C)), read before anything else.
    unsafe {
        if std::ptr::addr_of!((*h).magic).read() != Handle::<I>::MAGIC {
            return None;
        }
        Some(&mut *h)
    }
}

/// Free an instance handle: NULL (or a foreign pointer) is a no-op; accepted in every state.
///
/// # Safety
/// `c` is NULL or a live handle of `I` (a double free cannot be detected in general).
pub(crate) unsafe fn free_instance<I: Abi>(c: *mut c_void) {
    // SAFETY: forwarded contract.
    if let Some(h) = unsafe { handle::<I>(c) } {
        h.magic = 0;
        // SAFETY: `c` came from Box::into_raw in `into_handle`.
        let b = unsafe { Box::from_raw(c.cast::<Handle<I>>()) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(b)));
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> &str {
    if let Some(s) = p.downcast_ref::<&'static str>() {
        s
    } else if let Some(s) = p.downcast_ref::<String>() {
        s
    } else {
        "non-string panic payload"
    }
}

/// Run `body` on the instance behind `c` after the allowed-state check, catching panics:
/// a NULL or foreign `c` is `fmi*Error` without touching memory; a panic is logged, puts
/// the instance in its state `Fatal` and returns `fmi*Fatal`.
///
/// # Safety
/// As for [`handle`].
#[inline]
pub(crate) unsafe fn with_instance<I: Abi>(
    c: *mut c_void,
    func: I::Func,
    body: impl FnOnce(&mut I) -> I::Status,
) -> c_int {
    // SAFETY: forwarded contract.
    let Some(h) = (unsafe { handle::<I>(c) }) else {
        return I::code(I::ERROR);
    };
    let inst: *mut I = &mut h.inst;
    let r = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `inst` is valid for the whole call; the reference ends with the closure.
        let inst = unsafe { &mut *inst };
        match inst.check(func) {
            Ok(()) => body(inst),
            Err(s) => s,
        }
    }));
    match r {
        Ok(s) => I::code(s),
        Err(p) => {
            let what = panic_text(&*p).to_string();
            // Logging may itself fail in odd ways; never let that escape either.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                // SAFETY: the closure's borrow ended with the unwind.
                unsafe { (*inst).on_panic(func, &what) }
            }));
            I::code(I::FATAL)
        }
    }
}

/// `&[T]` from `(ptr, n)`; `None` if `n > 0` and `ptr` is NULL.
///
/// # Safety
/// If non-NULL, `p` points to `n` valid `T`s for `'a`.
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the host's contract.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// `&mut [T]` from `(ptr, n)`; `None` if `n > 0` and `ptr` is NULL.
///
/// # Safety
/// If non-NULL, `p` points to `n` writable `T`s for `'a`, not aliased.
pub(crate) unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: the host's contract.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// A C string, `None` if NULL.
///
/// # Safety
/// If non-NULL, `p` is a NUL-terminated string valid for `'a`.
pub(crate) unsafe fn c_str<'a>(p: *const c_char) -> Option<&'a CStr> {
    if p.is_null() {
        None
    } else {
        // SAFETY: the host's contract.
        Some(unsafe { CStr::from_ptr(p) })
    }
}

/// An array of C strings; `None` if `n > 0` and the array is NULL.
///
/// # Safety
/// As for [`slice`] and [`c_str`] for every element.
pub(crate) unsafe fn c_strs<'a>(
    p: *const *const c_char,
    n: usize,
) -> Option<Vec<Option<&'a CStr>>> {
    // SAFETY: forwarded contract.
    let s = unsafe { slice(p, n) }?;
    // SAFETY: forwarded contract.
    Some(s.iter().map(|&q| unsafe { c_str(q) }).collect())
}

/// [`c_strs`] as UTF-8 (an element `None`: NULL or not UTF-8), for `fmi*SetDebugLogging`.
///
/// # Safety
/// As for [`c_strs`].
pub(crate) unsafe fn utf8_strs<'a>(
    p: *const *const c_char,
    n: usize,
) -> Option<Vec<Option<&'a str>>> {
    // SAFETY: forwarded contract.
    let cats = unsafe { c_strs(p, n) };
    cats.map(|v| v.iter().map(|s| s.and_then(|s| s.to_str().ok())).collect())
}

// ------------------------------------------------------------------ FMU state

/// The FMU state behind `s`, checked for NULL, magic and owner.
///
/// # Safety
/// `s` is NULL or an FMU state of `I` not yet freed.
unsafe fn state_handle<'a, I: Abi>(
    inst: &I,
    func: I::Func,
    s: *mut c_void,
) -> Result<&'a mut StateHandle<I>, I::Status> {
    let name = I::FMU_STATE;
    if s.is_null() {
        return Err(inst.fail(func, &format!("{name} is NULL")));
    }
    if !s.cast::<StateHandle<I>>().is_aligned() {
        return Err(inst.fail(func, &format!("{name} is not an FMU state of this model")));
    }
    let p = s.cast::<StateHandle<I>>();
    // SAFETY: per the contract `p` is a live StateHandle<I>; magic first (repr(C)).
    unsafe {
        if std::ptr::addr_of!((*p).magic).read() != StateHandle::<I>::MAGIC {
            return Err(inst.fail(
                func,
                &format!("{name} is not an FMU state of this model (or was freed)"),
            ));
        }
        let h = &mut *p;
        if h.owner != inst.id() {
            return Err(inst.fail(func, &format!("{name} was created by another instance")));
        }
        Ok(h)
    }
}

fn new_state<I: Abi>(inst: &I, snap: I::Snapshot) -> *mut c_void {
    Box::into_raw(Box::new(StateHandle::<I> {
        magic: StateHandle::<I>::MAGIC,
        owner: inst.id(),
        snap,
        blob: None,
    }))
    .cast::<c_void>()
}

/// The refusal of a NULL `FMUstate*` argument.
fn null_state_arg<I: Abi>(inst: &I, func: I::Func) -> I::Status {
    inst.fail(func, &format!("the {}* argument is NULL", I::FMU_STATE))
}

/// The serialized form of the state `fmi*GetFMU*state` would get now, but for its last
/// four bytes (the CRC-32 of the others: a comparison of states does not need it), in
/// `out`, with the status `fmi*GetFMU*state` would return (checked as it is: `func` is
/// its function), without creating the state: for a test host that compares the whole
/// instance state after every call.
///
/// # Safety
/// `c` as the version's pointer contract says.
pub(crate) unsafe fn current_state<I: Abi>(
    c: *mut c_void,
    func: I::Func,
    out: &mut Vec<u8>,
) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<I>(c, func, |i| {
            i.serialize_current(out);
            I::OK
        })
    }
}

/// `fmi*GetFMU*state`: a new state if `*state` is NULL, else `*state` is overwritten.
///
/// # Safety
/// The version's pointer contract.
pub(crate) unsafe fn get_fmu_state<I: Abi>(
    c: *mut c_void,
    func: I::Func,
    state: *mut *mut c_void,
) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<I>(c, func, |i| {
            let Some(out) = state.as_mut() else {
                return null_state_arg(i, func);
            };
            if out.is_null() {
                *out = new_state(i, i.snapshot());
            } else {
                match state_handle::<I>(i, func, *out) {
                    Ok(h) => h.set(i.snapshot()),
                    Err(s) => return s,
                }
            }
            I::OK
        })
    }
}

/// `fmi*SetFMU*state`.
///
/// # Safety
/// The version's pointer contract.
pub(crate) unsafe fn set_fmu_state<I: Abi>(
    c: *mut c_void,
    func: I::Func,
    state: *mut c_void,
) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<I>(c, func, |i| match state_handle::<I>(i, func, state) {
            Ok(h) => {
                i.restore(&h.snap);
                I::OK
            }
            Err(s) => s,
        })
    }
}

/// `fmi*FreeFMU*state`: `*state` NULL is a no-op; sets `*state` to NULL.
///
/// # Safety
/// The version's pointer contract.
pub(crate) unsafe fn free_fmu_state<I: Abi>(
    c: *mut c_void,
    func: I::Func,
    state: *mut *mut c_void,
) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<I>(c, func, |i| {
            let Some(slot) = state.as_mut() else {
                return null_state_arg(i, func);
            };
            if slot.is_null() {
                return I::OK;
            }
            match state_handle::<I>(i, func, *slot) {
                Ok(h) => {
                    h.magic = 0;
                    drop(Box::from_raw((*slot).cast::<StateHandle<I>>()));
                    *slot = std::ptr::null_mut();
                    I::OK
                }
                Err(s) => s,
            }
        })
    }
}

/// `fmi*SerializedFMU*stateSize`.
///
/// # Safety
/// The version's pointer contract.
pub(crate) unsafe fn serialized_fmu_state_size<I: Abi>(
    c: *mut c_void,
    func: I::Func,
    state: *mut c_void,
    size: *mut usize,
) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<I>(c, func, |i| {
            let Some(size) = size.as_mut() else {
                return i.fail(func, "size is NULL");
            };
            match state_handle::<I>(i, func, state) {
                Ok(h) => {
                    *size = h.blob(i).len();
                    I::OK
                }
                Err(s) => s,
            }
        })
    }
}

/// `fmi*SerializeFMU*state`: `size` must be what the size function returned.
///
/// # Safety
/// The version's pointer contract.
pub(crate) unsafe fn serialize_fmu_state<I: Abi>(
    c: *mut c_void,
    func: I::Func,
    state: *mut c_void,
    bytes: *mut u8,
    size: usize,
) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<I>(c, func, |i| {
            let h = match state_handle::<I>(i, func, state) {
                Ok(h) => h,
                Err(s) => return s,
            };
            let blob = h.blob(i);
            if size != blob.len() {
                return i.fail(
                    func,
                    &format!(
                        "size = {size}, but the serialized state has {} bytes (see {})",
                        blob.len(),
                        I::SIZE_FUNCTION
                    ),
                );
            }
            let Some(out) = slice_mut(bytes, size) else {
                return i.fail(func, "serializedState[] is NULL");
            };
            out.copy_from_slice(blob);
            I::OK
        })
    }
}

/// `fmi*DeSerializeFMU*state`: on any error nothing is allocated and `*state` is unchanged.
///
/// # Safety
/// The version's pointer contract.
pub(crate) unsafe fn deserialize_fmu_state<I: Abi>(
    c: *mut c_void,
    func: I::Func,
    bytes: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> c_int {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance::<I>(c, func, |i| {
            let Some(out) = state.as_mut() else {
                return null_state_arg(i, func);
            };
            let Some(blob) = slice(bytes, size) else {
                return i.fail(func, "serializedState[] is NULL");
            };
            // Check the target before building anything.
            let target = if out.is_null() {
                None
            } else {
                match state_handle::<I>(i, func, *out) {
                    Ok(h) => Some(h),
                    Err(s) => return s,
                }
            };
            let snap = match i.deserialize(blob) {
                Ok(s) => s,
                Err(e) => return i.fail(func, &e),
            };
            match target {
                Some(h) => h.set(snap),
                None => *out = new_state(i, snap),
            }
            I::OK
        })
    }
}
