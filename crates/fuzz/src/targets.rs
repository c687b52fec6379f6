//! The inputs of each target and what counts as a sound outcome.

use std::path::{Path, PathBuf};

use crate::mutate::{mutate_bytes, mutate_text, SplitMix64};
use crate::{Target, Verdict};

const SCENARIOS: [&str; 10] = [
    include_str!("../../../scenarios/urban.toml"),
    include_str!("../../../scenarios/highway.toml"),
    include_str!("../../../scenarios/slalom.toml"),
    include_str!("../../../scenarios/iso3888_double_lane_change.toml"),
    include_str!("../../../scenarios/emergency_braking.toml"),
    include_str!("../../../scenarios/step_surge.toml"),
    include_str!("../../../scenarios/faults/command_freeze.toml"),
    include_str!("../../../scenarios/faults/leg_runaway.toml"),
    include_str!("../../../scenarios/faults/leg_stall.toml"),
    include_str!("../../../scenarios/faults/rail_brake.toml"),
];
const URDF: &str = include_str!("../../../assets/urdf/ultimate8.urdf");
const COMMANDS: &str = include_str!("../../../scenarios/replay/washout_surge_commands.csv");
const SUITE: &str = include_str!("../../../scenarios/suite.toml");

/// `[check]` keys and `[[variant]]` sweeps added to a bundled scenario for the check target.
const CHECK_EXTRA: &str = r#"
[[variant]]
name = "braking"
strategy = "braking"
tilt_rate_limit_dps = 2.0

[[variant]]
name = "weights"
weights = { specific_force = 2.0, angular_rate = 5.0, hexapod_move = 0.02 }
horizon = [{ step_s = 0.01, count = 10 }, { step_s = 0.1, count = 40 }]
moves = [0, 5, 20]
feedback = { velocity_gain = 0.2 }
"#;

const CLI_STRINGS: [&str; 12] = [
    "leg_stall:3@12.5",
    "leg_runaway:6@0",
    "command_freeze@4",
    "rail_brake:y@1.25",
    "2/4",
    "1/1",
    "10/12",
    "iso",
    "follow",
    "eye=8,-8,5 target=0,0,1 fov=45",
    "eye=0.5,-3,1.6 target=0,0,1.2",
    "fov=60",
];

/// The well-formed inputs and a scratch folder for inputs that must be files.
pub struct Harness {
    dir: PathBuf,
    csv_base: String,
    csv_scenario: String,
    check_base: String,
    mcap_base: Vec<u8>,
}

fn finite_trace(t: &scenario::VehicleTrace) -> Result<Verdict, String> {
    if t.len() > scenario::MAX_SAMPLES || t.is_empty() {
        return Ok(Verdict::NonFinite(format!(
            "a trace of {} samples",
            t.len()
        )));
    }
    let bad = t
        .specific_force_mps2
        .iter()
        .chain(&t.angular_rate_radps)
        .flatten()
        .find(|x| !x.is_finite());
    Ok(match bad {
        Some(x) => Verdict::NonFinite(format!("trace sample {x}")),
        None if !(t.ts_s.is_finite() && t.ts_s > 0.0) => {
            Verdict::NonFinite(format!("sample period {}", t.ts_s))
        }
        None => Verdict::Accepted,
    })
}

impl Harness {
    /// Builds the corpus; `dir` is a scratch folder (inputs that must be files are written
    /// there and removed again).
    pub fn new(dir: &Path) -> Result<Self, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let surge = scenario::Scenario::from_toml_str(SCENARIOS[5], Path::new("step_surge.toml"))
            .map_err(|e| e.to_string())?;
        let t = &surge.vehicle;
        let mut csv = String::from("t,f_x,f_y,f_z,w_x,w_y,w_z\n");
        for k in 0..t.len().min(300) {
            let (f, w) = (t.specific_force_mps2[k], t.angular_rate_radps[k]);
            csv += &format!(
                "{:.2},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
                t.time_s(k),
                f[0],
                f[1],
                f[2],
                w[0],
                w[1],
                w[2]
            );
        }
        let csv_scenario = format!(
            "name = \"trace\"\nduration_s = {:.2}\nsample_rate_hz = 100.0\n\n[vehicle]\ncsv = \"CSV\"\n",
            (t.len().min(300) - 1) as f64 * t.ts_s
        );
        let mcap_base = Self::recording(dir, &surge)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            csv_base: csv,
            csv_scenario,
            check_base: format!("{}\n{CHECK_EXTRA}", SCENARIOS[5]),
            mcap_base,
        })
    }

    /// A real recording: half a second of the step on the ideal plant.
    fn recording(dir: &Path, scen: &scenario::Scenario) -> Result<Vec<u8>, String> {
        let s = |e: &dyn std::fmt::Display| e.to_string();
        let mech =
            mechanism::Mechanism::from_str(URDF, Path::new("ultimate8.urdf")).map_err(|e| s(&e))?;
        let cfg = cueing::CueingConfig::from_table(&scen.cueing).map_err(|e| s(&e))?;
        let trace = scen.window_checked(0.5).map_err(|e| s(&e))?;
        let result = cueing::run(&trace, &cfg, &mut |_, _| {}).map_err(|e| s(&e))?;
        let (signals, ideal) = eval::signals(&result, None, &cfg).map_err(|e| s(&e))?;
        let path = dir.join("base.mcap");
        eval::recording::record_run(
            &path,
            &eval::recording::RunRecording {
                scenario: &scen.name,
                scenario_file: &scen.path,
                plant: "ideal",
                cfg: &cfg,
                result: &result,
                twin: None,
                signals: &signals,
                ideal_states: ideal.as_deref(),
                mech: &mech,
                documents: &[],
            },
        )
        .map_err(|e| s(&e))?;
        let bytes = std::fs::read(&path).map_err(|e| s(&e))?;
        let _ = std::fs::remove_file(&path);
        Ok(bytes)
    }

    /// One input of `target`: `Ok(verdict)` when it was read, `Err(message)` when refused.
    pub fn one(&self, target: Target, rng: &mut SplitMix64, k: u64) -> Result<Verdict, String> {
        match target {
            Target::Scenario => self.scenario(rng),
            Target::CsvTrace => self.csv_trace(rng, k),
            Target::Urdf => self.urdf(rng),
            Target::Check => self.check(rng, k),
            Target::Cli => self.cli(rng, k),
            Target::Mcap => self.mcap(rng),
            Target::Commands => self.commands(rng, k),
            Target::Packet => packet(rng),
        }
    }

    fn scenario(&self, rng: &mut SplitMix64) -> Result<Verdict, String> {
        let text = {
            let base: &str = SCENARIOS[rng.below(SCENARIOS.len())];
            mutate_text(base, rng)
        };
        let scen = scenario::Scenario::from_toml_str(&text, Path::new("fuzz.toml"))
            .map_err(|e| e.to_string())?;
        cueing::CueingConfig::from_table(&scen.cueing).map_err(|e| e.to_string())?;
        finite_trace(&scen.vehicle)
    }

    /// Writes `files` (name, text) into a folder of input `k`, runs `f` on it, removes it.
    fn with_files<T>(
        &self,
        k: u64,
        files: &[(&str, &str)],
        f: impl FnOnce(&Path) -> T,
    ) -> Result<T, String> {
        let d = self.dir.join(format!("in{k}"));
        std::fs::create_dir_all(&d).map_err(|e| format!("scratch {}: {e}", d.display()))?;
        for (name, text) in files {
            std::fs::write(d.join(name), text).map_err(|e| format!("scratch: {e}"))?;
        }
        let out = f(&d);
        let _ = std::fs::remove_dir_all(&d);
        Ok(out)
    }

    fn csv_trace(&self, rng: &mut SplitMix64, k: u64) -> Result<Verdict, String> {
        let csv = mutate_text(&self.csv_base, rng);
        let mut scen = self.csv_scenario.replace("CSV", "trace.csv");
        if rng.below(8) == 0 {
            scen = mutate_text(&scen, rng);
        }
        let loaded = self.with_files(k, &[("s.toml", &scen), ("trace.csv", &csv)], |d| {
            scenario::Scenario::load(d.join("s.toml")).map_err(|e| e.to_string())
        })??;
        finite_trace(&loaded.vehicle)
    }

    fn urdf(&self, rng: &mut SplitMix64) -> Result<Verdict, String> {
        let text = mutate_text(URDF, rng);
        let mech = mechanism::Mechanism::from_str(&text, Path::new("fuzz.urdf"))
            .map_err(|e| e.to_string())?;
        let neutral = mechanism::Pose8::default();
        let legs = mech.inverse(&neutral.hexapod);
        if let Some(x) = legs.lengths_m.iter().find(|x| !x.is_finite()) {
            return Ok(Verdict::NonFinite(format!("leg length at neutral {x}")));
        }
        for (name, pose) in mech.link_poses(&neutral) {
            let t = pose.translation.vector;
            if !(t.iter().all(|x| x.is_finite())
                && pose.rotation.coords.iter().all(|x| x.is_finite()))
            {
                return Ok(Verdict::NonFinite(format!("link {name} at neutral")));
            }
        }
        // the twin's world is where a mechanism the validation let through used to panic
        twin::Twin::new(&mech, twin::TwinConfig::default()).map_err(|e| e.to_string())?;
        Ok(Verdict::Accepted)
    }

    fn check(&self, rng: &mut SplitMix64, k: u64) -> Result<Verdict, String> {
        let text = mutate_text(&self.check_base, rng);
        let suite = if rng.below(4) == 0 {
            mutate_text(SUITE, rng)
        } else {
            SUITE.to_string()
        };
        let cases = self.with_files(k, &[("s.toml", &text), ("suite.toml", &suite)], |d| {
            eval::discover(&[d.join("s.toml")]).map_err(|e| e.to_string())
        })??;
        for c in &cases {
            cueing::CueingConfig::from_table(&c.cueing).map_err(|e| e.to_string())?;
            if let Some(x) = c
                .criteria
                .thresholds
                .named()
                .iter()
                .find(|(_, x)| !x.is_finite())
            {
                return Ok(Verdict::NonFinite(format!("threshold {x:?}")));
            }
            if c.folder.contains('/') || c.folder.starts_with('.') || c.folder.is_empty() {
                return Ok(Verdict::NonFinite(format!("case folder `{}`", c.folder)));
            }
        }
        Ok(Verdict::Accepted)
    }

    fn cli(&self, rng: &mut SplitMix64, k: u64) -> Result<Verdict, String> {
        let text = {
            let base: &str = CLI_STRINGS[rng.below(CLI_STRINGS.len())];
            mutate_text(base, rng)
        };
        match k % 3 {
            0 => {
                let (_, t) = twin::parse_fault(&text).map_err(|e| e.to_string())?;
                Ok(if t.is_finite() && t >= 0.0 {
                    Verdict::Accepted
                } else {
                    Verdict::NonFinite(format!("fault time {t}"))
                })
            }
            1 => {
                let s: eval::Shard = text.parse()?;
                Ok(if s.index >= 1 && s.index <= s.count {
                    Verdict::Accepted
                } else {
                    Verdict::NonFinite(format!("shard {}/{}", s.index, s.count))
                })
            }
            _ => camera(&text),
        }
    }

    fn commands(&self, rng: &mut SplitMix64, k: u64) -> Result<Verdict, String> {
        let text = mutate_text(COMMANDS, rng);
        let trace = self.with_files(k, &[("c.csv", &text)], |d| {
            scenario::CommandTrace::load_csv(&d.join("c.csv"), 0.01).map_err(|e| e.to_string())
        })??;
        let limit = scenario::commands::MAX_COMMAND_ACCEL_MPS2;
        Ok(
            match trace.accel.iter().flatten().find(|a| !(a.abs() <= limit)) {
                Some(a) => Verdict::NonFinite(format!("command acceleration {a}")),
                None if trace.len() < 2 || trace.len() > scenario::MAX_SAMPLES => {
                    Verdict::NonFinite(format!("{} ticks", trace.len()))
                }
                None => Verdict::Accepted,
            },
        )
    }

    fn mcap(&self, rng: &mut SplitMix64) -> Result<Verdict, String> {
        let bytes = mutate_bytes(&self.mcap_base, rng);
        record::verify_bytes(&bytes).map_err(|e| e.to_string())?;
        Ok(Verdict::Accepted)
    }
}

#[cfg(feature = "render")]
fn camera(text: &str) -> Result<Verdict, String> {
    let c: render::CameraSpec = text
        .parse()
        .map_err(|e: render::RenderError| e.to_string())?;
    Ok(match c {
        render::CameraSpec::Fixed(cam) => {
            let ok = cam
                .eye
                .iter()
                .chain(cam.target.iter())
                .all(|x| x.is_finite())
                && cam.fov_deg.is_finite();
            if ok {
                Verdict::Accepted
            } else {
                Verdict::NonFinite(format!("camera {cam:?}"))
            }
        }
        _ => Verdict::Accepted,
    })
}

#[cfg(not(feature = "render"))]
fn camera(text: &str) -> Result<Verdict, String> {
    // without the renderer there is no camera parser: fuzz the fault parser instead
    twin::parse_fault(text).map_err(|e| e.to_string())?;
    Ok(Verdict::Accepted)
}

/// A valid datagram of every kind, mutated, through the server's decoder; what it accepts
/// must be finite (the ranges are the decoder's own to check).
fn packet(rng: &mut SplitMix64) -> Result<Verdict, String> {
    use live::{Command, Encoding, Incoming};
    let command = Incoming::Command(Command {
        seq: 7,
        sent_s: 0.07,
        pos: [0.01, -0.02, 0.03, 0.0, 0.1, 0.01, -0.01, 0.02],
        vel: [0.1; 8],
        acc: [-1.5, 0.5, 2.0, -0.25, 0.0, 0.1, 0.2, -0.3],
    });
    let vehicle = Incoming::Vehicle {
        seq: 8,
        sent_s: 0.08,
        sample: cueing::live::VehicleSample {
            specific_force_mps2: [-2.0, 1.0, 9.81],
            angular_rate_radps: [0.0, 0.01, 0.2],
            speed_mps: 12.0,
        },
    };
    let end = Incoming::End {
        seq: 9,
        sent_s: 0.09,
    };
    let base = [command, vehicle, end][rng.below(3)];
    let enc = if rng.below(2) == 0 {
        Encoding::Binary
    } else {
        Encoding::Json
    };
    let bytes = mutate_bytes(&base.encode(enc), rng);
    let (p, _) = live::packet::decode(&bytes).map_err(|e| e.to_string())?;
    let values: Vec<f64> = match p {
        Incoming::Command(c) => c.pos.iter().chain(&c.vel).chain(&c.acc).copied().collect(),
        Incoming::Vehicle { sample, sent_s, .. } => sample
            .specific_force_mps2
            .iter()
            .chain(&sample.angular_rate_radps)
            .copied()
            .chain([sent_s])
            .collect(),
        Incoming::End { sent_s, .. } => vec![sent_s],
    };
    Ok(match values.iter().find(|x| !x.is_finite()) {
        Some(x) => Verdict::NonFinite(format!("packet value {x}")),
        None => Verdict::Accepted,
    })
}
