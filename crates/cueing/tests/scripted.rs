//! The scripted MCA (`mca = "scripted"`): it plays the workspace optimum it planned, inside
//! the margins it keeps, checked against the mechanism's own kinematics and Table I.

use std::path::PathBuf;

use cueing::config::{Dof, Limits};
use cueing::plant::IdealPlant;
use cueing::safety_filter::Admission;
use cueing::{run_on, CueingConfig, RunResult};
use mechanism::{Mechanism, Pose8};
use scenario::Scenario;

/// The bundled mechanism with every leg stroke `margin_m` shorter at both ends (the joints'
/// limits as they are).
fn shrunk(margin_m: f64) -> Mechanism {
    Mechanism::bundled().with_margins(margin_m, 0.0)
}

/// The scripted MCA plays the workspace optimum it planned: on the ideal plant every tick's
/// command is the plan's, unfiltered, every pose is inside the legs by the plan's margin and
/// inside Table I's boxes by theirs, and it cues far better than the causal default.
#[test]
fn the_scripted_mca_plays_its_plan_inside_the_workspace_by_its_margins() {
    use cueing::scripted::{plan, BOX_MARGIN, STROKE_MARGIN_M};
    let trace = Scenario::load(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/urban.toml"),
    )
    .unwrap()
    .trace_for(Some(12.0))
    .unwrap();
    let m = Mechanism::bundled();
    let run = |mca| {
        let cfg = CueingConfig {
            mca,
            ..CueingConfig::default()
        };
        let mut plant = IdealPlant::new(0.0, trace.ts_s).unwrap();
        run_on(&trace, &cfg, &mut plant, m, 0, &mut |_, _| {})
            .unwrap()
            .0
    };
    let scripted = run(cueing::Mca::Scripted);
    let planned = plan(&trace, &CueingConfig::default(), m).unwrap();
    assert_eq!(planned.commands.len(), scripted.ticks.len());
    let inner = shrunk(STROKE_MARGIN_M - 1e-6);
    let limits = Limits::default();
    for (t, c) in scripted.ticks.iter().zip(&planned.commands) {
        assert_eq!(&t.command, c, "t = {} s", t.t_s);
        assert_eq!(t.admission, Admission::Passed);
        assert!(
            inner
                .violations(&Pose8::from_dofs(&t.platform.pos))
                .is_empty(),
            "t = {} s",
            t.t_s
        );
        for d in Dof::ALL {
            let p = t.platform.pos[d.index()].abs();
            assert!(
                p <= (1.0 - BOX_MARGIN) * limits.get(d).position + 1e-7,
                "{d:?} {p}"
            );
        }
    }
    let rmse = |r: &RunResult| r.summary().fidelity[0].rmse;
    let causal = run(cueing::Mca::Mpc);
    assert!(
        rmse(&scripted) < 0.5 * rmse(&causal),
        "{} vs {}",
        rmse(&scripted),
        rmse(&causal)
    );
}

/// A live loop has no drive to plan: the scripted MCA is refused there, naming the field.
#[test]
fn a_live_loop_refuses_the_scripted_mca() {
    let cfg = CueingConfig {
        mca: cueing::Mca::Scripted,
        ..CueingConfig::default()
    };
    let e = cueing::live::LiveMca::new(&cfg, Mechanism::bundled(), 0.01)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("`mca`") && e.contains("scripted") && e.contains("fix:"),
        "{e}"
    );
}
