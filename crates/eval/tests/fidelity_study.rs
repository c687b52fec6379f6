//! `eval::fidelity_study`: every MCA's rows say what it knew of the drive and whether a safety
//! filter judged its commands; the optimum is the floor the ratios are taken to.

use std::path::PathBuf;

use cueing::config::Knowledge;
use eval::fidelity_study::{study, StudyDrive, MCAS};
use mechanism::Mechanism;
use scenario::Scenario;

/// The first 8 s of urban (a braking to a stop) with its own configuration.
fn urban_8s() -> [StudyDrive; 1] {
    let scen = Scenario::load(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/urban.toml"),
    )
    .unwrap();
    [StudyDrive {
        name: "urban".into(),
        trace: scen.trace_for(Some(8.0)).unwrap(),
        cfg: cueing::CueingConfig::from_table(&scen.cueing).unwrap(),
    }]
}

#[test]
fn fidelity_rows_carry_knowledge_filter_counts_and_ratios_to_the_optimum() {
    let drives = urban_8s();
    let rows = study(&drives, Mechanism::bundled(), false, &|| {}).unwrap();
    assert_eq!(rows.len(), 2 * MCAS.len() + 2);
    for r in &rows {
        let (knowledge, filtered) = match r.mca {
            "optimum" => (Some(Knowledge::Scripted), false),
            "scripted" => (Some(Knowledge::Scripted), true),
            "default_oracle" => (Some(Knowledge::Oracle), true),
            "default_route" => (Some(Knowledge::Road), true),
            "classical" => (Some(Knowledge::Causal), false),
            "rest_bound" => (None, false),
            _ => (Some(Knowledge::Causal), true),
        };
        assert_eq!(r.knowledge, knowledge, "{} {}", r.mca, r.axis);
        assert_eq!(
            r.filter_interventions.is_some(),
            filtered,
            "{} {}",
            r.mca,
            r.axis
        );
        assert!(r.rmse.is_finite(), "{} {}", r.mca, r.axis);
        // the first 8 s of urban brake straight: f̂y is 0 for the optimum, its ratios undefined
        if r.mca == "optimum" && r.axis == "fx" {
            assert_eq!(r.ratio_to_optimum, 1.0);
        } else if r.mca != "rest_bound" {
            // nothing on the ideal plant beats the optimum of its own cost, by more than
            // clarabel's tolerance
            assert!(
                r.cost_ratio_to_optimum >= 1.0 - 1e-6,
                "{} {}",
                r.mca,
                r.cost_ratio_to_optimum
            );
        }
    }
}

/// The ablation's variants all read the oracle, and none undercuts the optimum of the cost
/// they all minimise.
#[test]
fn the_ablation_runs_every_oracle_variant_above_the_optimums_cost() {
    let drives = urban_8s();
    let rows = eval::fidelity_study::study_of(
        &drives,
        Mechanism::bundled(),
        false,
        &eval::fidelity_study::ABLATION,
        &|| {},
    )
    .unwrap();
    assert_eq!(rows.len(), 2 * eval::fidelity_study::ABLATION.len() + 2);
    for r in rows.iter().filter(|r| r.mca.starts_with("oracle_")) {
        assert_eq!(r.knowledge, Some(Knowledge::Oracle), "{}", r.mca);
        assert!(
            r.cost_ratio_to_optimum >= 1.0 - 1e-6,
            "{} {}",
            r.mca,
            r.cost_ratio_to_optimum
        );
    }
    // the variants are different MPCs: not all the same cost
    let costs: std::collections::BTreeSet<u64> = rows
        .iter()
        .filter(|r| r.mca.starts_with("oracle_"))
        .map(|r| r.cost.to_bits())
        .collect();
    assert!(costs.len() >= 5, "{costs:?}");
}
