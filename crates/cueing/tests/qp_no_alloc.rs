//! The active-set solve allocates nothing: a counting global allocator watches a sequence of
//! warm-started MPC solves.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use cueing::channel::ChannelKind;
use cueing::mpc::ChannelMpc;
use cueing::qp::{ActiveSetQp, ActiveSetSettings};
use cueing::{CueingConfig, QpSolution, QpSolver, QpStatus, Strategy};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn active_set_solves_do_not_allocate() {
    let cfg = CueingConfig {
        strategy: Strategy::Braking,
        ..CueingConfig::default()
    };
    let mpc = ChannelMpc::new(ChannelKind::Longitudinal, &cfg).unwrap();
    let p = mpc.problem.clone();
    let mut qp = ActiveSetQp::new(&p, ActiveSetSettings::default()).unwrap();
    // QPs of a moving reference: the working set changes from solve to solve
    let n = p.n_vars();
    let m = p.n_rows();
    let lower: Vec<f64> = p.lower.iter().copied().collect();
    let upper: Vec<f64> = p.upper.iter().copied().collect();
    let fs: Vec<Vec<f64>> = (0..50)
        .map(|k| {
            (0..n)
                .map(|i| 50.0 * ((k as f64) * 0.3 + i as f64).sin())
                .collect()
        })
        .collect();
    let mut sol = QpSolution::default();
    // first solve sizes the output buffers
    assert_eq!(qp.solve(&fs[0], &lower, &upper, &mut sol), QpStatus::Solved);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut active_changes = 0;
    let mut last = sol.active.len();
    for f in &fs[1..] {
        assert_eq!(qp.solve(f, &lower, &upper, &mut sol), QpStatus::Solved);
        active_changes += usize::from(sol.active.len() != last);
        last = sol.active.len();
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(
        after - before,
        0,
        "{} allocations in 49 solves",
        after - before
    );
    assert!(
        active_changes > 0,
        "the sequence should move the working set"
    );
    assert_eq!(sol.dual.len(), m);
}
