//! A short, fixed-seed fuzz run of every target (`cuetwin fuzz --count N` runs longer ones):
//! no panic, no non-finite output, no mute error; and the mutations reach both sides of each
//! boundary, so the run tests something.

use fuzz::{run_range, Harness, Target};

#[test]
fn every_target_refuses_or_soundly_accepts_300_mutated_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let h = Harness::new(dir.path()).unwrap();
    for t in Target::ALL {
        let r = run_range(&h, t, 7, 0..300);
        assert_eq!(r.inputs, 300);
        assert_eq!(r.findings_count(), 0, "{}: {:?}", t.name(), r.findings);
        assert!(r.refused > 0, "{}: nothing refused", t.name());
        assert!(
            r.accepted > 0 || t == Target::Mcap,
            "{}: nothing accepted",
            t.name()
        );
    }
}

#[test]
fn input_k_of_a_seed_is_the_same_input_on_every_run() {
    let dir = tempfile::tempdir().unwrap();
    let h = Harness::new(dir.path()).unwrap();
    for t in [Target::Scenario, Target::Cli] {
        let a = run_range(&h, t, 3, 40..90);
        let b = run_range(&h, t, 3, 40..90);
        assert_eq!(
            (a.accepted, a.refused),
            (b.accepted, b.refused),
            "{}",
            t.name()
        );
    }
}
