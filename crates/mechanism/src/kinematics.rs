//! Inverse and forward kinematics, the leg Jacobian, and reachability.

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};
use serde::{Deserialize, Serialize};

use crate::model::Mechanism;
use crate::MechanismError;

/// A leg's passive joint angles at a pose (see [`Mechanism::joint_angles`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAngles {
    /// About the U-joint cross's x then y axis, rad.
    pub ujoint_rad: [f64; 2],
    /// The spherical joint's cone angle from neutral, rad.
    pub cone_rad: f64,
}

/// How far past a limit (m or rad) a pose may sit and still count as at it: the MPC holds its
/// bounds to its solver's tolerance (1e-9 in scaled units) and rounding adds ~1e-13, so a rail
/// planned onto its ±2.6 m stop reads 2.600000000000048 m; a micrometre is no overshoot.
pub const REACH_TOLERANCE: f64 = 1e-6;

/// Hexapod pose relative to neutral: m and rad.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose6 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

impl Pose6 {
    pub const NAMES: [&'static str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

    /// The angular velocity (base frame, rad/s) of roll / pitch / yaw rates at this pose (the
    /// ZYX Euler angles' map).
    pub fn omega_of_euler_rates(&self, rates: [f64; 3]) -> [f64; 3] {
        let w = self.euler_map() * Vector3::new(rates[0], rates[1], rates[2]);
        [w.x, w.y, w.z]
    }

    /// The roll / pitch / yaw rates of an angular velocity (base frame) at this pose (zero at
    /// the map's singularity, pitch ±90°, far outside any motion platform's range).
    pub fn euler_rates_of_omega(&self, w: &Vector3<f64>) -> [f64; 3] {
        let r = self
            .euler_map()
            .lu()
            .solve(w)
            .unwrap_or_else(Vector3::zeros);
        [r.x, r.y, r.z]
    }

    fn euler_map(&self) -> Matrix3<f64> {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Matrix3::new(cp * cy, -sy, 0.0, cp * sy, cy, 0.0, -sp, 0.0, 1.0)
    }

    pub fn to_vector(self) -> Vector6<f64> {
        Vector6::new(self.x, self.y, self.z, self.roll, self.pitch, self.yaw)
    }

    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self::from_array(&[v[0], v[1], v[2], v[3], v[4], v[5]])
    }

    /// From `[x, y, z, roll, pitch, yaw]` (m, rad).
    pub fn from_array(p: &[f64; 6]) -> Self {
        Self {
            x: p[0],
            y: p[1],
            z: p[2],
            roll: p[3],
            pitch: p[4],
            yaw: p[5],
        }
    }

    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::from_euler_angles(self.roll, self.pitch, self.yaw)
    }
}

/// The full 8-DOF pose: rails (m) and hexapod.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose8 {
    pub rail_x: f64,
    pub rail_y: f64,
    pub hexapod: Pose6,
}

impl Pose8 {
    /// From DOF coordinates in the order rail_x, rail_y, x, y, z, roll, pitch, yaw (m, rad).
    pub fn from_dofs(p: &[f64; 8]) -> Self {
        Self {
            rail_x: p[0],
            rail_y: p[1],
            hexapod: Pose6::from_array(&[p[2], p[3], p[4], p[5], p[6], p[7]]),
        }
    }

    /// DOF coordinates in the order of [`Pose8::from_dofs`].
    pub fn dofs(&self) -> [f64; 8] {
        let h = &self.hexapod;
        [
            self.rail_x,
            self.rail_y,
            h.x,
            h.y,
            h.z,
            h.roll,
            h.pitch,
            h.yaw,
        ]
    }
}

/// Platform twist in the hexapod-base frame: linear velocity of the platform origin (m/s) and
/// angular velocity (rad/s).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: [f64; 3],
    pub angular: [f64; 3],
}

/// Legs at a pose.
#[derive(Debug, Clone, PartialEq)]
pub struct LegState {
    /// Length between joint centres, m, in the URDF's leg order.
    pub lengths_m: [f64; 6],
    /// Actuator positions q = length − fixed length, m.
    pub actuator_m: [f64; 6],
    /// Unit leg directions (base → platform) in the base frame.
    pub directions: [Vector3<f64>; 6],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ViolationKind {
    LegStroke,
    UniversalJoint,
    SphericalJoint,
    RailTravel,
}

/// A violated limit: what, by how much (margin < 0 is the overshoot, in m or rad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    pub kind: ViolationKind,
    pub element: String,
    pub value: f64,
    pub limit: f64,
    pub margin: f64,
}

/// A single-DOF excursion range from neutral and what stops it at each end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DofRange {
    pub dof: String,
    pub min: f64,
    pub max: f64,
    pub limited_by: [String; 2],
}

impl Mechanism {
    /// Inverse kinematics: leg lengths of a hexapod pose.
    pub fn inverse(&self, pose: &Pose6) -> LegState {
        let r = pose.rotation();
        let t = self.platform_neutral_m + Vector3::new(pose.x, pose.y, pose.z);
        let mut s = LegState {
            lengths_m: [0.0; 6],
            actuator_m: [0.0; 6],
            directions: [Vector3::zeros(); 6],
        };
        for (i, leg) in self.legs.iter().enumerate() {
            let d = t + r * leg.platform_point_m - leg.base_point_m;
            let l = d.norm();
            s.lengths_m[i] = l;
            s.actuator_m[i] = l - leg.fixed_length_m;
            s.directions[i] = d / l;
        }
        s
    }

    /// Leg-rate Jacobian: `ℓ̇ = J · [v; ω]` (twist in the base frame).
    pub fn jacobian(&self, pose: &Pose6) -> Matrix6<f64> {
        self.jacobian_of(pose, &self.inverse(pose))
    }

    fn jacobian_of(&self, pose: &Pose6, legs: &LegState) -> Matrix6<f64> {
        let r = pose.rotation();
        let mut j = Matrix6::zeros();
        for (i, leg) in self.legs.iter().enumerate() {
            let n = legs.directions[i];
            let rp = r * leg.platform_point_m;
            let m = rp.cross(&n);
            for c in 0..3 {
                j[(i, c)] = n[c];
                j[(i, 3 + c)] = m[c];
            }
        }
        j
    }

    /// Leg extension rates for a platform twist, m/s.
    /// The legs' extension rates, m/s, of DOF positions and velocities (Euler-angle rates) in
    /// the order of [`Pose8::from_dofs`].
    pub fn leg_velocities_of_dofs(&self, pos: &[f64; 8], vel: &[f64; 8]) -> [f64; 6] {
        let h = Pose8::from_dofs(pos).hexapod;
        let twist = Twist {
            linear: [vel[2], vel[3], vel[4]],
            angular: h.omega_of_euler_rates([vel[5], vel[6], vel[7]]),
        };
        self.leg_velocities(&h, &twist)
    }

    pub fn leg_velocities(&self, pose: &Pose6, twist: &Twist) -> [f64; 6] {
        let tw = Vector6::new(
            twist.linear[0],
            twist.linear[1],
            twist.linear[2],
            twist.angular[0],
            twist.angular[1],
            twist.angular[2],
        );
        let v = self.jacobian(pose) * tw;
        [v[0], v[1], v[2], v[3], v[4], v[5]]
    }

    /// `ω = E(roll, pitch, yaw) · [roll̇, pitcḣ, yaẇ]` for R = Rz Ry Rx.
    fn euler_rate_map(pose: &Pose6) -> Matrix3<f64> {
        let (sy, cy) = pose.yaw.sin_cos();
        let (sp, cp) = pose.pitch.sin_cos();
        Matrix3::new(cp * cy, -sy, 0.0, cp * sy, cy, 0.0, -sp, 0.0, 1.0)
    }

    /// Jacobian of leg lengths with respect to the pose coordinates (x, y, z, roll, pitch, yaw).
    pub fn pose_jacobian(&self, pose: &Pose6) -> Matrix6<f64> {
        self.legs_and_pose_jacobian(pose).1
    }

    /// [`Mechanism::inverse`] and [`Mechanism::pose_jacobian`] at one pose, from one inverse.
    pub fn legs_and_pose_jacobian(&self, pose: &Pose6) -> (LegState, Matrix6<f64>) {
        let legs = self.inverse(pose);
        let mut map = Matrix6::identity();
        map.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&Self::euler_rate_map(pose));
        let j = self.jacobian_of(pose, &legs) * map;
        (legs, j)
    }

    /// Forward kinematics by Newton's method from `guess` (neutral when `None`): the pose whose
    /// legs have `lengths_m`, to 1e-12 m.
    pub fn forward(
        &self,
        lengths_m: &[f64; 6],
        guess: Option<Pose6>,
    ) -> Result<Pose6, MechanismError> {
        let mut q = guess.unwrap_or_default().to_vector();
        let target = Vector6::from_column_slice(lengths_m);
        for iter in 0..50 {
            let p = Pose6::from_vector(&q);
            let l = Vector6::from_column_slice(&self.inverse(&p).lengths_m);
            let res = l - target;
            if res.amax() < 1e-12 {
                return Ok(p);
            }
            let j = self.pose_jacobian(&p);
            let svd = j.svd(false, false);
            let smin = svd.singular_values.min();
            let smax = svd.singular_values.max();
            if smin < 1e-9 * smax.max(1.0) {
                return Err(MechanismError::ForwardKinematics(format!(
                    "singular pose after {iter} Newton steps (σ_min/σ_max = {:.2e}) near {p:?}: the legs do not determine the platform there",
                    smin / smax
                )));
            }
            let step = j
                .lu()
                .solve(&res)
                .ok_or_else(|| MechanismError::ForwardKinematics("singular Jacobian".into()))?;
            q -= step;
            if !q.iter().all(|x| x.is_finite()) {
                break;
            }
        }
        Err(MechanismError::ForwardKinematics(format!(
            "Newton did not converge to 1e-12 m in 50 steps for lengths {lengths_m:?}"
        )))
    }

    /// Every violated limit of an 8-DOF pose (empty when reachable).
    /// World pose (base frame of the URDF's root, x forward, y left, z up) of every URDF link
    /// at an 8-DOF pose, by walking the joint tree: rails and the platform's floating joint
    /// from the pose, each leg's U-joint angles and actuator from its inverse kinematics.
    /// Loop-closing joints are not walked (they close, they do not place). Parents come first.
    pub fn link_poses(&self, pose: &Pose8) -> Vec<(String, Isometry3<f64>)> {
        let legs = self.inverse(&pose.hexapod);
        let mut value = std::collections::HashMap::new();
        value.insert("rail_x".to_string(), pose.rail_x);
        value.insert("rail_y".to_string(), pose.rail_y);
        for (i, leg) in self.legs.iter().enumerate() {
            let u = leg.ujoint_frame.inverse() * legs.directions[i];
            value.insert(format!("{}_ujoint_x", leg.name), (-u.y).atan2(u.z));
            value.insert(
                format!("{}_ujoint_y", leg.name),
                u.x.clamp(-1.0, 1.0).asin(),
            );
            value.insert(format!("{}_actuator", leg.name), legs.actuator_m[i]);
        }
        let root = self
            .robot
            .links
            .iter()
            .find(|l| !self.robot.joints.iter().any(|j| j.child.link == l.name));
        let mut out: Vec<(String, Isometry3<f64>)> = root
            .map(|l| (l.name.clone(), Isometry3::identity()))
            .into_iter()
            .collect();
        let mut k = 0;
        while k < out.len() {
            let (parent, at) = out[k].clone();
            for j in self.robot.joints.iter().filter(|j| j.parent.link == parent) {
                let o = &j.origin;
                let origin = Isometry3::from_parts(
                    Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
                    UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
                );
                let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                let q = value.get(&j.name).copied().unwrap_or(0.0);
                let motion = match j.joint_type {
                    urdf_rs::JointType::Prismatic => Isometry3::from_parts(
                        Translation3::from(axis * q),
                        UnitQuaternion::identity(),
                    ),
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                        Isometry3::from_parts(
                            Translation3::identity(),
                            UnitQuaternion::from_scaled_axis(axis * q),
                        )
                    }
                    urdf_rs::JointType::Floating => {
                        let h = &pose.hexapod;
                        Isometry3::from_parts(
                            Translation3::new(h.x, h.y, h.z),
                            UnitQuaternion::from_rotation_matrix(&h.rotation()),
                        )
                    }
                    _ => Isometry3::identity(),
                };
                out.push((j.child.link.clone(), at * origin * motion));
            }
            k += 1;
        }
        out
    }

    /// Each leg's U-joint angles (about its cross's x then y axis) and spherical-joint cone
    /// angle (the leg's direction seen from the platform against its neutral one), rad.
    pub fn joint_angles(&self, pose: &Pose6) -> [JointAngles; 6] {
        self.joint_angles_of(pose, &self.inverse(pose))
    }

    fn joint_angles_of(&self, pose: &Pose6, legs: &LegState) -> [JointAngles; 6] {
        let r = pose.rotation();
        std::array::from_fn(|i| {
            let leg = &self.legs[i];
            // U-joint: Rx(a1)·Ry(a2)·ẑ = leg direction in the U-joint frame
            let u = leg.ujoint_frame.inverse() * legs.directions[i];
            let a2 = u.x.clamp(-1.0, 1.0).asin();
            let a1 = (-u.y).atan2(u.z);
            // Spherical joint: the leg's direction seen from the platform, against neutral.
            let neutral = (leg.ujoint_frame * Vector3::z()).normalize();
            let seen = r.inverse() * legs.directions[i];
            JointAngles {
                ujoint_rad: [a1, a2],
                cone_rad: seen.dot(&neutral).clamp(-1.0, 1.0).acos(),
            }
        })
    }

    /// Every limit `pose` crosses by more than [`REACH_TOLERANCE`].
    pub fn violations(&self, pose: &Pose8) -> Vec<Violation> {
        const TOL: f64 = REACH_TOLERANCE;
        let mut out = Vec::new();
        let legs = self.inverse(&pose.hexapod);
        let joints = self.joint_angles_of(&pose.hexapod, &legs);
        for (i, leg) in self.legs.iter().enumerate() {
            let (lo, hi) = leg.length_range_m();
            let l = legs.lengths_m[i];
            if l > hi + TOL {
                out.push(Violation {
                    kind: ViolationKind::LegStroke,
                    element: format!("{}_actuator", leg.name),
                    value: l,
                    limit: hi,
                    margin: hi - l,
                });
            } else if l < lo - TOL {
                out.push(Violation {
                    kind: ViolationKind::LegStroke,
                    element: format!("{}_actuator", leg.name),
                    value: l,
                    limit: lo,
                    margin: l - lo,
                });
            }
            let angles = &joints[i];
            for (k, (a, (alo, ahi))) in [
                (angles.ujoint_rad[0], leg.ujoint_limits_rad[0]),
                (angles.ujoint_rad[1], leg.ujoint_limits_rad[1]),
            ]
            .into_iter()
            .enumerate()
            {
                let axis = if k == 0 { "x" } else { "y" };
                if a > ahi + TOL || a < alo - TOL {
                    let limit = if a > ahi { ahi } else { alo };
                    out.push(Violation {
                        kind: ViolationKind::UniversalJoint,
                        element: format!("{}_ujoint_{axis}", leg.name),
                        value: a,
                        limit,
                        margin: -(a - limit).abs(),
                    });
                }
            }
            let cone = angles.cone_rad;
            if cone > leg.spherical_cone_limit_rad + TOL {
                out.push(Violation {
                    kind: ViolationKind::SphericalJoint,
                    element: format!("{}_spherical", leg.name),
                    value: cone,
                    limit: leg.spherical_cone_limit_rad,
                    margin: leg.spherical_cone_limit_rad - cone,
                });
            }
        }
        for (name, v, l) in [
            ("rail_x", pose.rail_x, self.rail_x),
            ("rail_y", pose.rail_y, self.rail_y),
        ] {
            if v > l.upper_m + TOL || v < l.lower_m - TOL {
                let limit = if v > l.upper_m { l.upper_m } else { l.lower_m };
                out.push(Violation {
                    kind: ViolationKind::RailTravel,
                    element: name.into(),
                    value: v,
                    limit,
                    margin: -(v - limit).abs(),
                });
            }
        }
        out
    }

    pub fn is_reachable(&self, pose: &Pose6) -> bool {
        self.violations(&Pose8 {
            hexapod: *pose,
            ..Pose8::default()
        })
        .is_empty()
    }

    /// Each hexapod DOF moved alone from neutral until the first limit (bisection to 1e-7 of
    /// the unit), with the limit that stops it.
    pub fn single_dof_ranges(&self) -> Vec<DofRange> {
        (0..6)
            .map(|d| {
                let mut ends = [0.0; 2];
                let mut by = [String::new(), String::new()];
                for (e, sign) in [-1.0, 1.0].into_iter().enumerate() {
                    let at = |s: f64| {
                        let mut v = Vector6::zeros();
                        v[d] = sign * s;
                        Pose6::from_vector(&v)
                    };
                    let step = if d < 3 { 0.01 } else { 0.5f64.to_radians() };
                    let mut inside = 0.0;
                    let mut outside = step;
                    while self.is_reachable(&at(outside)) && outside < 10.0 {
                        inside = outside;
                        outside += step;
                    }
                    for _ in 0..60 {
                        let mid = 0.5 * (inside + outside);
                        if self.is_reachable(&at(mid)) {
                            inside = mid;
                        } else {
                            outside = mid;
                        }
                    }
                    ends[e] = sign * inside;
                    by[e] = self
                        .violations(&Pose8 {
                            hexapod: at(outside),
                            ..Pose8::default()
                        })
                        .iter()
                        .map(|v| v.element.clone())
                        .collect::<Vec<_>>()
                        .join("+");
                }
                DofRange {
                    dof: Pose6::NAMES[d].into(),
                    min: ends[0],
                    max: ends[1],
                    limited_by: by,
                }
            })
            .collect()
    }

    /// Share of poses drawn uniformly from the box `|dof| ≤ half_widths` that are reachable
    /// (deterministic sampling, `samples` draws).
    pub fn box_reachable_fraction(&self, half_widths: &Pose6, samples: usize, seed: u64) -> f64 {
        let mut s = seed.max(1);
        let mut next = || {
            // xorshift64*
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            (s.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let h = half_widths.to_vector();
        let reachable = (0..samples)
            .filter(|_| {
                let v = Vector6::from_fn(|i, _| h[i] * next());
                self.is_reachable(&Pose6::from_vector(&v))
            })
            .count();
        reachable as f64 / samples.max(1) as f64
    }
}
