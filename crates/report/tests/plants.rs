//! The DOF and leg plots of a run on both plants: ideal and twin traces, limits dashed, from
//! the recording (and the twin's measured leg lengths from `timeseries.csv` when it has them).

use std::path::Path;

use mechanism::Mechanism;
use record::Recorder;
use report::write_report;
use serde_json::json;

const DOFS: [&str; 8] = ["rail_x", "rail_y", "x", "y", "z", "roll", "pitch", "yaw"];

fn mech() -> Mechanism {
    Mechanism::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/urdf/ultimate8.urdf"
    ))
    .unwrap()
}

/// 20 ticks on both plants: the ideal plant surges to 0.1 m, the twin a little behind; the
/// cueing configuration limits x to ±0.28 m.
fn both_plants(dir: &Path, with_csv: bool) {
    let summary = json!({"scenario": "both", "plant": "twin", "summary": {"ticks": 20}});
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    let mut r = Recorder::create(&dir.join("run.mcap")).unwrap();
    let schema = record::number_fields_schema("cuetwin.DofState", &[("position", &DOFS)]);
    for k in 0..20 {
        let t = k as f64 * 0.05;
        for (topic, x) in [
            ("/dofs/ideal", 0.005 * k as f64),
            ("/dofs/twin", 0.0045 * k as f64),
        ] {
            let mut pos = serde_json::Map::new();
            for d in DOFS {
                pos.insert(d.into(), json!(if d == "x" { x } else { 0.0 }));
            }
            r.json(
                topic,
                "cuetwin.DofState",
                &schema,
                t,
                &json!({"position": pos}),
            )
            .unwrap();
        }
    }
    let limits = json!({"limits": {"x": {"position": 0.28}}});
    r.attach(
        "cueing_config.json",
        "application/json",
        limits.to_string().as_bytes(),
    )
    .unwrap();
    r.finish().unwrap();
    if with_csv {
        let mut csv = String::from("t_s,twin_leg1_length_m,twin_leg2_length_m,twin_leg3_length_m,twin_leg4_length_m,twin_leg5_length_m,twin_leg6_length_m\n");
        let m = mech();
        for k in 0..20 {
            csv += &format!("{:.2}", k as f64 * 0.05);
            for leg in &m.legs {
                csv += &format!(",{}", leg.fixed_length_m + 0.01);
            }
            csv += "\n";
        }
        std::fs::write(dir.join("timeseries.csv"), csv).unwrap();
    }
}

/// The section of the page from its heading to the next.
fn section<'a>(html: &'a str, heading: &str) -> &'a str {
    let start = html.find(heading).unwrap_or_else(|| panic!("no {heading}"));
    let rest = &html[start..];
    let end = rest[4..].find("<h2>").map_or(rest.len(), |e| e + 4);
    &rest[..end]
}

fn legend_has(svg_section: &str, label: &str) -> bool {
    svg_section.contains(&format!(">\n{label}\n</text>"))
}

#[test]
fn dof_plots_draw_both_plants_and_the_table_i_limits_dashed() {
    let dir = tempfile::tempdir().unwrap();
    both_plants(dir.path(), false);
    let r = write_report(dir.path(), &mech()).unwrap();
    let html = std::fs::read_to_string(&r.path).unwrap();
    let dofs = section(&html, "<h2>DOFs against Table I");
    assert_eq!(dofs.matches("<svg").count(), 8);
    let x = dofs
        .split("<svg")
        .find(|s| s.contains(">\nx: hexapod surge\n</text>"))
        .expect("the x plot");
    assert!(legend_has(x, "ideal") && legend_has(x, "twin") && legend_has(x, "limit"));
    // dashed: the limit lines are many short red segments, not two
    assert!(x.matches("stroke=\"#C80000\"").count() > 20);
    // z has no limit in this configuration: no dashed line, no legend entry
    let z = dofs
        .split("<svg")
        .find(|s| s.contains(">\nz: hexapod heave\n</text>"))
        .expect("the z plot");
    assert!(!legend_has(z, "limit") && !z.contains("#C80000"));
}

#[test]
fn leg_plots_show_both_plants_from_the_recording_without_a_timeseries() {
    let dir = tempfile::tempdir().unwrap();
    both_plants(dir.path(), false);
    let r = write_report(dir.path(), &mech()).unwrap();
    // 6 cue plots (no cue topics: empty), 8 DOFs, 6 legs, no solve-time histogram
    assert_eq!(r.plots, 6 + 8 + 6);
    let html = std::fs::read_to_string(&r.path).unwrap();
    let legs = section(&html, "<h2>Leg strokes");
    assert_eq!(legs.matches("<svg").count(), 6);
    for svg in legs.split("<svg").skip(1) {
        assert!(legend_has(svg, "ideal") && legend_has(svg, "twin") && legend_has(svg, "limit"));
    }
}

#[test]
fn the_twins_measured_leg_lengths_come_from_the_timeseries() {
    let dir = tempfile::tempdir().unwrap();
    both_plants(dir.path(), true);
    let with_csv = write_report(dir.path(), &mech()).unwrap();
    let a = std::fs::read_to_string(&with_csv.path).unwrap();
    std::fs::remove_file(dir.path().join("timeseries.csv")).unwrap();
    write_report(dir.path(), &mech()).unwrap();
    let b = std::fs::read_to_string(&with_csv.path).unwrap();
    // the constant +10 mm stroke of the CSV differs from the twin's inverse kinematics
    assert_ne!(
        section(&a, "<h2>Leg strokes"),
        section(&b, "<h2>Leg strokes")
    );
    assert_eq!(section(&a, "<h2>DOFs"), section(&b, "<h2>DOFs"));
}
