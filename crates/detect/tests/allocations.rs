//! The nonlinear bank in steady operation allocates (almost) nothing: its snapshots, forks and
//! logged blocks are recycled (`clone_from` into kept values, issue 23's "forks without
//! allocation"). Counted by a global allocator that counts calls; this file is its own test
//! binary, with one test, so no other thread allocates while it counts.
//!
//! Before the pools, the 300 s counted here made 18 040 allocations (60 per simulated second: a
//! tracker clone of about 160 buffers at every 5 s snapshot, a plant clone per fork, three
//! buffers per block); now 0. The bound is 2 per second.

// A global allocator is an unsafe trait: the workspace denies unsafe code, this test binary alone
// allows it for the counting shim below, which adds nothing but a counter.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use rampguard_detect::{MonitorSample, NonlinearBank, ResidualGenerator};

mod common;
use common::*;

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded to the system allocator unchanged; only a counter is added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is the system allocator's
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: as above
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn steady_operation_recycles_snapshots_forks_and_blocks() {
    let lay = layout(&[flow(100.0), flow(L)]);
    let mut bank: NonlinearBank = bank_stating(&lay, 0.1, 0.02);
    let q = q_star(2);
    let run = |bank: &mut dyn ResidualGenerator, from: u32, to: u32| {
        for n in from..to {
            let t = n as f64 * 0.1;
            // a deterministic wobble: forks live, age and are refuted
            let y = q * (1.0 + 0.01 * (t / 7.0).sin());
            let readings = [q * (1.0 + 0.01 * (t / 5.0).cos()), y];
            let s = MonitorSample {
                t,
                sigma: 3,
                u_intended: law(2, y),
                q_s: q,
                readings: &readings,
                fresh: None,
                ramp_cap: None,
            };
            let r = bank.step(&s).expect("step");
            assert!(r.r.is_finite());
        }
    };
    // warm-up: the pools fill (forks live up to 250 s, snapshots span the 40 s delay)
    run(&mut bank, 0, 3000);
    let before = ALLOCS.load(Ordering::Relaxed);
    // 300 s more
    run(&mut bank, 3000, 6000);
    let n = ALLOCS.load(Ordering::Relaxed) - before;
    let d = bank.diagnostics();
    eprintln!(
        "{n} allocations; {} blocks, {} forks alive, {} replays",
        d.blocks, d.forks, d.replays
    );
    // the bank did its work: every block, forks alive (spawned every 5 s, refuted or aged out)
    assert_eq!(d.blocks, 1199);
    assert!(d.forks >= 1, "{} forks alive", d.forks);
    assert!(
        n <= 600,
        "{n} allocations in 300 s of steady operation (bound 600, 2 per second)"
    );
}
