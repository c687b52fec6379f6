//! The review's overlays draw without allocating: a counting allocator around the system's.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use render::review::{draw_overlays, run_overlay_layout, EventSpan, RunView};
use render::Frame;

struct Counting;

thread_local! {
    /// Allocations on this thread while counting; `None`: not counting.
    static ALLOCATIONS: Cell<Option<u64>> = const { Cell::new(None) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get().map(|n| n + 1)));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

/// A 60 s run at 100 Hz with three events (two at once from 20 s) and two charts of three
/// traces.
fn run() -> RunView {
    let n = 6000;
    let times_s: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let wave = |f: f64| times_s.iter().map(|t| (f * t).sin()).collect::<Vec<f64>>();
    let event = |kind: &str, element: &str, start_s, end_s| EventSpan {
        kind: kind.into(),
        element: element.into(),
        start_s,
        end_s,
    };
    let traces = |k: f64| {
        vec![
            ("vehicle".to_string(), wave(k), [255, 255, 255, 255]),
            ("ideal".to_string(), wave(1.1 * k), [80, 160, 255, 255]),
            ("twin".to_string(), wave(1.2 * k), [255, 150, 40, 255]),
        ]
    };
    RunView {
        scenario: "slalom".into(),
        strategy: "braking".into(),
        plant: "twin".into(),
        events: vec![
            event("limit", "leg3_stroke", 10.0, Some(30.0)),
            event("collision", "leg1/leg2", 20.0, None),
            event("limit", "rail_x", 25.0, None),
        ],
        charts: vec![
            ("perceived f_x [m/s2]".into(), traces(0.7)),
            ("perceived f_y [m/s2]".into(), traces(1.3)),
        ],
        times_s,
        ..Default::default()
    }
}

#[test]
fn drawing_the_hud_and_strip_charts_allocates_nothing() {
    let run = run();
    for (w, h) in [(1280, 720), (320, 180), (200, 120)] {
        let layout = run_overlay_layout(&run, w, h, None);
        let mut img = Frame::new(w, h);
        let blank = img.clone();
        for t_s in [0.0, 12.5, 21.0, 27.3, 59.99] {
            ALLOCATIONS.with(|c| c.set(Some(0)));
            draw_overlays(&mut img, &run, t_s, run.tick_at(t_s), &layout);
            let n = ALLOCATIONS.with(|c| c.replace(None)).unwrap_or(0);
            assert_eq!(n, 0, "{w}x{h} at {t_s} s: {n} allocations");
        }
        let drawn = img
            .pixels()
            .zip(blank.pixels())
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            drawn > (w * h / 100) as usize,
            "{w}x{h}: {drawn} pixels drawn"
        );
    }
}
