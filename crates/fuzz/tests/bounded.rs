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

#[test]
fn some_mutations_nest_100000_levels_deep_and_the_urdf_and_scenario_readers_refuse_them() {
    use fuzz::mutate::{mutate_text, SplitMix64, DEEP_LEVELS};
    let urdf = mechanism::BUNDLED_URDF;
    let scen = include_str!("../../../scenarios/step_surge.toml");
    let deep_xml = "<x>".repeat(1000);
    let (deep_arrays, deep_tables) = ("[".repeat(1000), "{ a = ".repeat(1000));
    let (mut urdf_refused, mut toml_refused) = (0, 0);
    for k in 0..3000u64 {
        let t = mutate_text(urdf, &mut SplitMix64(k));
        if t.contains(&deep_xml) {
            // (an abort here, as before the depth cap, ends the test binary)
            let e = mechanism::Mechanism::from_str(&t, std::path::Path::new("f.urdf"))
                .expect_err("a URDF nested 100 000 deep is refused")
                .to_string();
            if e.contains(&format!("nest {} levels deep", DEEP_LEVELS + 1)) {
                urdf_refused += 1;
            }
        }
        let t = mutate_text(scen, &mut SplitMix64(k));
        if t.contains(&deep_arrays) || t.contains(&deep_tables) {
            let e = scenario::Scenario::from_toml_str(&t, std::path::Path::new("f.toml"))
                .expect_err("a scenario nested 100 000 deep is refused")
                .to_string();
            assert!(e.len() < 1000, "{} bytes of error", e.len());
            if e.contains("levels deep") {
                toml_refused += 1;
            }
        }
    }
    // the cap itself is what refused some of them (others broke the file around them first)
    assert!(
        urdf_refused > 0 && toml_refused > 0,
        "{urdf_refused} {toml_refused}"
    );
}
