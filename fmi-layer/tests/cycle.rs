//! The control cycle (fmi2SetReal of 2 values + fmi2DoStep + fmi2GetReal of 1)
//! allocates nothing, and (in release builds) is fast.

mod common;
use common::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CString;
use std::ptr::null;
use std::time::Instant;

fmi_layer::export_fmi2!(common::Toy);

/// Counts allocations of the current thread only (tests run in parallel).
struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|a| a.set(a.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.with(|a| a.set(a.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn allocs() -> usize {
    ALLOCS.with(|a| a.get())
}

#[test]
fn control_cycle_allocates_nothing_and_is_fast() {
    let sink = Sink::default();
    let cb = callbacks(&sink);
    let name = CString::new("cycle").unwrap();
    let g = guid();
    unsafe {
        let c = fmi2Instantiate(name.as_ptr(), 1, g.as_ptr(), null(), &cb, 0, 0);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
        let vr_in = [U, BIAS];
        let vr_out = [Y];
        let mut y = [0.0];
        let mut t = 0.0;
        let mut cycle = |k: usize| {
            let v = [(k % 7) as f64 * 0.1, 0.01];
            let a = fmi2SetReal(c, vr_in.as_ptr(), 2, v.as_ptr());
            let b = fmi2DoStep(c, t, 1e-3, 1);
            let d = fmi2GetReal(c, vr_out.as_ptr(), 1, y.as_mut_ptr());
            t += 1e-3;
            a | b | d
        };
        for k in 0..1000 {
            assert_eq!(cycle(k), OK);
        }
        // The counter works...
        let before = allocs();
        std::hint::black_box(vec![1u8; 10]);
        assert!(allocs() > before);
        // ...and the cycle does not allocate.
        let before = allocs();
        for k in 0..10_000 {
            assert_eq!(cycle(k), OK);
        }
        assert_eq!(allocs() - before, 0, "the control cycle allocated");

        // Median over batches of 1000 cycles.
        let mut per_cycle: Vec<f64> = (0..51)
            .map(|_| {
                let s = Instant::now();
                for k in 0..1000 {
                    std::hint::black_box(cycle(k));
                }
                s.elapsed().as_nanos() as f64 / 1000.0
            })
            .collect();
        per_cycle.sort_by(f64::total_cmp);
        let median = per_cycle[per_cycle.len() / 2];
        eprintln!("control cycle through the C ABI: median {median:.1} ns");
        if !cfg!(debug_assertions) {
            assert!(median <= 250.0, "median {median} ns > 250 ns");
        }
        fmi2FreeInstance(c);
    }
    assert!(sink.messages().is_empty());
}
