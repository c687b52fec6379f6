//! `cuetwin mechanism` and the reachability check of `cuetwin run --check-reach`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use cueing::CueingConfig;
use mechanism::{Mechanism, Pose6, Pose8, Twist};

#[derive(Args)]
pub struct MechanismArgs {
    /// The mechanism's URDF.
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Check one pose instead: "x=0.1 y=0 z=0.05 roll=0 pitch=5 yaw=0 rail_x=0.5 rail_y=0"
    /// (metres and degrees; missing keys are 0).
    #[arg(long)]
    pose: Option<String>,
    /// With --pose: platform twist "vx=0.1 vy=0 vz=0 wx=0 wy=5 wz=0" (m/s and deg/s, base frame).
    #[arg(long)]
    twist: Option<String>,
    /// Monte-Carlo samples for the reachable share of the Table I box.
    #[arg(long, default_value_t = 100_000)]
    samples: usize,
    /// JSON on stdout (SI units: metres, radians).
    #[arg(long)]
    json: bool,
}

/// A number as a person reads it: `1e300`, not three hundred digits.
fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// `key=value` pairs of `--what`; `keys[i]` takes values within ±`limits[i].0` (in the unit
/// `limits[i].1`, as typed) and its `why`.
fn parse_pairs(
    text: &str,
    what: &str,
    keys: &[&str],
    limits: &[(f64, &str, &str)],
) -> Result<Vec<f64>> {
    let mut out = vec![0.0; keys.len()];
    for item in text
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|s| !s.is_empty())
    {
        let Some((k, v)) = item.split_once('=') else {
            bail!(
                "--{what}: `{item}` is not key=value; use e.g. \"{}=0.1\"",
                keys[0]
            );
        };
        let i = keys.iter().position(|x| *x == k).with_context(|| {
            format!(
                "--{what}: unknown key `{k}`; valid keys: {}",
                keys.join(", ")
            )
        })?;
        let x: f64 = v
            .parse()
            .with_context(|| format!("--{what}: `{k}={v}` is not a number"))?;
        let (limit, unit, why) = limits[i];
        if !x.is_finite() {
            bail!("--{what}: `{k}` = {x} is not finite; fix: give {k} within ±{limit} {unit}");
        }
        if x.abs() > limit {
            bail!(
                "--{what}: `{k}` = {} {unit} is outside ±{limit} {unit} ({why}); fix: give {k} within ±{limit} {unit}",
                fmt_num(x)
            );
        }
        out[i] = x;
    }
    Ok(out)
}

/// What `--pose` takes: translations within the mechanism crate's largest extent, angles
/// within its largest angle (in degrees, as typed).
fn pose_limits() -> [(f64, &'static str, &'static str); 8] {
    let m = (
        mechanism::MAX_EXTENT_M,
        "m",
        "the largest extent of a mechanism",
    );
    let deg = (
        mechanism::MAX_ANGLE_RAD.to_degrees().round(),
        "°",
        "two turns, the largest angle of a mechanism",
    );
    [m, m, m, deg, deg, deg, m, m]
}

/// What `--twist` takes: speeds within the mechanism crate's largest joint speed.
fn twist_limits() -> [(f64, &'static str, &'static str); 6] {
    let v = (
        mechanism::MAX_JOINT_SPEED,
        "m/s",
        "the largest joint speed of a mechanism",
    );
    let w = (
        mechanism::MAX_JOINT_SPEED.to_degrees().round(),
        "°/s",
        "the largest joint speed of a mechanism",
    );
    [v, v, v, w, w, w]
}

/// "x=… pitch=… rail_x=…" in metres and degrees.
pub fn parse_pose(text: &str) -> Result<Pose8> {
    let v = parse_pairs(
        text,
        "pose",
        &["x", "y", "z", "roll", "pitch", "yaw", "rail_x", "rail_y"],
        &pose_limits(),
    )?;
    Ok(Pose8 {
        rail_x: v[6],
        rail_y: v[7],
        hexapod: Pose6 {
            x: v[0],
            y: v[1],
            z: v[2],
            roll: v[3].to_radians(),
            pitch: v[4].to_radians(),
            yaw: v[5].to_radians(),
        },
    })
}

fn table_i_box(cfg: &CueingConfig) -> Pose6 {
    let l = &cfg.limits;
    Pose6 {
        x: l.x.position,
        y: l.y.position,
        z: l.z.position,
        roll: l.roll.position,
        pitch: l.pitch.position,
        yaw: l.yaw.position,
    }
}

/// The mechanism of `--urdf PATH`, else the bundled one (compiled in: commands work from any
/// folder).
pub fn load(path: Option<&Path>) -> Result<Mechanism> {
    match path {
        Some(p) => Ok(Mechanism::load(p)?),
        None => Ok(Mechanism::bundled().clone()),
    }
}

/// The mechanism of a finished run in `dir`: `--urdf PATH`, else the URDF its recording
/// carries, else the bundled one.
pub fn load_for_run(path: Option<&Path>, dir: &Path) -> Result<Mechanism> {
    if path.is_some() {
        return load(path);
    }
    let recording = dir.join("run.mcap");
    match record::attachment(&recording, "mechanism.urdf") {
        Ok(Some(bytes)) => {
            let text = String::from_utf8(bytes).map_err(|_| {
                anyhow::anyhow!(
                    "{}: its mechanism.urdf is not UTF-8; fix: pass --urdf",
                    recording.display()
                )
            })?;
            let origin = PathBuf::from(format!("{}:mechanism.urdf", recording.display()));
            Ok(Mechanism::from_str(&text, &origin)?)
        }
        _ => load(None),
    }
}

pub fn run(args: MechanismArgs) -> Result<()> {
    let m = load(args.urdf.as_deref())?;
    if let Some(pose) = &args.pose {
        let pose = parse_pose(pose)?;
        let legs = m.inverse(&pose.hexapod);
        let twist = match &args.twist {
            Some(t) => {
                let v = parse_pairs(
                    t,
                    "twist",
                    &["vx", "vy", "vz", "wx", "wy", "wz"],
                    &twist_limits(),
                )?;
                Some(Twist {
                    linear: [v[0], v[1], v[2]],
                    angular: [v[3].to_radians(), v[4].to_radians(), v[5].to_radians()],
                })
            }
            None => None,
        };
        let rates = twist.map(|t| m.leg_velocities(&pose.hexapod, &t));
        let violations = m.violations(&pose);
        // JSON would write a non-finite number as null: refuse it instead
        let numbers = legs
            .lengths_m
            .iter()
            .chain(&legs.actuator_m)
            .chain(rates.iter().flatten())
            .chain(
                violations
                    .iter()
                    .flat_map(|v| [&v.value, &v.limit, &v.margin]),
            );
        if let Some(x) = numbers.into_iter().find(|x| !x.is_finite()) {
            bail!("--pose: the legs at this pose are not finite ({x}); fix: give a pose nearer neutral");
        }
        if args.json {
            let doc = serde_json::json!({
                "pose": pose,
                "legs_m": legs.lengths_m,
                "actuators_m": legs.actuator_m,
                "leg_velocities_mps": rates,
                "reachable": violations.is_empty(),
                "violations": violations,
            });
            println!("{}", serde_json::to_string_pretty(&doc)?);
        } else {
            println!(
                "| leg | length [m] | actuator [m] | stroke [m] |{}",
                if rates.is_some() { " rate [m/s] |" } else { "" }
            );
            println!(
                "|---|---|---|---|{}",
                if rates.is_some() { "---|" } else { "" }
            );
            for (i, leg) in m.legs.iter().enumerate() {
                let (lo, hi) = leg.length_range_m();
                let rate = rates.map_or(String::new(), |r| format!(" {:.4} |", r[i]));
                println!(
                    "| {} | {:.5} | {:.5} | {lo:.3}–{hi:.3} |{rate}",
                    leg.name, legs.lengths_m[i], legs.actuator_m[i]
                );
            }
            if violations.is_empty() {
                println!("reachable: every leg, joint and rail inside its limits");
            }
            for v in &violations {
                println!(
                    "violated: {} {:?}: {:.5} against {:.5} (margin {:.5})",
                    v.element, v.kind, v.value, v.limit, v.margin
                );
            }
        }
        return Ok(());
    }
    let ranges = m.single_dof_ranges();
    let cfg = CueingConfig::default();
    let half = table_i_box(&cfg);
    let fraction = m.box_reachable_fraction(&half, args.samples, 1);
    let joints: Vec<serde_json::Value> = m
        .robot
        .joints
        .iter()
        .filter(|j| j.joint_type != urdf_rs_type_fixed())
        .map(|j| serde_json::json!({ "name": j.name, "type": format!("{:?}", j.joint_type).to_lowercase(), "lower": j.limit.lower, "upper": j.limit.upper, "velocity": j.limit.velocity, "effort": j.limit.effort }))
        .collect();
    if args.json {
        let doc = serde_json::json!({
            "urdf": m.path,
            "joints": joints,
            "loop_joints": m.loops.iter().map(|l| serde_json::json!({"name": l.name, "type": l.kind, "parent": l.parent_link, "child": l.child_link, "cone_limit": l.cone_limit_rad})).collect::<Vec<_>>(),
            "single_dof": ranges,
            "table_i_box": half,
            "box_samples": args.samples,
            "box_reachable_fraction": fraction,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!(
        "{}: {} joints ({} moving), {} loop closures\n",
        m.path.display(),
        m.robot.joints.len(),
        joints.len(),
        m.loops.len()
    );
    println!("| joint | type | lower | upper | velocity | effort |");
    println!("|---|---|---|---|---|---|");
    for j in m
        .robot
        .joints
        .iter()
        .filter(|j| j.joint_type != urdf_rs_type_fixed())
    {
        let t = format!("{:?}", j.joint_type).to_lowercase();
        if t == "floating" {
            println!("| {} | floating | – | – | – | – |", j.name);
        } else {
            let unit = if t == "prismatic" {
                ("m", "m/s", "N")
            } else {
                ("rad", "rad/s", "N·m")
            };
            println!(
                "| {} | {t} | {:.4} {} | {:.4} {} | {:.3} {} | {:.0} {} |",
                j.name,
                j.limit.lower,
                unit.0,
                j.limit.upper,
                unit.0,
                j.limit.velocity,
                unit.1,
                j.limit.effort,
                unit.2
            );
        }
    }
    for l in &m.loops {
        println!(
            "| {} | {} (loop, {} → {}) | cone ±{:.1}° | | | |",
            l.name,
            l.kind,
            l.parent_link,
            l.child_link,
            l.cone_limit_rad.to_degrees()
        );
    }
    println!("\nSingle-DOF range from neutral (first limit reached):\n");
    println!("| DOF | min | max | Table I | limited by (min / max) |");
    println!("|---|---|---|---|---|");
    let need = half.to_vector();
    for (i, r) in ranges.iter().enumerate() {
        let (k, unit) = if i < 3 {
            (1.0, "m")
        } else {
            (1f64.to_degrees(), "°")
        };
        let ok = if r.min <= -need[i] && r.max >= need[i] {
            ""
        } else {
            " (short of Table I)"
        };
        println!(
            "| {} | {:.4} {unit} | {:.4} {unit} | ±{:.3} {unit}{ok} | {} / {} |",
            r.dof,
            r.min * k,
            r.max * k,
            need[i] * k,
            r.limited_by[0],
            r.limited_by[1]
        );
    }
    println!("\nReachable share of the full Table I box (x, y, z, roll, pitch, yaw): {:.2} % of {} uniform samples", fraction * 100.0, args.samples);
    Ok(())
}

fn urdf_rs_type_fixed() -> mechanism::UrdfJointType {
    mechanism::UrdfJointType::Fixed
}

pub use eval::reach::{check_reach, ReachReport};
