//! What a user types that used to abort, print NaN or write nulls: a URDF nested 100 000
//! elements deep (a stack overflow), `--pose x=1e300 --json` (nulls), `--plant-lag 1e-300`
//! (NaN RMSE). Each is refused with exit status 2 and a message that names the input, the
//! value and the limit; values at the limits still work.

mod common;

use common::{cuetwin, fails, scratch, succeeds};

/// Exit status of a command that could not do its work (`main.rs`).
const EXIT_ERROR: i32 = 2;

fn refused(c: &mut std::process::Command) -> (String, String) {
    let o = c.output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(EXIT_ERROR),
        "{:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn mechanism_on_a_urdf_nested_100000_deep_exits_with_an_error_naming_file_depth_and_limit() {
    let dir = scratch("hostile", "deep-urdf");
    let urdf = dir.join("deep.urdf");
    let levels = 100_000;
    let bundled = std::fs::read_to_string("assets/urdf/ultimate8.urdf")
        .or_else(|_| {
            std::fs::read_to_string(
                std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/urdf/ultimate8.urdf"),
            )
        })
        .unwrap();
    let end = bundled.rfind("</robot>").unwrap();
    std::fs::write(
        &urdf,
        format!(
            "{}<gazebo>{}{}</gazebo>\n</robot>\n",
            &bundled[..end],
            "<a>".repeat(levels),
            "</a>".repeat(levels)
        ),
    )
    .unwrap();
    // a stack overflow is SIGABRT (no exit status): this must be an orderly refusal
    let (_, e) = refused(cuetwin().args(["mechanism", "--json", "--urdf"]).arg(&urdf));
    assert!(e.contains("deep.urdf"), "{e}");
    assert!(
        e.contains(&format!("nest {} levels deep", levels + 2)),
        "{e}"
    );
    assert!(e.contains("more than the 32"), "{e}");
}

#[test]
fn a_pose_of_1e300_is_refused_naming_key_value_and_limit_and_writes_no_json() {
    for (pose, shown) in [
        ("x=1e300", "`x` = 1e300 m is outside ±100 m"),
        ("rail_y=-101", "`rail_y` = -101 m is outside ±100 m"),
        ("roll=721", "`roll` = 721 ° is outside ±720 °"),
        ("z=nan", "`z` = NaN is not finite"),
    ] {
        let (out, e) = refused(cuetwin().args(["mechanism", "--json", "--pose", pose]));
        assert!(out.is_empty(), "nothing on stdout: {out}");
        assert!(e.contains("--pose") && e.contains(shown), "{pose}: {e}");
        assert!(e.contains("fix: "), "{e}");
    }
    let (out, e) =
        refused(cuetwin().args(["mechanism", "--json", "--pose", "x=0", "--twist", "wz=1e12"]));
    assert!(out.is_empty());
    assert!(
        e.contains("--twist") && e.contains("`wz` = 1e12 °/s"),
        "{e}"
    );
}

#[test]
fn a_pose_and_twist_at_the_limits_give_json_without_a_null() {
    let o = succeeds(cuetwin().args([
        "mechanism",
        "--json",
        "--pose",
        "x=100 y=-100 z=100 roll=720 pitch=-720 yaw=720 rail_x=100 rail_y=-100",
        "--twist",
        "vx=100 vy=-100 vz=100 wx=5730 wy=-5730 wz=5730",
    ]));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    fn no_null(v: &serde_json::Value, at: &str) {
        match v {
            serde_json::Value::Null => panic!("null at {at}"),
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    no_null(x, &format!("{at}[{i}]"));
                }
            }
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    no_null(x, &format!("{at}.{k}"));
                }
            }
            _ => {}
        }
    }
    no_null(&doc, "");
    assert_eq!(doc["reachable"], false);
}

#[test]
fn a_plant_lag_of_1e300_is_refused_before_any_run() {
    let out = scratch("hostile", "lag");
    let e = fails(
        cuetwin()
            .args([
                "run",
                "scenarios/step_surge.toml",
                "--duration",
                "1",
                "--plant-lag",
                "1e-300",
                "--out",
            ])
            .arg(&out),
    );
    assert!(e.contains("plant_lag_s") && e.contains("1e-300"), "{e}");
    assert!(e.contains("0 for an exact plant"), "{e}");
    assert!(!e.contains("NaN"), "{e}");
    let e = fails(cuetwin().args([
        "study",
        "feasibility",
        "--plant-lag",
        "1e-300",
        "--duration",
        "1",
    ]));
    assert!(
        e.contains("--plant-lag") && e.contains("plant_lag_s"),
        "{e}"
    );
}
