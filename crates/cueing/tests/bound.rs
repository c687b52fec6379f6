//! The rest-start bound against independent truth: the run's own plant and perception code
//! replaying it, the MCAs of its class never beating it, and the unconstrained optimum of the
//! same cost never above it.

use cueing::bound::{cue_rmse, error_only, onset_tick, rest_start_bound};
use cueing::optimum::{problems, solve_channel};
use cueing::plant::IdealPlant;
use cueing::{replay, CueAxis, CueingConfig, Mca, Strategy};

fn urban(seconds: f64) -> scenario::VehicleTrace {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/urban.toml");
    scenario::Scenario::load(p)
        .unwrap()
        .window_checked(seconds)
        .unwrap()
}

fn rmse_of(run: &cueing::RunResult, axis: CueAxis) -> f64 {
    let s = run.summary();
    s.fidelity.iter().find(|f| f.axis == axis).unwrap().rmse
}

#[test]
fn replaying_the_bound_rests_until_the_onset_and_reproduces_its_rmse() {
    let trace = urban(12.0);
    let cfg = CueingConfig::default();
    let ps = problems(&trace, &cfg).unwrap();
    let b = rest_start_bound(&ps, CueAxis::Fx, trace.ts_s, 1e-9).unwrap();
    // urban brakes after 6 s of cruising
    assert!((b.onset_s - 6.0).abs() < 0.05, "onset {}", b.onset_s);
    let mut plant = IdealPlant::new(0.0, trace.ts_s).unwrap();
    let run = replay(&trace, &cfg, &b.commands(), &mut plant).unwrap();
    let onset = (b.onset_s / trace.ts_s).round() as usize;
    for t in &run.ticks[..onset] {
        assert!(
            t.command.iter().all(|&a| a == 0.0),
            "moved before the onset"
        );
    }
    let replayed = rmse_of(&run, CueAxis::Fx);
    assert!(
        (replayed - b.rmse).abs() < 1e-6,
        "replayed {replayed} vs bound {}",
        b.rmse
    );
    assert!(
        b.rmse > 0.05,
        "a braking onset from rest cannot be cued perfectly"
    );
}

#[test]
fn no_resting_decoupled_mca_beats_the_bound_and_the_free_optimum_is_below_it() {
    let trace = urban(30.0);
    let base = CueingConfig::default();
    let ps = problems(&trace, &base).unwrap();
    for axis in [CueAxis::Fx, CueAxis::Fy] {
        let b = rest_start_bound(&ps, axis, trace.ts_s, 1e-9).unwrap();
        let mut mcas = Vec::new();
        for (name, edit) in [
            (
                "default",
                (|_c: &mut CueingConfig| {}) as fn(&mut CueingConfig),
            ),
            ("normal", |c| c.strategy = Strategy::Normal),
            ("classical", |c| c.mca = Mca::Classical),
        ] {
            let mut cfg = base.clone();
            edit(&mut cfg);
            let run = cueing::run(&trace, &cfg, &mut |_, _| {}).unwrap();
            mcas.push((name, rmse_of(&run, axis)));
        }
        for (name, rmse) in &mcas {
            assert!(
                *rmse >= b.rmse - 1e-6,
                "{name} {:?}: {rmse} below the bound {}",
                axis,
                b.rmse
            );
        }
        // the same cost without the rest rows: the extra constraints can only raise it
        let (free, cue) = error_only(&ps, axis).unwrap();
        assert!(onset_tick(&free) > 0);
        let (u, _) = solve_channel(&free, 1e-9).unwrap();
        let free_rmse = cue_rmse(&free, cue, &u);
        assert!(
            free_rmse <= b.rmse + 1e-6,
            "{axis:?}: free {free_rmse} above the bound {}",
            b.rmse
        );
    }
}
