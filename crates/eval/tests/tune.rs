//! `study tune` in shards: merged, the shards give the same table as one run, bit for bit, and
//! a missing, repeated or foreign shard is an error, never a shorter table.

use std::path::PathBuf;

use cueing::CueingConfig;
use eval::fidelity_study::StudyDrive;
use eval::suite::Shard;
use eval::tune::{grid, merge, run_shard};
use mechanism::Mechanism;
use scenario::Scenario;

fn drives(seconds: f64) -> Vec<StudyDrive> {
    let scen = Scenario::load(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/urban.toml"),
    )
    .unwrap();
    vec![StudyDrive {
        name: "urban".into(),
        trace: scen.trace_for(Some(seconds)).unwrap(),
        cfg: CueingConfig::paper(),
    }]
}

#[test]
fn shards_merge_into_the_table_of_one_unsharded_sweep() {
    let base = CueingConfig::paper();
    let d = drives(0.3);
    let m = Mechanism::bundled();
    let whole = run_shard(&d, m, &base, Shard { index: 1, count: 1 }, &|| {}).unwrap();
    let parts: Vec<_> = (1..=3)
        .map(|i| run_shard(&d, m, &base, Shard { index: i, count: 3 }, &|| {}).unwrap())
        .collect();
    assert_eq!(
        parts.iter().map(|p| p.results.len()).sum::<usize>(),
        grid(&base).len() - 1
    );
    let one = merge(std::slice::from_ref(&whole), &base).unwrap();
    // any order of the shards
    let reversed: Vec<_> = parts.iter().rev().cloned().collect();
    let merged = merge(&reversed, &base).unwrap();
    let key = |rows: &[eval::tune::TuneRow]| serde_json::to_string(rows).unwrap();
    assert_eq!(key(&one), key(&merged));
    assert_eq!(one.len(), grid(&base).len() - 1);

    // a missing shard, a shard twice, and a shard of another sweep are refused
    let e = merge(&parts[..2], &base).unwrap_err().to_string();
    assert!(e.contains("is in no shard") && e.contains("fix:"), "{e}");
    let twice = [
        parts[0].clone(),
        parts[0].clone(),
        parts[1].clone(),
        parts[2].clone(),
    ];
    let e = merge(&twice, &base).unwrap_err().to_string();
    assert!(e.contains("twice"), "{e}");
    let mut other = parts[1].clone();
    other.drives = vec!["highway".into()];
    let e = merge(&[parts[0].clone(), other, parts[2].clone()], &base)
        .unwrap_err()
        .to_string();
    assert!(e.contains("another sweep"), "{e}");
}
