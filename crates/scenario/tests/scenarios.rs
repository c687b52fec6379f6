//! Scenario generation against kinematic truth, and errors that name file, field and fix.

use std::path::{Path, PathBuf};

use scenario::{Scenario, ScenarioError, VehicleTrace, STANDARD_GRAVITY_MPS2};

fn bundled(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(p).unwrap()
}

fn err(text: &str) -> String {
    Scenario::from_toml_str(text, Path::new("bad.toml"))
        .unwrap_err()
        .to_string()
}

#[test]
fn every_bundled_scenario_loads_and_is_finite() {
    for name in [
        "urban",
        "highway",
        "slalom",
        "iso3888_double_lane_change",
        "emergency_braking",
        "step_surge",
    ] {
        let s = bundled(name);
        assert_eq!(s.name, name);
        assert_eq!(s.vehicle.len(), (s.duration_s * 100.0).round() as usize + 1);
        for (f, w) in s
            .vehicle
            .specific_force_mps2
            .iter()
            .zip(&s.vehicle.angular_rate_radps)
        {
            assert!(f.iter().chain(w).all(|x| x.is_finite()));
        }
    }
}

#[test]
fn paper_scenarios_last_fifty_seconds() {
    for name in ["urban", "highway", "slalom"] {
        assert!((bundled(name).duration_s - 50.0).abs() < 1e-9);
    }
}

#[test]
fn brake_to_stop_ends_exactly_at_rest() {
    let s = bundled("emergency_braking");
    let v = &s.vehicle.speed_mps;
    assert!((v[0] - 27.8).abs() < 1e-12);
    assert!(
        v.last().unwrap().abs() < 1e-6,
        "final speed {}",
        v.last().unwrap()
    );
    let peak = s
        .vehicle
        .specific_force_mps2
        .iter()
        .map(|f| f[0])
        .fold(0.0, f64::min);
    assert!((peak + 8.5).abs() < 1e-9, "peak decel {peak}");
}

#[test]
fn speed_is_the_integral_of_longitudinal_specific_force() {
    let s = bundled("slalom");
    let tr = &s.vehicle;
    let mut v = tr.speed_mps[0];
    for k in 1..tr.len() {
        v += 0.5 * (tr.specific_force_mps2[k - 1][0] + tr.specific_force_mps2[k][0]) * tr.ts_s;
        assert!((v.max(0.0) - tr.speed_mps[k]).abs() < 1e-9);
    }
    // 2 m/s² for 10 s (jerk-limited) gains 2·(10 − 0.25) m/s
    let k10 = 1000;
    assert!((tr.speed_mps[k10] - (5.0 + 2.0 * 9.75)).abs() < 1e-6);
}

#[test]
fn turns_are_kinematically_consistent_and_left_is_positive() {
    let s = bundled("urban");
    let tr = &s.vehicle;
    let mut heading = 0.0;
    let mut saw_turn = false;
    for k in 0..tr.len() {
        let (f, w, v) = (
            tr.specific_force_mps2[k],
            tr.angular_rate_radps[k],
            tr.speed_mps[k],
        );
        // planar kinematics: f_y = v r
        assert!((f[1] - v * w[2]).abs() < 1e-9);
        assert!((f[2] - STANDARD_GRAVITY_MPS2).abs() < 1e-12);
        if w[2] > 0.01 {
            saw_turn = true;
            assert!(
                f[1] > 0.0,
                "a left turn accelerates the car to the left (+y)"
            );
        }
        heading += w[2] * tr.ts_s;
    }
    assert!(saw_turn);
    // the urban turn is a left turn of roughly 90°
    assert!(
        (heading.to_degrees() - 90.0).abs() < 15.0,
        "turned {}°",
        heading.to_degrees()
    );
}

#[test]
fn lane_change_returns_to_zero_lateral_velocity_with_the_requested_offset() {
    let s = bundled("iso3888_double_lane_change");
    let tr = &s.vehicle;
    // integrate the path-frame lateral acceleration twice over the first lane change (3 s to 5.4 s)
    let (mut vy, mut y) = (0.0, 0.0);
    for k in 300..540 {
        let a = tr.specific_force_mps2[k][1];
        y += vy * tr.ts_s + 0.5 * a * tr.ts_s * tr.ts_s;
        vy += a * tr.ts_s;
    }
    assert!(vy.abs() < 0.02, "lateral speed {vy}");
    assert!((y - 3.5).abs() < 0.05, "offset {y}");
}

#[test]
fn unknown_field_is_named() {
    let e = err("name = \"x\"\nduration_s = 5\nspeed = 3\n[vehicle]\n[[vehicle.longitudinal]]\nkind = \"cruise\"\nduration_s = 5\n");
    assert!(e.contains("bad.toml") && e.contains("speed"), "{e}");
}

#[test]
fn unknown_segment_kind_is_named() {
    let e = err("name = \"x\"\nduration_s = 5\n[vehicle]\n[[vehicle.longitudinal]]\nkind = \"warp\"\nduration_s = 5\n");
    assert!(e.contains("warp") && e.contains("cruise"), "{e}");
}

#[test]
fn negative_duration_names_field_and_fix() {
    let e = err("name = \"x\"\nduration_s = 5\n[vehicle]\n[[vehicle.longitudinal]]\nkind = \"cruise\"\nduration_s = -1\n");
    assert!(
        e.contains("vehicle.longitudinal[0].duration_s") && e.contains("fix:"),
        "{e}"
    );
}

#[test]
fn lateral_manoeuvre_at_standstill_is_rejected() {
    let e = err("name = \"x\"\nduration_s = 5\n[vehicle]\n[[vehicle.lateral]]\nkind = \"slalom\"\namplitude_mps2 = 2\nperiod_s = 2\nduration_s = 4\n");
    assert!(e.contains("vehicle.lateral[0]") && e.contains("m/s"), "{e}");
}

#[test]
fn decelerating_past_zero_is_rejected() {
    let e = err("name = \"x\"\nduration_s = 9\n[vehicle]\ninitial_speed_mps = 2\n[[vehicle.longitudinal]]\nkind = \"accelerate\"\naccel_mps2 = -1\nduration_s = 8\n");
    assert!(
        e.contains("vehicle.longitudinal[0]") && e.contains("backwards"),
        "{e}"
    );
}

/// A stop between two samples leaves the sampled integration a few 1e-5 m/s below zero (the
/// trapezoid misses the profile's kinks there); the car then stands, it does not reverse.
#[test]
fn a_stop_between_samples_stands_the_car_at_exactly_zero() {
    // 5.6 m/s at 2.2 m/s², jerk 4: the stop lands at an odd time, 11.21 s here
    let text = "name = \"x\"\nduration_s = 20\n[vehicle]\n[[vehicle.longitudinal]]\nkind = \"cruise\"\nduration_s = 2\n[[vehicle.longitudinal]]\nkind = \"accelerate\"\naccel_mps2 = 1.6\nduration_s = 3.5\njerk_mps3 = 3\n[[vehicle.longitudinal]]\nkind = \"cruise\"\nduration_s = 3\n[[vehicle.longitudinal]]\nkind = \"brake_to_stop\"\ndecel_mps2 = 2.2\njerk_mps3 = 4\n[[vehicle.longitudinal]]\nkind = \"cruise\"\nduration_s = 2\n[[vehicle.longitudinal]]\nkind = \"accelerate\"\naccel_mps2 = 1\nduration_s = 2\n";
    let s = Scenario::from_toml_str(text, Path::new("queue.toml")).unwrap();
    let trace = s.trace_for(None).unwrap();
    let speeds = &trace.speed_mps;
    let standing: Vec<f64> = speeds[1150..1250].to_vec();
    assert!(standing.iter().all(|&v| v == 0.0), "{:?}", &standing[..5]);
    // and pulls away by the accelerate pulse's area, 2 m/s less its ramps
    assert!(
        speeds.last().is_some_and(|&v| v > 1.0 && v < 2.0),
        "{:?}",
        speeds.last()
    );
}

#[test]
fn csv_trace_loads_and_nan_is_reported_with_line_and_column() {
    let dir = tempdir();
    let csv = dir.join("trace.csv");
    let mut text = String::from("t,f_x,f_y,f_z,w_x,w_y,w_z\n");
    for k in 0..101 {
        text += &format!(
            "{},{},0,9.81,0,0,0.1\n",
            k as f64 * 0.01,
            (k as f64 * 0.1).sin()
        );
    }
    std::fs::write(&csv, &text).unwrap();
    let scen = dir.join("s.toml");
    std::fs::write(
        &scen,
        "name = \"telemetry\"\n[vehicle]\ncsv = \"trace.csv\"\n",
    )
    .unwrap();
    let s = Scenario::load(&scen).unwrap();
    assert_eq!(s.vehicle.len(), 101);
    assert!((s.duration_s - 1.0).abs() < 1e-12);
    assert!((s.vehicle.angular_rate_radps[50][2] - 0.1).abs() < 1e-15);

    std::fs::write(
        &csv,
        text.replacen("0,9.81,0,0,0.1\n0.01", "0,NaN,0,0,0.1\n0.01", 1),
    )
    .unwrap();
    let e = Scenario::load(&scen).unwrap_err();
    assert!(matches!(e, ScenarioError::Csv { line: 2, .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("trace.csv:2") && msg.contains("f_z") && msg.contains("fix:"),
        "{msg}"
    );
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let e = Scenario::load("no/such/scenario.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("no/such/scenario.toml"), "{e}");
}

fn tempdir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("cuetwin-scenario-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The road of a manoeuvre drive: its bends are its turns (urban's 15 m left turn peaks at
/// 1/15 per metre, positive left), its lane changes are driving on a straight road (highway's
/// curvature is its 900 m bend alone), its stop line is where the car stands, and the
/// odometer is the speed's integral.
#[test]
fn a_manoeuvre_drive_carries_its_road_bends_stop_lines_and_odometer() {
    let load = |name: &str| {
        Scenario::load(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../scenarios")
                .join(format!("{name}.toml")),
        )
        .unwrap()
        .trace_for(None)
        .unwrap()
    };
    let urban = load("urban");
    let road = urban.route.as_ref().unwrap();
    let peak = road.curvature_per_m.iter().fold(0.0f64, |a, &k| a.max(k));
    assert!((peak - 1.0 / 15.0).abs() < 1e-12, "{peak}");
    assert_eq!(road.stop_lines_m.len(), 1);
    // where the car stands, to the millimetre it creeps in its last sample
    let k_stop = urban.speed_mps.iter().position(|&v| v == 0.0).unwrap();
    assert!((road.stop_lines_m[0] - road.distance_m[k_stop]).abs() < 1e-3);
    let integral: f64 = urban.speed_mps[..=k_stop]
        .windows(2)
        .map(|w| 0.5 * (w[0] + w[1]) * urban.ts_s)
        .sum();
    assert!((road.stop_lines_m[0] - integral).abs() < 1e-3);
    assert!(road.next_stop_m(0.0) == Some(road.stop_lines_m[0]));
    assert!(road.next_stop_m(road.stop_lines_m[0]).is_none());

    let highway = load("highway");
    let road = highway.route.as_ref().unwrap();
    let (lo, hi) = road
        .curvature_per_m
        .iter()
        .fold((0.0f64, 0.0f64), |(lo, hi), &k| (lo.min(k), hi.max(k)));
    assert!((lo + 1.0 / 900.0).abs() < 1e-12 && hi == 0.0, "{lo} {hi}");
    assert!(road.stop_lines_m.is_empty());
    // its speed limits: 30.5 m/s from the start; the overtake's kick-down (1.6 m/s² for 7 s,
    // jerk 3) signs the speed it reaches where it begins at 6 s; the slow-down after it
    // (−1.2 m/s² for 8 s from 27 s) signs its end speed where it ends
    let at = |t: f64| road.distance_m[(t / highway.ts_s).round() as usize];
    let ramp = |a: f64| a / 3.0;
    let fast = 30.5 + 1.6 * (7.0 - ramp(1.6));
    let slow = fast - 1.2 * (8.0 - ramp(1.2));
    let want = [(0.0, 30.5), (at(6.0), fast), (at(35.0), slow)];
    assert_eq!(road.speed_limits.len(), 3, "{:?}", road.speed_limits);
    for (l, (from, v)) in road.speed_limits.iter().zip(want) {
        assert!(
            (l.from_m - from).abs() < 1e-9 && (l.speed_mps - v).abs() < 1e-9,
            "{l:?}"
        );
    }
    // and the speed the car settles at is the limit in force there
    for t in [3.0, 20.0, 45.0] {
        let k = (t / highway.ts_s) as usize;
        let limit = road.limit_at(road.distance_m[k]).unwrap();
        assert!((highway.speed_mps[k] - limit).abs() < 1e-3, "{t}: {limit}");
    }
    // urban pulls away from its stop line: that limit begins at the line
    let road = urban.route.as_ref().unwrap();
    assert!(road
        .speed_limits
        .iter()
        .any(|l| (l.from_m - road.stop_lines_m[0]).abs() < 1e-3 && l.speed_mps > 5.0));
}

/// urban, recorded: its trace as CSV with the speed column, and a `[road]` table written from
/// the road its segments give (stop line, limits, curvature at every sample the car moved).
fn urban_as_csv(dir: &Path) -> (VehicleTrace, PathBuf) {
    let urban =
        Scenario::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/urban.toml"))
            .unwrap()
            .trace_for(None)
            .unwrap();
    let road = urban.route.clone().unwrap();
    let mut csv = String::from("t,f_x,f_y,f_z,w_x,w_y,w_z,v\n");
    for k in 0..urban.len() {
        let (f, w) = (urban.specific_force_mps2[k], urban.angular_rate_radps[k]);
        let t = k as f64 * urban.ts_s;
        csv += &format!(
            "{t},{},{},{},{},{},{},{}\n",
            f[0], f[1], f[2], w[0], w[1], w[2], urban.speed_mps[k]
        );
    }
    std::fs::write(dir.join("urban_recorded.csv"), csv).unwrap();
    let list = |xs: Vec<String>| xs.join(", ");
    let limits = list(
        road.speed_limits
            .iter()
            .map(|l| format!("{{ from_m = {}, speed_mps = {} }}", l.from_m, l.speed_mps))
            .collect(),
    );
    let mut last = f64::NEG_INFINITY;
    let mut points = Vec::new();
    for (d, c) in road.distance_m.iter().zip(&road.curvature_per_m) {
        if *d > last {
            points.push(format!("{{ at_m = {d}, per_m = {c} }}"));
            last = *d;
        }
    }
    let toml = format!(
        "name = \"urban_recorded\"\n[vehicle]\ncsv = \"urban_recorded.csv\"\n[road]\nstop_lines_m = [{}]\nspeed_limits = [{limits}]\ncurvature = [{}]\n",
        list(road.stop_lines_m.iter().map(|s| s.to_string()).collect()),
        list(points)
    );
    let path = dir.join("urban_recorded.toml");
    std::fs::write(&path, toml).unwrap();
    (urban, path)
}

#[test]
fn a_csv_trace_with_its_road_carries_the_road_of_the_manoeuvre_drive_it_records() {
    let dir = tempdir().join("road");
    std::fs::create_dir_all(&dir).unwrap();
    let (urban, path) = urban_as_csv(&dir);
    let recorded = Scenario::load(&path).unwrap().trace_for(None).unwrap();
    let (a, b) = (urban.route.unwrap(), recorded.route.unwrap());
    assert_eq!(recorded.speed_mps, urban.speed_mps);
    // the odometer of the same speeds, the same stop line and limits
    assert_eq!(a.distance_m, b.distance_m);
    assert_eq!(
        (a.stop_lines_m, a.speed_limits),
        (b.stop_lines_m, b.speed_limits)
    );
    // and the same bend wherever the car moved on
    for k in 1..a.distance_m.len() {
        if a.distance_m[k] > a.distance_m[k - 1] {
            assert_eq!(a.curvature_per_m[k], b.curvature_per_m[k], "sample {k}");
        }
    }
}

#[test]
fn a_bad_road_is_refused_naming_the_field_the_value_and_the_fix() {
    let dir = tempdir().join("bad_road");
    std::fs::create_dir_all(&dir).unwrap();
    let (_, path) = urban_as_csv(&dir);
    let good = std::fs::read_to_string(&path).unwrap();
    let road_at = good.find("[road]").unwrap();
    let head = &good[..road_at];
    let cases = [
        (
            "[road]\nstop_lines_m = [nan]\n".to_string(),
            "road.stop_lines_m[0]",
        ),
        (
            "[road]\nspeed_limits = [{ from_m = 0.0, speed_mps = 1e300 }]\n".into(),
            "road.speed_limits[0].speed_mps",
        ),
        (
            "[road]\ncurvature = [{ at_m = 10.0, per_m = 0.0 }, { at_m = 5.0, per_m = 0.01 }]\n"
                .into(),
            "road.curvature[1].at_m",
        ),
        (
            "[road]\ncurvature = [{ at_m = 10.0, per_m = 2.0 }]\n".into(),
            "road.curvature[0].per_m",
        ),
        ("[road]\nbends = []\n".into(), "bends"),
    ];
    for (road, field) in cases {
        std::fs::write(&path, format!("{head}{road}")).unwrap();
        let e = Scenario::load(&path).unwrap_err().to_string();
        assert!(
            e.contains(field) && e.contains("urban_recorded.toml"),
            "{field}: {e}"
        );
    }
    // a road needs the car's speed to place it on the road
    let csv = dir.join("urban_recorded.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let no_speed: String = text
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect();
    std::fs::write(&csv, no_speed).unwrap();
    std::fs::write(&path, &good).unwrap();
    let e = Scenario::load(&path).unwrap_err().to_string();
    assert!(e.contains("`road`") && e.contains("column v"), "{e}");
    // and a manoeuvre drive derives its road: a [road] there is refused
    let manoeuvre = format!(
        "{}\n[road]\nstop_lines_m = [10.0]\n",
        include_str!("../../../scenarios/step_surge.toml")
    );
    let e = Scenario::from_toml_str(&manoeuvre, Path::new("m.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("`road`") && e.contains("segments"), "{e}");
}
