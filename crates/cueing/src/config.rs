//! Run configuration: the MCA, its MPC tuning, platform limits and the ideal plant.
//!
//! Every field has a documented default; a scenario's `[cueing]` table or a CLI flag overrides
//! any of them. Units are SI (m, rad, s); angles are radians everywhere except the few fields
//! whose name ends in `_deg` / `_dps`.

use serde::{Deserialize, Serialize};
use vestibular::Preset;

use crate::CueingError;

/// The eight platform DOFs, in the order used by every 8-element array in this crate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dof {
    RailX,
    RailY,
    X,
    Y,
    Z,
    Roll,
    Pitch,
    Yaw,
}

impl Dof {
    pub const ALL: [Dof; 8] = [
        Dof::RailX,
        Dof::RailY,
        Dof::X,
        Dof::Y,
        Dof::Z,
        Dof::Roll,
        Dof::Pitch,
        Dof::Yaw,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    /// The hexapod pose coordinate `[x, y, z, roll, pitch, yaw]` this DOF is (`None`: a rail).
    pub fn hexapod_index(self) -> Option<usize> {
        self.index().checked_sub(2)
    }

    pub fn name(self) -> &'static str {
        match self {
            Dof::RailX => "rail_x",
            Dof::RailY => "rail_y",
            Dof::X => "x",
            Dof::Y => "y",
            Dof::Z => "z",
            Dof::Roll => "roll",
            Dof::Pitch => "pitch",
            Dof::Yaw => "yaw",
        }
    }

    /// SI unit of the DOF's position ("m" or "rad").
    pub fn unit(self) -> &'static str {
        match self {
            Dof::Roll | Dof::Pitch | Dof::Yaw => "rad",
            _ => "m",
        }
    }

    pub fn is_rail(self) -> bool {
        matches!(self, Dof::RailX | Dof::RailY)
    }

    pub fn is_tilt(self) -> bool {
        matches!(self, Dof::Roll | Dof::Pitch)
    }
}

/// Symmetric limits of one DOF: |position|, |velocity|, |acceleration|, in m, m/s, m/s²
/// (rad, rad/s, rad/s² for rotations).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DofLimits {
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// Limits of all eight DOFs, Table I of the paper by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    pub rail_x: DofLimits,
    pub rail_y: DofLimits,
    pub x: DofLimits,
    pub y: DofLimits,
    pub z: DofLimits,
    pub roll: DofLimits,
    pub pitch: DofLimits,
    pub yaw: DofLimits,
}

impl Default for Limits {
    /// Table I of the paper (Renault ULTIMATE). Yaw velocity reads "60°/s²" in the table; it is
    /// taken as 60°/s, the only reading consistent with its column.
    fn default() -> Self {
        let d = |p: f64, v: f64, a: f64| DofLimits {
            position: p,
            velocity: v,
            acceleration: a,
        };
        let r = f64::to_radians;
        Self {
            x: d(0.28, 0.7, 7.5),
            y: d(0.26, 0.7, 7.5),
            z: d(0.20, 0.4, 5.0),
            roll: d(r(15.0), r(40.0), r(300.0)),
            pitch: d(r(15.0), r(40.0), r(300.0)),
            yaw: d(r(15.0), r(60.0), r(600.0)),
            rail_x: d(2.6, 2.0, 5.0),
            rail_y: d(2.6, 3.0, 5.0),
        }
    }
}

impl Limits {
    pub fn get(&self, dof: Dof) -> DofLimits {
        match dof {
            Dof::RailX => self.rail_x,
            Dof::RailY => self.rail_y,
            Dof::X => self.x,
            Dof::Y => self.y,
            Dof::Z => self.z,
            Dof::Roll => self.roll,
            Dof::Pitch => self.pitch,
            Dof::Yaw => self.yaw,
        }
    }

    /// The velocity bound the MPC plans with: tilt DOFs are held under the tilt-rate threshold.
    pub fn planning_velocity(&self, dof: Dof, tilt_rate_limit_radps: f64) -> f64 {
        let v = self.get(dof).velocity;
        if dof.is_tilt() {
            v.min(tilt_rate_limit_radps)
        } else {
            v
        }
    }
}

/// Which motion cueing algorithm drives the platform.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mca {
    #[default]
    Mpc,
    Classical,
    /// The whole-drive optimum inside the workspace, planned before the drive
    /// ([`crate::scripted`]): not causal.
    Scripted,
}

/// What an MCA knows of the drive when it commands a tick: the label on every run's outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Knowledge {
    /// The past and the present only: what a live simulator has.
    #[default]
    Causal,
    /// The present and the road ahead (`preview = "route"`): what a simulator with the
    /// scenario's map has.
    Road,
    /// The drive's future, read by the MPC's preview (`preview = "oracle"`): validation only.
    Oracle,
    /// The whole drive, planned before it starts (`mca = "scripted"`).
    Scripted,
}

/// The feasibility strategies of Section IV of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// Box constraints on every predicted step ("normal constraints").
    Normal,
    /// Normal, plus the DARE terminal weight P (S4).
    NormalP,
    /// x(N) = 0 for the platform states (S1).
    ZeroTerminal,
    /// Terminal washout set, eq. (19).
    Invariant,
    /// Invariant set plus terminal weight P (S2).
    InvariantP,
    /// The braking law, eqs. (20)–(21), on every predicted step (S3).
    #[default]
    Braking,
}

impl Strategy {
    pub const ALL: [Strategy; 6] = [
        Strategy::ZeroTerminal,
        Strategy::Invariant,
        Strategy::InvariantP,
        Strategy::Braking,
        Strategy::Normal,
        Strategy::NormalP,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Strategy::Normal => "normal",
            Strategy::NormalP => "normal_p",
            Strategy::ZeroTerminal => "zero_terminal",
            Strategy::Invariant => "invariant",
            Strategy::InvariantP => "invariant_p",
            Strategy::Braking => "braking",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    pub fn terminal_weight(self) -> bool {
        matches!(self, Strategy::NormalP | Strategy::InvariantP)
    }

    pub fn invariant_set(self) -> bool {
        matches!(self, Strategy::Invariant | Strategy::InvariantP)
    }
}

/// How the reference is extended over the prediction horizon. Written `constant`,
/// `decay:TAU`, `stop:TAU`, `route:TAU`, `manoeuvre:TAU[:CONF]` (TAU, CONF in seconds) or
/// `oracle`, in `[cueing] preview` and `--preview`; the predictions themselves are in
/// [`crate::preview`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Preview {
    /// R_s = r(k) on every predicted step, eq. (16): causal.
    #[default]
    Constant,
    /// R_s = r(k)·e^(−t_s/τ) at a step ending t_s from now: the current cue is expected to
    /// fade with time constant `tau_s` (causal; a sustained cue is not chased to the stops).
    Decay { tau_s: f64 },
    /// `decay`, and while the vehicle brakes its longitudinal cue ends when the vehicle would
    /// stand still at its current deceleration (speed / deceleration): zero after that. Causal,
    /// from the vehicle's speed and acceleration now; `decay` where the speed is unknown.
    Stop { tau_s: f64 },
    /// The scenario's own future perceived motion. Not causal: only for offline validation,
    /// where the whole drive is known in advance.
    Oracle,
    /// The road ahead ([`scenario::Route`]: bends, stop lines) and the vehicle's speed now:
    /// f̂x and f̂y forecast from them, the rest of the current cue (what the driver does that
    /// the road does not explain) fading with `tau_s`, the other axes `decay`. Knows the road,
    /// never the drive's motion; `stop` where the drive has no road.
    Route { tau_s: f64 },
    /// The manoeuvre under way, read from the vehicle's own motion up to now (causal): a cue
    /// ramping towards zero (a turn's exit, a brake released) ends where its ramp reaches zero;
    /// a cue ramping away from zero (a turn's entry, a brake applied) goes on ramping for
    /// [`crate::preview::ONSET_RAMP_S`] and then holds; a braking car stops as with `stop`;
    /// what is held fades with `tau_s`. With `confidence_tau_s` the MPC's cue weight fades
    /// along the horizon as the forecast's confidence ([`Preview::confidence_at`]); without it
    /// every step keeps the paper's weight (measured better: README, "Reference prediction").
    Manoeuvre {
        tau_s: f64,
        confidence_tau_s: Option<f64>,
    },
}

/// The default preview's decay time constant, s (see [`CueingConfig::default`]).
pub const DEFAULT_PREVIEW_TAU_S: f64 = 2.5;

/// Longest accepted decay time constant, s (beyond the 7.1 s horizon it is `constant`).
pub const MAX_DECAY_TAU_S: f64 = 600.0;

impl std::str::FromStr for Preview {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "preview `{s}`: write constant, oracle, route, manoeuvre, decay:TAU, stop:TAU, route:TAU, manoeuvre:TAU or manoeuvre:TAU:CONF with TAU and CONF in (0, {MAX_DECAY_TAU_S}] s, e.g. decay:2.5"
            )
        };
        let tau = |t: &str| -> Result<f64, String> {
            match t.trim().parse::<f64>() {
                Ok(tau) if tau.is_finite() && tau > 0.0 && tau <= MAX_DECAY_TAU_S => Ok(tau),
                _ => Err(bad()),
            }
        };
        match s.trim() {
            "constant" => Ok(Preview::Constant),
            "oracle" => Ok(Preview::Oracle),
            "route" => Ok(Preview::Route {
                tau_s: DEFAULT_PREVIEW_TAU_S,
            }),
            "manoeuvre" => Ok(Preview::Manoeuvre {
                tau_s: DEFAULT_PREVIEW_TAU_S,
                confidence_tau_s: None,
            }),
            other => match other.split_once(':') {
                Some(("decay", t)) => Ok(Preview::Decay { tau_s: tau(t)? }),
                Some(("stop", t)) => Ok(Preview::Stop { tau_s: tau(t)? }),
                Some(("route", t)) => Ok(Preview::Route { tau_s: tau(t)? }),
                Some(("manoeuvre", t)) => {
                    let (t, conf) = match t.split_once(':') {
                        Some((t, c)) => (t, Some(tau(c)?)),
                        None => (t, None),
                    };
                    Ok(Preview::Manoeuvre {
                        tau_s: tau(t)?,
                        confidence_tau_s: conf,
                    })
                }
                _ => Err(bad()),
            },
        }
    }
}

impl TryFrom<String> for Preview {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl From<Preview> for String {
    fn from(p: Preview) -> String {
        p.to_string()
    }
}

impl std::fmt::Display for Preview {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Preview::Constant => write!(f, "constant"),
            Preview::Decay { tau_s } => write!(f, "decay:{tau_s}"),
            Preview::Stop { tau_s } => write!(f, "stop:{tau_s}"),
            Preview::Oracle => write!(f, "oracle"),
            Preview::Route { tau_s } => write!(f, "route:{tau_s}"),
            Preview::Manoeuvre {
                tau_s,
                confidence_tau_s: None,
            } => write!(f, "manoeuvre:{tau_s}"),
            Preview::Manoeuvre {
                tau_s,
                confidence_tau_s: Some(c),
            } => write!(f, "manoeuvre:{tau_s}:{c}"),
        }
    }
}

impl Preview {
    /// The weight of the current reference at a step ending `t_s` from now (`None`: the
    /// prediction changes from tick to tick and is asked for step by step).
    pub fn weight_at(self, t_s: f64) -> Option<f64> {
        match self {
            Preview::Constant => Some(1.0),
            Preview::Decay { tau_s } => Some((-t_s / tau_s).exp()),
            Preview::Stop { .. }
            | Preview::Oracle
            | Preview::Route { .. }
            | Preview::Manoeuvre { .. } => None,
        }
    }

    /// How much the MPC trusts this preview's forecast `t_s` ahead, in (0, 1]: the factor on
    /// the cue weight of a step ending there, `e^(−t/CONF)` for `manoeuvre:TAU:CONF`; every
    /// other preview keeps the paper's equal weights (1).
    pub fn confidence_at(self, t_s: f64) -> f64 {
        match self {
            Preview::Manoeuvre {
                confidence_tau_s: Some(c),
                ..
            } => (-t_s.max(0.0) / c).exp(),
            _ => 1.0,
        }
    }
}

/// What the MPC keeps the platform inside. Written `boxes` or `legs` in `[cueing] constraints`
/// and `--constraints`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Constraints {
    /// Table I's per-axis boxes, one MPC per channel: the paper's formulation (Table III).
    Boxes,
    /// The boxes and the machine's own workspace: one coupled hexapod MPC with the six leg
    /// strokes, leg speeds, a leg-space braking law and the head's felt tilt rates along the
    /// horizon (see [`crate::coupled`]). The default.
    #[default]
    Legs,
}

impl Constraints {
    pub const ALL: [Constraints; 2] = [Constraints::Boxes, Constraints::Legs];

    pub fn name(self) -> &'static str {
        match self {
            Constraints::Boxes => "boxes",
            Constraints::Legs => "legs",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// The leg rows of the coupled MPC ([`Constraints::Legs`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LegConstraints {
    /// Every linearised leg-length row keeps this far inside the stroke, m: the room the
    /// linearisation error needs (measured by `cuetwin study margin --constraints legs`).
    pub margin_m: f64,
    /// Leg speeds are planned within this fraction of each leg's speed limit.
    pub speed_fraction: f64,
}

impl Default for LegConstraints {
    fn default() -> Self {
        Self {
            margin_m: 0.01,
            speed_fraction: 0.9,
        }
    }
}

/// The QP backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpBackend {
    /// Warm-started dual active set (ours): the real-time default.
    #[default]
    ActiveSet,
    /// Interior point with infeasibility certificates (clarabel): the certifying reference.
    Clarabel,
}

impl QpBackend {
    pub const ALL: [QpBackend; 2] = [QpBackend::ActiveSet, QpBackend::Clarabel];

    pub fn name(self) -> &'static str {
        match self {
            QpBackend::ActiveSet => "active-set",
            QpBackend::Clarabel => "clarabel",
        }
    }
}

/// Which rows seed an active-set solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarmStart {
    /// The previous tick's active rows, as they are. With move blocking the input blocks sit at
    /// fixed prediction steps, so the active pattern stays on the same rows: measured on slalom,
    /// 81 % of longitudinal solves end on their seed (median 1 iteration).
    #[default]
    SameRows,
    /// Each active row moved to the row of the step nearest its time one tick later (the
    /// receding-horizon shift). Measured on slalom: 1.4 % held, median 20 iterations — the
    /// blocking does not shift with time, so this seeds the wrong rows.
    TimeShifted,
}

/// One segment of the non-uniform prediction window: `count` steps of `step_s` seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HorizonSegment {
    pub step_s: f64,
    pub count: usize,
}

/// Cost weights of eq. (14). Platform weights multiply the square of the quantity divided by its
/// limit, so they are dimensionless and comparable across DOFs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Weights {
    /// Q_δ on perceived specific force error, per (m/s²)².
    pub specific_force: f64,
    /// Q_δ on perceived angular rate error, per (rad/s)².
    pub angular_rate: f64,
    /// Q_q on hexapod translation (x, y, z) position / limit.
    pub hexapod_position: f64,
    pub hexapod_velocity: f64,
    /// Q_q on rail position / limit: lower than the hexapod's, so the rails carry the
    /// low-frequency motion and the hexapod keeps its stroke for onsets.
    pub rail_position: f64,
    pub rail_velocity: f64,
    /// Q_q on hexapod rotation angle / limit (tilt and yaw).
    pub rotation_angle: f64,
    pub rotation_rate: f64,
    /// Q_q on every DOF's acceleration / limit (the u(k−1) part of the state).
    pub acceleration: f64,
    /// Q_λ on each hexapod input increment / acceleration limit.
    pub hexapod_move: f64,
    /// Q_λ on rail increments: higher than the hexapod's, so onsets go to the hexapod.
    pub rail_move: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Self {
            specific_force: 1.0,
            angular_rate: 10.0,
            hexapod_position: 0.5,
            hexapod_velocity: 0.05,
            rail_position: 0.05,
            rail_velocity: 0.01,
            rotation_angle: 0.01,
            rotation_rate: 0.01,
            acceleration: 0.001,
            hexapod_move: 0.01,
            rail_move: 0.1,
        }
    }
}

/// Soft constraints: position and velocity boxes relaxed by one slack per DOF and quantity,
/// penalised by `l1·s + l2·s²`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SoftConstraints {
    pub enabled: bool,
    pub l1: f64,
    pub l2: f64,
}

impl Default for SoftConstraints {
    fn default() -> Self {
        Self {
            enabled: false,
            l1: 1e3,
            l2: 1e5,
        }
    }
}

/// Braking-law parameters of eqs. (20)–(21).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BrakingLaw {
    pub c_v: f64,
    pub c_a: f64,
    pub t_s: f64,
}

impl Default for BrakingLaw {
    /// The default MCA's: the paper's horizon T with half its gains, which in the coupled
    /// MPC cue better on most scenario-axes (README, "The default MCA").
    fn default() -> Self {
        Self {
            c_v: 2.0,
            c_a: 1.0,
            t_s: 1.2,
        }
    }
}

impl BrakingLaw {
    /// The paper's braking law (Section IV): c_v = 4, c_a = 2, T = 1.2 s.
    pub fn paper() -> Self {
        Self {
            c_v: 4.0,
            c_a: 2.0,
            t_s: 1.2,
        }
    }
}

/// Invariant-set parameters of eq. (19).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InvariantSet {
    /// Washout deceleration threshold for translations, m/s² (the paper's a_s).
    pub a_s_mps2: f64,
    /// Its angle analogue, rad/s²: the tilt acceleration that changes the tilt-induced specific
    /// force by a_s per second at 1 g is a_s/g rad/s²; the default uses that value.
    pub alpha_s_radps2: f64,
    /// Chords of the parabola p = p_max − v²/(2 a_s) that make the set polyhedral (an inner
    /// approximation, so the linear set never admits a state the parabola rejects).
    pub chords: usize,
}

impl Default for InvariantSet {
    fn default() -> Self {
        Self {
            a_s_mps2: 0.2,
            alpha_s_radps2: 0.2 / scenario::STANDARD_GRAVITY_MPS2,
            chords: 4,
        }
    }
}

/// Classical washout (TU Delft SIMONA-style defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClassicalParams {
    /// Gain on specific force before filtering.
    pub gain_specific_force: f64,
    /// Gain on angular rate before filtering.
    pub gain_angular_rate: f64,
    /// Second-order high-pass natural frequencies on x, y, z, rad/s (ζ = 1): the whole
    /// translational cue.
    pub hp_omega_radps: [f64; 3],
    /// High-pass of the part of x and y the hexapod takes, rad/s; the rails take the band
    /// between this and `hp_omega_radps` (their stroke is ten times the hexapod's).
    pub hexapod_hp_omega_radps: [f64; 2],
    /// Third-order break frequency that returns the position to neutral, rad/s.
    pub hp_break_radps: f64,
    /// Tilt-coordination low-pass natural frequency, rad/s, and damping.
    pub tilt_lp_omega_radps: f64,
    pub tilt_lp_zeta: f64,
    /// First-order high-pass on rotations, rad/s.
    pub rot_hp_omega_radps: f64,
}

impl Default for ClassicalParams {
    fn default() -> Self {
        Self {
            gain_specific_force: 0.6,
            gain_angular_rate: 0.6,
            hp_omega_radps: [0.8, 1.0, 1.0],
            hexapod_hp_omega_radps: [2.5, 2.5],
            hp_break_radps: 0.2,
            tilt_lp_omega_radps: 2.0,
            tilt_lp_zeta: 1.0,
            rot_hp_omega_radps: 1.0,
        }
    }
}

/// The whole cueing configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CueingConfig {
    pub mca: Mca,
    pub strategy: Strategy,
    pub vestibular: Preset,
    /// Use the X/Y rails (3-input translational channels); false gives the paper's 2-input form.
    pub rails: bool,
    pub horizon: Vec<HorizonSegment>,
    /// Prediction steps at which the input may change (move blocking); must start with 0.
    pub moves: Vec<usize>,
    pub preview: Preview,
    pub weights: Weights,
    pub limits: Limits,
    /// Tilt-coordination rate threshold, deg/s.
    pub tilt_rate_limit_dps: f64,
    pub soft: SoftConstraints,
    pub braking: BrakingLaw,
    pub invariant: InvariantSet,
    pub classical: ClassicalParams,
    pub qp: QpBackend,
    pub warm_start: WarmStart,
    pub constraints: Constraints,
    pub legs: LegConstraints,
    /// Unmodelled first-order lag of the ideal plant on commanded accelerations, s (0 = exact).
    pub plant_lag_s: f64,
    /// Real-time budget of one tick's solve, s (wall clock: reported, judged only on request).
    pub tick_budget_s: f64,
    /// Deterministic real-time budget of one tick: the four channels' solver iterations
    /// together. Calibrated once against `tick_budget_s` (see the README, "Real-time budget").
    pub tick_iteration_budget: u32,
    /// How the MPC's initial state is taken from the plant's measurement.
    pub feedback: Feedback,
    /// Pass every command through [`crate::safety_filter`] before the plant (false: the MCA's
    /// raw commands, for studies of the MCA alone; the paper's MCA has no filter).
    pub safety_filter: bool,
}

/// The MPC's state feedback: each tick the initial state is the one-tick prediction of the
/// double-integrator model from the last estimate and command, corrected towards the measured
/// position and velocity by these gains (1 = the raw measurement, 0 = open loop). A gain below
/// one low-passes what the model does not predict: on the twin the raw measured velocities
/// carry the servos' ripple, and a first-step velocity row of the QP turns it into a deadbeat
/// loop (measured on urban / invariant: thousands of infeasible QPs with raw feedback).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Feedback {
    pub position_gain: f64,
    pub velocity_gain: f64,
}

impl Default for Feedback {
    fn default() -> Self {
        Self {
            position_gain: 1.0,
            velocity_gain: 0.1,
        }
    }
}

impl Default for CueingConfig {
    fn default() -> Self {
        Self {
            mca: Mca::Mpc,
            strategy: Strategy::Braking,
            vestibular: Preset::ReymondKemeny,
            rails: true,
            horizon: vec![
                HorizonSegment {
                    step_s: 0.01,
                    count: 10,
                },
                HorizonSegment {
                    step_s: 0.1,
                    count: 70,
                },
            ],
            // `cuetwin study moves` (braking law, all three paper scenarios): RMSE of f̂x and f̂y
            // rises monotonically from 3 to 20 moves — extra freedom lets the MPC chase the
            // constant-reference assumption (16) harder than the real, changing reference
            // rewards — and 3 moves beat 2 on two scenarios of three; it is also the smallest QP
            moves: vec![0, 10, 30],
            // the manoeuvre under way: on the coupled MPC better than `stop:2.5` on every paper
            // axis but highway f̂y on the twin (`study fidelity`, README "The default MCA");
            // the paper's (16) is `paper()`'s constant
            preview: Preview::Manoeuvre {
                tau_s: DEFAULT_PREVIEW_TAU_S,
                confidence_tau_s: None,
            },
            weights: Weights::default(),
            limits: Limits::default(),
            tilt_rate_limit_dps: 3.0,
            soft: SoftConstraints::default(),
            braking: BrakingLaw::default(),
            invariant: InvariantSet::default(),
            classical: ClassicalParams::default(),
            qp: QpBackend::ActiveSet,
            warm_start: WarmStart::SameRows,
            // the machine's own workspace, the head's felt tilt rates bounded (README, "The
            // default MCA"): every planned pose reachable by construction
            constraints: Constraints::Legs,
            legs: LegConstraints::default(),
            plant_lag_s: 0.0,
            tick_budget_s: 0.01,
            tick_iteration_budget: TICK_ITERATION_BUDGET,
            feedback: Feedback::default(),
            safety_filter: true,
        }
    }
}

/// Most prediction steps a horizon may have: the condensed QP grows with the square of it, and
/// 500 steps (five times the paper's 80) is already a 1 MB dense Hessian per channel.
pub const MAX_PREDICTION_STEPS: usize = 500;
/// Default [`CueingConfig::tick_iteration_budget`]: calibrated with `cuetwin bench` (see the
/// README, "Real-time budget").
pub const TICK_ITERATION_BUDGET: u32 = 400;
/// Most move-blocking instants (QP inputs per channel DOF).
pub const MAX_MOVES: usize = 100;
/// Most chords of the invariant set's parabola.
pub const MAX_CHORDS: usize = 64;

/// The accepted range of every numeric field, in SI units (what `validate` enforces before
/// anything is built). `(field, low, high, low inclusive)`: the high end is always inclusive.
/// The ranges are physical sanity, not tuning advice: a weight of 1e9 is odd but finite.
fn ranges(c: &CueingConfig) -> Vec<(String, f64, f64, f64, bool)> {
    let w = &c.weights;
    let mut r = vec![
        (
            "weights.specific_force".into(),
            w.specific_force,
            0.0,
            1e9,
            true,
        ),
        (
            "weights.angular_rate".into(),
            w.angular_rate,
            0.0,
            1e9,
            true,
        ),
        (
            "weights.hexapod_position".into(),
            w.hexapod_position,
            0.0,
            1e9,
            true,
        ),
        (
            "weights.hexapod_velocity".into(),
            w.hexapod_velocity,
            0.0,
            1e9,
            true,
        ),
        (
            "weights.rail_position".into(),
            w.rail_position,
            0.0,
            1e9,
            true,
        ),
        (
            "weights.rail_velocity".into(),
            w.rail_velocity,
            0.0,
            1e9,
            true,
        ),
        (
            "weights.rotation_angle".into(),
            w.rotation_angle,
            0.0,
            1e9,
            true,
        ),
        (
            "weights.rotation_rate".into(),
            w.rotation_rate,
            0.0,
            1e9,
            true,
        ),
        // the input weights make H positive definite: they must be > 0
        (
            "weights.acceleration".into(),
            w.acceleration,
            0.0,
            1e9,
            false,
        ),
        (
            "weights.hexapod_move".into(),
            w.hexapod_move,
            0.0,
            1e9,
            true,
        ),
        ("weights.rail_move".into(), w.rail_move, 0.0, 1e9, true),
        ("soft.l1".into(), c.soft.l1, 0.0, 1e12, true),
        ("soft.l2".into(), c.soft.l2, 0.0, 1e12, false),
        ("braking.c_v".into(), c.braking.c_v, 0.0, 1e3, false),
        ("braking.c_a".into(), c.braking.c_a, 0.0, 1e3, false),
        ("braking.t_s".into(), c.braking.t_s, 0.0, 60.0, false),
        (
            "invariant.a_s_mps2".into(),
            c.invariant.a_s_mps2,
            0.0,
            100.0,
            false,
        ),
        (
            "invariant.alpha_s_radps2".into(),
            c.invariant.alpha_s_radps2,
            0.0,
            100.0,
            false,
        ),
        (
            "classical.gain_specific_force".into(),
            c.classical.gain_specific_force,
            0.0,
            10.0,
            true,
        ),
        (
            "classical.gain_angular_rate".into(),
            c.classical.gain_angular_rate,
            0.0,
            10.0,
            true,
        ),
        (
            "classical.hp_break_radps".into(),
            c.classical.hp_break_radps,
            0.0,
            1e3,
            false,
        ),
        (
            "classical.tilt_lp_omega_radps".into(),
            c.classical.tilt_lp_omega_radps,
            0.0,
            1e3,
            false,
        ),
        (
            "classical.tilt_lp_zeta".into(),
            c.classical.tilt_lp_zeta,
            0.0,
            100.0,
            false,
        ),
        (
            "classical.rot_hp_omega_radps".into(),
            c.classical.rot_hp_omega_radps,
            0.0,
            1e3,
            false,
        ),
        (
            "tilt_rate_limit_dps".into(),
            c.tilt_rate_limit_dps,
            0.0,
            360.0,
            false,
        ),
        ("plant_lag_s".into(), c.plant_lag_s, 0.0, 10.0, true),
        ("legs.margin_m".into(), c.legs.margin_m, 0.0, 0.5, true),
        (
            "legs.speed_fraction".into(),
            c.legs.speed_fraction,
            0.0,
            1.0,
            false,
        ),
        ("tick_budget_s".into(), c.tick_budget_s, 0.0, 1.0, false),
        (
            "feedback.position_gain".into(),
            c.feedback.position_gain,
            0.0,
            1.0,
            false,
        ),
        (
            "feedback.velocity_gain".into(),
            c.feedback.velocity_gain,
            0.0,
            1.0,
            false,
        ),
    ];
    for (i, x) in c.classical.hp_omega_radps.iter().enumerate() {
        r.push((
            format!("classical.hp_omega_radps[{i}]"),
            *x,
            0.0,
            1e3,
            false,
        ));
    }
    for (i, x) in c.classical.hexapod_hp_omega_radps.iter().enumerate() {
        r.push((
            format!("classical.hexapod_hp_omega_radps[{i}]"),
            *x,
            0.0,
            1e3,
            false,
        ));
    }
    for (i, s) in c.horizon.iter().enumerate() {
        r.push((format!("horizon[{i}].step_s"), s.step_s, 0.0, 10.0, false));
    }
    if let Preview::Decay { tau_s }
    | Preview::Stop { tau_s }
    | Preview::Route { tau_s }
    | Preview::Manoeuvre { tau_s, .. } = c.preview
    {
        r.push((
            "preview (decay tau)".into(),
            tau_s,
            0.0,
            MAX_DECAY_TAU_S,
            false,
        ));
    }
    for dof in Dof::ALL {
        let l = c.limits.get(dof);
        // generous caps: Table I's largest figures are 2.6 m, 3 m/s, 6 m/s²
        for (q, v, hi) in [
            ("position", l.position, 100.0),
            ("velocity", l.velocity, 100.0),
            ("acceleration", l.acceleration, 1e3),
        ] {
            r.push((format!("limits.{}.{q}", dof.name()), v, 0.0, hi, false));
        }
    }
    r
}

impl CueingConfig {
    /// What this MCA knows of the drive (the washout and the causal previews: the present).
    pub fn knowledge(&self) -> Knowledge {
        match (self.mca, self.preview) {
            (Mca::Scripted, _) => Knowledge::Scripted,
            (Mca::Mpc, Preview::Oracle) => Knowledge::Oracle,
            (Mca::Mpc, Preview::Route { .. }) => Knowledge::Road,
            _ => Knowledge::Causal,
        }
    }

    /// The paper's formulation: per-axis boxes, the paper's braking law, the constant reference
    /// (16) and no safety filter — what Tables II and III and the paper's studies are
    /// reproduced with.
    pub fn paper() -> Self {
        Self {
            preview: Preview::Constant,
            safety_filter: false,
            constraints: Constraints::Boxes,
            braking: BrakingLaw::paper(),
            ..Self::default()
        }
    }

    /// Every numeric field finite and in its physical range, sizes below their caps.
    fn validate_ranges(&self) -> Result<(), CueingError> {
        for (field, v, lo, hi, lo_inclusive) in ranges(self) {
            let above_low = if lo_inclusive { v >= lo } else { v > lo };
            if !(v.is_finite() && above_low && v <= hi) {
                let open = if lo_inclusive { '[' } else { '(' };
                return Err(CueingError::Config {
                    field,
                    problem: format!("{v} is outside {open}{lo}, {hi}]"),
                    fix: format!("give a finite value in {open}{lo}, {hi}]"),
                });
            }
        }
        let np: usize = self
            .horizon
            .iter()
            .map(|s| s.count)
            .fold(0, usize::saturating_add);
        if np > MAX_PREDICTION_STEPS {
            return Err(CueingError::Config {
                field: "horizon".into(),
                problem: format!("{np} prediction steps, more than {MAX_PREDICTION_STEPS}"),
                fix: format!(
                    "at most {MAX_PREDICTION_STEPS} steps: lengthen step_s instead (the default is 10 × 0.01 s + 70 × 0.1 s)"
                ),
            });
        }
        if !(1..=1_000_000).contains(&self.tick_iteration_budget) {
            return Err(CueingError::Config {
                field: "tick_iteration_budget".into(),
                problem: format!("{}", self.tick_iteration_budget),
                fix: "1 to 1000000 solver iterations per tick".into(),
            });
        }
        if self.moves.len() > MAX_MOVES {
            return Err(CueingError::Config {
                field: "moves".into(),
                problem: format!("{} moves, more than {MAX_MOVES}", self.moves.len()),
                fix: format!("at most {MAX_MOVES} move-blocking instants"),
            });
        }
        if !(1..=MAX_CHORDS).contains(&self.invariant.chords) {
            return Err(CueingError::Config {
                field: "invariant.chords".into(),
                problem: format!("{} chords", self.invariant.chords),
                fix: format!("1 to {MAX_CHORDS} chords"),
            });
        }
        Ok(())
    }

    /// Reads overrides from a scenario's `[cueing]` table on top of the defaults.
    pub fn from_table(table: &toml::Table) -> Result<Self, CueingError> {
        let cfg: Self =
            toml::Value::Table(table.clone())
                .try_into()
                .map_err(|e: toml::de::Error| CueingError::Config {
                    field: "cueing".into(),
                    problem: e.message().to_string(),
                    fix: "see the field list in the cueing crate's CueingConfig docs".into(),
                })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Prediction step lengths, s, one per step.
    pub fn step_lengths_s(&self) -> Vec<f64> {
        self.horizon
            .iter()
            .flat_map(|s| std::iter::repeat_n(s.step_s, s.count))
            .collect()
    }

    pub fn prediction_steps(&self) -> usize {
        self.horizon.iter().map(|s| s.count).sum()
    }

    pub fn tilt_rate_limit_radps(&self) -> f64 {
        self.tilt_rate_limit_dps.to_radians()
    }

    pub fn validate(&self) -> Result<(), CueingError> {
        let bad = |field: &str, problem: String, fix: &str| {
            Err(CueingError::Config {
                field: field.into(),
                problem,
                fix: fix.into(),
            })
        };
        self.validate_ranges()?;
        // The plant lag is 0 (exact) or at least 0.1 ms: a tenth of the shortest sample
        // period a trace may have (1 ms at 1 kHz), where its pole e^(−ts/lag) is below e^(−10)
        // and the lag is none at any tick; an actuator's lag is milliseconds. Shorter lags
        // only break the plant's exact discretisation: ts/lag of 1e300 overflows the matrix
        // exponential to NaN (the NaN RMSE of `--plant-lag 1e-300`).
        const MIN_PLANT_LAG_S: f64 = 1e-4;
        if self.plant_lag_s > 0.0 && self.plant_lag_s < MIN_PLANT_LAG_S {
            return bad(
                "plant_lag_s",
                format!(
                    "{:e} s is above 0 but below {MIN_PLANT_LAG_S} s, a tenth of the fastest sample period (1 ms): no lag, and its discretisation overflows",
                    self.plant_lag_s
                ),
                "give 0 for an exact plant, or a lag of at least 0.0001 s (actuator lags are milliseconds)",
            );
        }
        if self.horizon.is_empty() {
            return bad(
                "horizon",
                "is empty".into(),
                "give at least one {step_s, count} segment",
            );
        }
        // (step lengths are in the range table)
        for (i, s) in self.horizon.iter().enumerate() {
            if s.count == 0 {
                return bad(
                    &format!("horizon[{i}].count"),
                    "is 0".into(),
                    "every segment has at least one step",
                );
            }
        }
        let np = self.prediction_steps();
        if self.moves.first() != Some(&0) {
            return bad(
                "moves",
                format!("{:?} does not start with step 0", self.moves),
                "the first move is the one applied now: start the list with 0",
            );
        }
        if !self.moves.windows(2).all(|w| w[0] < w[1]) || *self.moves.last().unwrap() >= np {
            return bad(
                "moves",
                format!(
                    "{:?} is not strictly increasing below Np = {np}",
                    self.moves
                ),
                "list distinct prediction steps in increasing order, each < Np",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod dof_order {
    use super::Dof;

    #[test]
    fn command_files_name_the_dofs_in_dof_all_order() {
        assert_eq!(Dof::ALL.map(Dof::name), scenario::commands::DOF_NAMES);
    }
}
