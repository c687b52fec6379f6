//! End stops handed to Rapier's solver only while a joint is within reach of them.
//!
//! Rapier builds a row for every limited joint axis in every substep, and that row acts only
//! when the joint is already at or past its stop at the start of the substep (its impulse
//! bounds are [0, 0] otherwise); a motor's velocity target is clamped to the stop only when
//! the stop is nearer than the target's travel in a substep. Rapier's Gram-Schmidt pass never
//! orthogonalises the other rows against a bounded one, so leaving out a stop that cannot be
//! reached within the next step changes nothing in the solve but its cost: the stops are 20 of
//! the twin's ~110 joint rows, about a fifth of the physics step.
//!
//! A stop is armed while the joint coordinate is within `margin` of either end, where the
//! margin covers four times the last step's travel (or the motor's speed limit over a step,
//! whichever is larger) plus a fixed reserve. The coordinates are Rapier's own: a linear
//! axis's travel along frame 1's axis, an angular axis's angle about it
//! (`2·atan2(q_axis, q_w)` of the joint's relative rotation).

use rapier3d::prelude::*;

/// Fixed reserve of the arming margin: m on linear axes, rad on angular ones.
const RESERVE_M: f64 = 2e-3;
const RESERVE_RAD: f64 = 0.02;

/// One limited axis of one joint.
#[derive(Debug, Clone)]
struct EndStop {
    joint: ImpulseJointHandle,
    axis: JointAxis,
    /// Lower and upper stop, m or rad.
    limits: [f64; 2],
    /// Largest speed the joint's motor commands (m/s or rad/s; 0 without a motor).
    motor_speed: f64,
    /// The coordinate at the last check.
    last: f64,
    armed: bool,
}

/// Every end stop of the world's impulse joints, armed and disarmed each physics step.
#[derive(Debug, Clone, Default)]
pub(crate) struct EndStops {
    stops: Vec<EndStop>,
}

const AXES: [JointAxis; 6] = [
    JointAxis::LinX,
    JointAxis::LinY,
    JointAxis::LinZ,
    JointAxis::AngX,
    JointAxis::AngY,
    JointAxis::AngZ,
];

impl EndStops {
    /// Takes over every limit the joints were built with (all armed, as built).
    /// `motor_speed` gives a joint's largest commanded speed along its motorised axis.
    pub(crate) fn new(
        joints: &ImpulseJointSet,
        bodies: &RigidBodySet,
        motor_speed: impl Fn(ImpulseJointHandle) -> f64,
    ) -> Self {
        let mut stops = Vec::new();
        for (handle, joint) in joints.iter() {
            for axis in AXES {
                let Some(l) = joint.data.limits(axis) else {
                    continue;
                };
                let motorised = joint.data.motor_axes.contains(axis.into());
                stops.push(EndStop {
                    joint: handle,
                    axis,
                    limits: [l.min as f64, l.max as f64],
                    motor_speed: if motorised { motor_speed(handle) } else { 0.0 },
                    last: coordinate(joint, bodies, axis),
                    armed: true,
                });
            }
        }
        Self { stops }
    }

    /// Arms the stops the joints can reach within the next step of `dt_s` and disarms the
    /// others. A disarmed stop's impulse is zeroed: it applies no force.
    pub(crate) fn update(
        &mut self,
        joints: &mut ImpulseJointSet,
        bodies: &RigidBodySet,
        dt_s: f64,
    ) {
        for s in &mut self.stops {
            let Some(joint) = joints.get(s.joint) else {
                continue;
            };
            let c = coordinate(joint, bodies, s.axis);
            let travel = (c - s.last).abs().max(s.motor_speed * dt_s);
            s.last = c;
            let reserve = if (s.axis as usize) < 3 {
                RESERVE_M
            } else {
                RESERVE_RAD
            };
            let clearance = (c - s.limits[0]).min(s.limits[1] - c);
            let armed = clearance <= 4.0 * travel + reserve;
            if armed == s.armed {
                continue;
            }
            s.armed = armed;
            let Some(joint) = joints.get_mut(s.joint, false) else {
                continue;
            };
            if armed {
                joint
                    .data
                    .set_limits(s.axis, [s.limits[0] as f32, s.limits[1] as f32]);
            } else {
                joint.data.limit_axes.remove(s.axis.into());
                joint.data.limits[s.axis as usize].impulse = 0.0;
            }
        }
    }

    /// Whether a stop is armed: one that can act in the next step.
    pub(crate) fn any_armed(&self) -> bool {
        self.stops.iter().any(|s| s.armed)
    }

    #[cfg(test)]
    pub(crate) fn armed_list(&self) -> Vec<(ImpulseJointHandle, JointAxis, f64, [f64; 2])> {
        self.stops
            .iter()
            .filter(|s| s.armed)
            .map(|s| (s.joint, s.axis, s.last, s.limits))
            .collect()
    }

    /// How many stops are armed now.
    #[cfg(test)]
    pub(crate) fn armed(&self) -> usize {
        self.stops.iter().filter(|s| s.armed).count()
    }
}

/// The joint's coordinate along `axis` as Rapier's limit rows measure it: m or rad.
fn coordinate(joint: &ImpulseJoint, bodies: &RigidBodySet, axis: JointAxis) -> f64 {
    let f1 = bodies[joint.body1()].position() * joint.data.local_frame1;
    let f2 = bodies[joint.body2()].position() * joint.data.local_frame2;
    let i = axis as usize;
    if i < 3 {
        let d = f2.translation - f1.translation;
        let basis = f1.rotation * [Vec3::X, Vec3::Y, Vec3::Z][i];
        d.dot(basis) as f64
    } else {
        let q = f1.rotation.inverse() * f2.rotation;
        let (q, w) = if q.w < 0.0 { (-q, -q.w) } else { (q, q.w) };
        let imag = [q.x, q.y, q.z][i - 3];
        2.0 * (imag as f64).atan2(w as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::EndStops;
    use crate::{Twin, TwinConfig};
    use mechanism::{Mechanism, Pose6, Pose8};

    fn twin() -> Twin {
        let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/urdf/ultimate8.urdf");
        Twin::new(&Mechanism::load(urdf).unwrap(), TwinConfig::default()).unwrap()
    }

    /// Heave from neutral up beyond the legs' stroke (into their upper end stops), hold, and
    /// back down, against a twin that keeps every stop in the solve all along.
    #[test]
    fn arming_only_the_reachable_stops_changes_no_bit_of_the_motion() {
        let mut managed = twin();
        let mut always = twin();
        // one stepping for both: the twin steps substep by substep while a stop is armed
        managed.always_by_impulses = true;
        always.always_by_impulses = true;
        // no stop registered: every limit stays in Rapier's solve as built
        always.end_stops = EndStops::default();
        let total = managed.end_stops.stops.len();
        let (mut fewest, mut most) = (usize::MAX, 0);
        let mut longest: f64 = 0.0;
        for k in 0..450 {
            let t = k as f64 * 0.01;
            let z = 0.35 * (t / 1.5).min(1.0).min((4.5 - t) / 1.5).max(0.0);
            let pose = Pose8 {
                hexapod: Pose6 {
                    z,
                    roll: 0.3 * z,
                    ..Pose6::default()
                },
                ..Pose8::default()
            };
            let a = managed.run_command(&pose, &[0.0; 8], 0.01).unwrap();
            let b = always.run_command(&pose, &[0.0; 8], 0.01).unwrap();
            assert_eq!(a, b, "tick {k}");
            assert_eq!(
                managed.actuator_forces_n(),
                always.actuator_forces_n(),
                "tick {k}"
            );
            fewest = fewest.min(managed.end_stops.armed());
            most = most.max(managed.end_stops.armed());
            longest = a.leg_lengths_m.iter().fold(longest, |m, l| m.max(*l));
        }
        let max_len = managed.mechanism.legs[0].length_range_m().1;
        assert!(
            longest > max_len - 0.01,
            "a leg reached its upper stop ({longest} of {max_len})"
        );
        assert_eq!(total, 20, "2 rails, 6 actuators, 6 × 2 U-joint axes");
        assert_eq!(fewest, 0, "at neutral no stop is within reach");
        assert!(
            most >= 6,
            "at the top the legs' upper stops are armed ({most})"
        );
    }
}
