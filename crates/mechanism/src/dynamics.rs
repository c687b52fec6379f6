//! Rigid-body inverse dynamics of the whole mechanism: the actuator forces that produce a motion.
//!
//! Independent of any physics engine, so it can check the forces the physics twin reports: every
//! link's motion comes from the exact kinematics ([`Mechanism::link_poses`]) by finite
//! differences, and the forces from the principle of virtual power (d'Alembert). The loop
//! closures (the legs' spherical joints) hold by construction, because `link_poses` places each
//! leg from the inverse kinematics of the platform pose.

use nalgebra::{Matrix3, Point3, SMatrix, SVector, UnitQuaternion, Vector3, Vector6};

use crate::{Mechanism, Pose8};

/// Gravitational acceleration, m/s², along −z: the standard value the twin's physics uses.
pub const G_MPS2: f64 = 9.806_65;

/// The eight DOF coordinates in [`Pose8::dofs`] order.
type Dofs = SVector<f64, 8>;
/// ∂(a world vector of a link)/∂q, one column per DOF.
type Jac = SMatrix<f64, 3, 8>;

/// A link's mass properties, SI units, as its URDF `<inertial>` gives them.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkInertia {
    pub name: String,
    /// Position of the link in [`Mechanism::link_poses`]'s order.
    pub index: usize,
    pub mass_kg: f64,
    /// Centre of mass in the link frame, m.
    pub com_m: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in link-frame axes, kg·m².
    pub inertia_kgm2: Matrix3<f64>,
}

impl LinkInertia {
    /// From a URDF link, `None` when it has no mass (URDF's default for a missing `<inertial>`).
    fn of(index: usize, link: &urdf_rs::Link) -> Option<Self> {
        let i = &link.inertial;
        if i.mass.value <= 0.0 {
            return None;
        }
        let t = &i.inertia;
        let principal = Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        let o = &i.origin;
        // the tensor is given in the <inertial> origin's axes; rotate it into the link's
        let r = nalgebra::Rotation3::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]);
        Some(Self {
            name: link.name.clone(),
            index,
            mass_kg: i.mass.value,
            com_m: Vector3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
            inertia_kgm2: r.matrix() * principal * r.matrix().transpose(),
        })
    }
}

/// Why [`InverseDynamics::actuator_forces_n`] has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// `input` is "q", "q̇" or "q̈"; `dof` indexes [`Pose8::dofs`].
    #[error("{input}[{dof}] is not finite")]
    NonFinite { input: &'static str, dof: usize },
    #[error("link `{link}` is not where this InverseDynamics expects it; fix: build it with InverseDynamics::new from the mechanism you pass")]
    OtherMechanism { link: String },
    #[error("the leg-length Jacobian is singular at DOFs {dofs:?}: the legs cannot hold the platform there")]
    Singular { dofs: [f64; 8] },
}

/// A central difference on the 5 points q + k·h·u, k = −2…2: weights of k = −2, −1, 1, 2 over
/// 12·h^order (the k = 0 sample is the reference the offsets are taken from, so it drops out).
struct Stencil {
    step: f64,
    weights: [f64; 4],
    order: i32,
}

const OFFSETS: [f64; 4] = [-2.0, -1.0, 1.0, 2.0];

/// First derivatives (the virtual velocities). Truncation ≈ h⁴/30 · (5th derivative, O(1) m for
/// ~1 m lever arms), rounding ≈ 1.5 ε |x| / h with |x| ≲ 5 m: both ≲ 1e-12 at h = 1e-3 (m or rad).
const FIRST: Stencil = Stencil {
    step: 1e-3,
    weights: [1.0, -8.0, 8.0, -1.0],
    order: 1,
};
/// Second derivatives (the velocity-product accelerations). Rounding grows as 5 ε |x| / h², so a
/// larger step balances it against truncation ≈ h⁴/90: both ≈ 1e-10 at h = 1e-2.
const SECOND: Stencil = Stencil {
    step: 1e-2,
    weights: [-1.0, 16.0, 16.0, -1.0],
    order: 2,
};

/// A link's derivative along a direction: of its COM position and of its rotation's log.
type Derivative = (Vector3<f64>, Vector3<f64>);

/// Where a massive link is: its COM in the world (m) and its orientation.
type Frame = (Vector3<f64>, UnitQuaternion<f64>);

/// A link's motion at q: ∂(COM position)/∂q and ∂ω/∂q̇ (world), and the parts of its COM and
/// angular acceleration that q̇ alone makes (the second derivatives along q̇).
struct LinkMotion {
    rotation: UnitQuaternion<f64>,
    jc: Jac,
    jw: Jac,
    curv_c: Vector3<f64>,
    curv_w: Vector3<f64>,
}

/// Inverse dynamics of the mechanism: every URDF link with an `<inertial>` of mass > 0, each a
/// rigid body moving as [`Mechanism::link_poses`] places it. The world and the links fixed to it
/// contribute nothing (they do not move).
///
/// Each leg's U-joint cross is a body of its own here, turning about the U-joint's first axis
/// only, as `link_poses` places it; the physics twin moves the cross (1 kg, 0.001 kg·m²) with
/// its lower leg. Its COM is the U-joint centre either way, so the two differ only by the cross's
/// 0.001 kg·m² turning also about the second axis, against the ≈ 10 kg·m² of the leg about its
/// U-joint: ~1e-4 of the legs' own rotational inertia forces, millinewtons in the leg forces.
#[derive(Debug, Clone, PartialEq)]
pub struct InverseDynamics {
    links: Vec<LinkInertia>,
}

impl InverseDynamics {
    /// The massive links of `m`, as the twin reads their `<inertial>`s: the COM at the origin's
    /// xyz, the tensor turned by its rpy into link axes. Links of zero mass are left out.
    pub fn new(m: &Mechanism) -> Self {
        let links = m
            .link_poses(&Pose8::default())
            .iter()
            .enumerate()
            .filter_map(|(index, (name, _))| {
                let link = m.robot.links.iter().find(|l| &l.name == name)?;
                LinkInertia::of(index, link)
            })
            .collect();
        Self { links }
    }

    /// The massive links, in [`Mechanism::link_poses`]'s order.
    pub fn links(&self) -> &[LinkInertia] {
        &self.links
    }

    /// Actuator forces `[rail_x N, rail_y N, leg1..leg6 N]` (a leg's positive force pushes it
    /// longer; a rail's acts along its axis) that produce the motion `q, q̇, q̈` of the DOF
    /// coordinates in [`Pose8::dofs`] order (rail_x, rail_y m; x, y, z m; roll, pitch, yaw rad;
    /// then their rates, m/s and Euler-angle rates rad/s, and their second derivatives) under
    /// gravity [`G_MPS2`] along −z. Friction-free joints; `m` must be the mechanism `self` was
    /// built from.
    pub fn actuator_forces_n(
        &self,
        m: &Mechanism,
        q: &[f64; 8],
        qd: &[f64; 8],
        qdd: &[f64; 8],
    ) -> Result<[f64; 8], DynamicsError> {
        for (input, v) in [("q", q), ("q̇", qd), ("q̈", qdd)] {
            if let Some(dof) = v.iter().position(|x| !x.is_finite()) {
                return Err(DynamicsError::NonFinite { input, dof });
            }
        }
        let (qv, qdv, qddv) = (Dofs::from(*q), Dofs::from(*qd), Dofs::from(*qdd));
        let motions = self.motions(m, &qv, &qdv)?;
        let generalised = self.generalised_forces(&motions, &qdv, &qddv);
        actuator_forces(m, q, &generalised)
    }

    /// Q_j = Σ_i W_i · ∂V_i/∂q̇_j, with each link's inertial wrench W_i = (m(a − g), Iα + ω×Iω).
    fn generalised_forces(&self, motions: &[LinkMotion], qd: &Dofs, qdd: &Dofs) -> Dofs {
        let g = Vector3::new(0.0, 0.0, -G_MPS2);
        let mut out = Dofs::zeros();
        for (l, mo) in self.links.iter().zip(motions) {
            let r = mo.rotation.to_rotation_matrix();
            let inertia = r.matrix() * l.inertia_kgm2 * r.matrix().transpose();
            let w = mo.jw * qd;
            let alpha = mo.jw * qdd + mo.curv_w;
            let a = mo.jc * qdd + mo.curv_c;
            let force = l.mass_kg * (a - g);
            let torque = inertia * alpha + w.cross(&(inertia * w));
            out += mo.jc.transpose() * force + mo.jw.transpose() * torque;
        }
        out
    }

    /// Every massive link's motion at q. Along the path q(t) = q + q̇t + ½q̈t² a link's COM
    /// acceleration is (∂c/∂q)·q̈ + ∂²c[q̇, q̇], and with φ(t) = log(R(t)·R(0)ᵀ) its angular
    /// velocity is φ̇(0) and its angular acceleration φ̈(0) (ω = φ̇ + ½φ×φ̇ + O(φ²), φ(0) = 0),
    /// so one second difference along q̇ and the eight first differences give everything.
    fn motions(
        &self,
        m: &Mechanism,
        q: &Dofs,
        qd: &Dofs,
    ) -> Result<Vec<LinkMotion>, DynamicsError> {
        let centre = self.frames(m, q)?;
        let mut out: Vec<LinkMotion> = centre
            .iter()
            .map(|(_, rotation)| LinkMotion {
                rotation: *rotation,
                jc: Jac::zeros(),
                jw: Jac::zeros(),
                curv_c: Vector3::zeros(),
                curv_w: Vector3::zeros(),
            })
            .collect();
        for j in 0..8 {
            let d = self.derivative(m, q, &centre, &Dofs::ith(j, 1.0), &FIRST)?;
            for (o, (dc, dw)) in out.iter_mut().zip(d) {
                o.jc.set_column(j, &dc);
                o.jw.set_column(j, &dw);
            }
        }
        // along the unit direction of q̇, so the step is in m or rad whatever the speed
        let speed = qd.norm();
        if speed > 0.0 {
            let d = self.derivative(m, q, &centre, &(qd / speed), &SECOND)?;
            for (o, (dc, dw)) in out.iter_mut().zip(d) {
                o.curv_c = dc * speed * speed;
                o.curv_w = dw * speed * speed;
            }
        }
        Ok(out)
    }

    /// Per massive link, the stencil's derivative along `u` of its COM position and of its
    /// rotation's log relative to `centre`.
    fn derivative(
        &self,
        m: &Mechanism,
        q: &Dofs,
        centre: &[Frame],
        u: &Dofs,
        s: &Stencil,
    ) -> Result<Vec<Derivative>, DynamicsError> {
        let mut out = vec![(Vector3::zeros(), Vector3::zeros()); centre.len()];
        let denominator = 12.0 * s.step.powi(s.order);
        for (k, w) in OFFSETS.iter().zip(s.weights) {
            let frames = self.frames(m, &(q + u * (k * s.step)))?;
            let w = w / denominator;
            for (acc, ((c, r), (c0, r0))) in out.iter_mut().zip(frames.iter().zip(centre)) {
                acc.0 += (c - c0) * w;
                acc.1 += rotation_log(&(r * r0.inverse())) * w;
            }
        }
        Ok(out)
    }

    /// Every massive link's COM (world) and orientation at q.
    fn frames(&self, m: &Mechanism, q: &Dofs) -> Result<Vec<Frame>, DynamicsError> {
        let poses = m.link_poses(&Pose8::from_dofs(&(*q).into()));
        self.links
            .iter()
            .map(|l| match poses.get(l.index) {
                Some((name, p)) if *name == l.name => {
                    Ok(((p * Point3::from(l.com_m)).coords, p.rotation))
                }
                _ => Err(DynamicsError::OtherMechanism {
                    link: l.name.clone(),
                }),
            })
            .collect()
    }
}

/// The rotation vector (axis × angle, rad) of `q`. nalgebra's `scaled_axis` takes the angle from
/// acos(w), which near the identity (where every difference here lives) loses ε/sin(θ/2) rad;
/// atan2 of the vector and scalar parts keeps full precision.
fn rotation_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    // the shorter way round: q and −q are the same rotation
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let n = v.norm();
    if n == 0.0 {
        return Vector3::zeros();
    }
    v * (2.0 * n.atan2(w) / n)
}

/// Solves (∂a/∂q)ᵀ τ = Q. The rails move the hexapod base rigidly and leave the leg lengths
/// alone, so ∂a/∂q = diag(I₂, ∂ℓ/∂pose): each rail's force is its own generalised force, and the
/// legs' solve the 6×6 system with the pose Jacobian.
fn actuator_forces(m: &Mechanism, q: &[f64; 8], gen: &Dofs) -> Result<[f64; 8], DynamicsError> {
    let pose = Pose8::from_dofs(q).hexapod;
    let hexapod = Vector6::from_fn(|i, _| gen[2 + i]);
    let legs = m
        .pose_jacobian(&pose)
        .transpose()
        .lu()
        .solve(&hexapod)
        .filter(|t| t.iter().all(|x| x.is_finite()))
        .ok_or(DynamicsError::Singular { dofs: *q })?;
    Ok([
        gen[0], gen[1], legs[0], legs[1], legs[2], legs[3], legs[4], legs[5],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix6, SMatrix};

    const OFFS: [f64; 5] = [-2.0, -1.0, 0.0, 1.0, 2.0];

    /// Five-point central first derivative from samples at −2h…2h.
    fn d1<T>(s: [T; 5], h: f64) -> T
    where
        T: Copy
            + std::ops::Add<Output = T>
            + std::ops::Sub<Output = T>
            + std::ops::Mul<f64, Output = T>,
    {
        ((s[0] - s[4]) + (s[3] - s[1]) * 8.0) * (1.0 / (12.0 * h))
    }

    fn d1f<T>(f: impl Fn(f64) -> T, h: f64) -> T
    where
        T: Copy
            + std::ops::Add<Output = T>
            + std::ops::Sub<Output = T>
            + std::ops::Mul<f64, Output = T>,
    {
        d1(OFFS.map(|k| f(k * h)), h)
    }

    /// A massive link where it is: mass kg, COM (world, m), inertia about it (world axes,
    /// kg·m²), orientation.
    struct Body {
        name: String,
        mass: f64,
        com: Vector3<f64>,
        inertia: Matrix3<f64>,
        rot: UnitQuaternion<f64>,
    }

    /// The test's own reading of the URDF's <inertial>s, placed by `link_poses` at q.
    fn bodies(m: &Mechanism, q: &[f64; 8]) -> Vec<Body> {
        m.link_poses(&Pose8::from_dofs(q))
            .into_iter()
            .filter_map(|(name, pose)| {
                let i = &m.robot.links.iter().find(|l| l.name == name)?.inertial;
                if i.mass.value <= 0.0 {
                    return None;
                }
                let (o, t) = (&i.origin, &i.inertia);
                let r =
                    pose.rotation * UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]);
                let tensor = Matrix3::new(
                    t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
                );
                let r = r.to_rotation_matrix();
                Some(Body {
                    name,
                    mass: i.mass.value,
                    com: (pose * Point3::new(o.xyz[0], o.xyz[1], o.xyz[2])).coords,
                    inertia: r.matrix() * tensor * r.matrix().transpose(),
                    rot: pose.rotation,
                })
            })
            .collect()
    }

    /// Actuator coordinates: rails (m) and the six actuator positions (m).
    fn actuators(m: &Mechanism, q: &[f64; 8]) -> SVector<f64, 8> {
        let legs = m.inverse(&Pose8::from_dofs(q).hexapod).actuator_m;
        SVector::from_fn(|i, _| if i < 2 { q[i] } else { legs[i - 2] })
    }

    /// The bundled mechanism with massless legs (crosses, lower and upper parts).
    fn massless_legs() -> Mechanism {
        let mut m = Mechanism::bundled().clone();
        for l in m.robot.links.iter_mut() {
            if l.name.starts_with("leg")
                && ["_cross", "_lower", "_upper"]
                    .iter()
                    .any(|p| l.name.ends_with(p))
            {
                l.inertial.mass.value = 0.0;
            }
        }
        m
    }

    /// `platform` and every link fixed to it.
    fn platform_side(m: &Mechanism) -> Vec<String> {
        let mut out = vec!["platform".to_string()];
        let mut k = 0;
        while k < out.len() {
            for j in &m.robot.joints {
                if j.parent.link == out[k] && j.joint_type == urdf_rs::JointType::Fixed {
                    out.push(j.child.link.clone());
                }
            }
            k += 1;
        }
        out
    }

    /// The platform frame's origin in the world at q, m.
    fn platform_origin(m: &Mechanism, q: &[f64; 8]) -> Vector3<f64> {
        let poses = m.link_poses(&Pose8::from_dofs(q));
        poses
            .iter()
            .find(|(n, _)| n == "platform")
            .unwrap()
            .1
            .translation
            .vector
    }

    /// Largest deviation over the largest |want|.
    fn rel_err(got: &[f64], want: &[f64]) -> f64 {
        let scale = want.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        got.iter()
            .zip(want)
            .fold(0.0f64, |a, (g, w)| a.max((g - w).abs()))
            / scale
    }

    /// Leg forces that exert the wrench (force, moment about the platform origin; world = base
    /// axes) on the platform, by virtual power through the analytic Jacobian: Jᵀτ = [F; N].
    fn legs_for_wrench(m: &Mechanism, q: &[f64; 8], f: Vector3<f64>, n: Vector3<f64>) -> [f64; 6] {
        let j: Matrix6<f64> = m.jacobian(&Pose8::from_dofs(q).hexapod);
        let w = Vector6::new(f.x, f.y, f.z, n.x, n.y, n.z);
        let t = j.transpose().lu().solve(&w).unwrap();
        [t[0], t[1], t[2], t[3], t[4], t[5]]
    }

    #[test]
    fn massless_legs_heave_leg_forces_are_the_platform_weight_and_thrust_through_the_jacobian() {
        let m = massless_legs();
        let id = InverseDynamics::new(&m);
        let side = platform_side(&m);
        let az = 2.5;
        for q in [
            [0.4, -0.3, 0.0, 0.0, 0.08, 0.0, 0.0, 0.0],
            [1.1, 0.6, 0.03, -0.05, -0.06, 0.07, -0.05, 0.12],
        ] {
            let qdd = [0.0, 0.0, 0.0, 0.0, az, 0.0, 0.0, 0.0];
            let tau = id.actuator_forces_n(&m, &q, &[0.0; 8], &qdd).unwrap();
            let bodies: Vec<Body> = bodies(&m, &q)
                .into_iter()
                .filter(|b| side.contains(&b.name))
                .collect();
            let mass: f64 = bodies.iter().map(|b| b.mass).sum();
            let com = bodies.iter().map(|b| b.com * b.mass).sum::<Vector3<f64>>() / mass;
            let origin = platform_origin(&m, &q);
            let f = Vector3::new(0.0, 0.0, mass * (G_MPS2 + az));
            let legs = legs_for_wrench(&m, &q, f, (com - origin).cross(&f));
            let want = [
                0.0, 0.0, legs[0], legs[1], legs[2], legs[3], legs[4], legs[5],
            ];
            let e = rel_err(&tau, &want);
            // measured 4e-13: only rounding is left
            assert!(e < 1e-9, "q {q:?}: {tau:?} vs {want:?} ({e:.1e})");
        }
    }

    /// `ω = E·ė` for R = Rz(yaw)·Ry(pitch)·Rx(roll), and Ė.
    fn euler_map(e: &[f64], ed: &[f64]) -> (Matrix3<f64>, Matrix3<f64>) {
        let (sp, cp) = e[1].sin_cos();
        let (sy, cy) = e[2].sin_cos();
        let (pd, yd) = (ed[1], ed[2]);
        let map = Matrix3::new(cp * cy, -sy, 0.0, cp * sy, cy, 0.0, -sp, 0.0, 1.0);
        let dmap = Matrix3::new(
            -sp * pd * cy - cp * sy * yd,
            -cy * yd,
            0.0,
            -sp * pd * sy + cp * cy * yd,
            -sy * yd,
            0.0,
            -cp * pd,
            0.0,
            0.0,
        );
        (map, dmap)
    }

    #[test]
    fn massless_legs_general_motion_matches_newton_euler_of_the_platform() {
        let m = massless_legs();
        let id = InverseDynamics::new(&m);
        let side = platform_side(&m);
        let q = [0.7, -1.2, 0.04, -0.03, 0.05, 0.06, -0.08, 0.15];
        let qd = [0.9, -0.6, 0.2, -0.3, 0.25, 0.5, -0.4, 0.7];
        let qdd = [3.0, -2.0, 1.5, 2.5, -3.5, 4.0, -2.5, 3.0];
        let tau = id.actuator_forces_n(&m, &q, &qd, &qdd).unwrap();

        let (map, dmap) = euler_map(&q[5..], &qd[5..]);
        let ed = Vector3::new(qd[5], qd[6], qd[7]);
        let w = map * ed;
        let alpha = map * Vector3::new(qdd[5], qdd[6], qdd[7]) + dmap * ed;
        let a_origin = Vector3::new(qdd[0] + qdd[2], qdd[1] + qdd[3], qdd[4]);
        let origin = platform_origin(&m, &q);
        let g = Vector3::new(0.0, 0.0, -G_MPS2);
        let (mut f, mut n) = (Vector3::zeros(), Vector3::zeros());
        let mut platform_mass = 0.0;
        for b in bodies(&m, &q).iter().filter(|b| side.contains(&b.name)) {
            platform_mass += b.mass;
            let r = b.com - origin;
            let a = a_origin + alpha.cross(&r) + w.cross(&w.cross(&r));
            let fi = b.mass * (a - g);
            f += fi;
            n += r.cross(&fi) + b.inertia * alpha + w.cross(&(b.inertia * w));
        }
        let legs = legs_for_wrench(&m, &q, f, n);
        // the rest (carriages, base; the legs are massless) translates with the rails
        let rest = |dof| mass_moved_by(&m, &q, dof) - platform_mass;
        let want = [
            rest(0) * qdd[0] + f.x,
            rest(1) * qdd[1] + f.y,
            legs[0],
            legs[1],
            legs[2],
            legs[3],
            legs[4],
            legs[5],
        ];
        let e = rel_err(&tau, &want);
        // measured 4e-12: the finite differences' error
        assert!(e < 1e-9, "{tau:?} vs {want:?} ({e:.1e})");
    }

    /// Total mass of the links `dof` moves (their poses change with it).
    fn mass_moved_by(m: &Mechanism, q: &[f64; 8], dof: usize) -> f64 {
        let mut moved = *q;
        moved[dof] += 1.0;
        bodies(m, q)
            .iter()
            .zip(bodies(m, &moved))
            .filter(|(a, b)| (a.com - b.com).norm() > 0.5)
            .map(|(a, _)| a.mass)
            .sum()
    }

    #[test]
    fn rail_acceleration_needs_the_carried_mass_times_it_and_nothing_on_the_other_rail() {
        let m = Mechanism::bundled();
        let id = InverseDynamics::new(m);
        let q = [0.5, -0.8, 0.03, 0.02, -0.04, 0.05, -0.04, 0.1];
        // the rails' speed makes no force, only their acceleration
        let qd = [0.7, -0.4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for (dof, a) in [(0, 1.7), (1, -2.3)] {
            let mut qdd = [0.0; 8];
            qdd[dof] = a;
            let tau = id.actuator_forces_n(m, &q, &qd, &qdd).unwrap();
            let want = mass_moved_by(m, &q, dof) * a;
            let e = ((tau[dof] - want) / want).abs();
            let other = (tau[1 - dof] / want).abs();
            assert!(e < 1e-8, "rail {dof}: {} N vs {want} N", tau[dof]);
            assert!(other < 1e-8, "other rail {} N", tau[1 - dof]);
        }
    }

    #[test]
    fn gravity_at_a_tilted_pose_is_the_potential_gradient_through_the_actuator_jacobian() {
        let m = Mechanism::bundled();
        let id = InverseDynamics::new(m);
        let q = [1.2, -0.7, 0.05, -0.04, 0.03, 0.08, -0.06, 0.1];
        const H: f64 = 1e-3;
        let potential =
            |q: &[f64; 8]| -> f64 { bodies(m, q).iter().map(|b| b.mass * G_MPS2 * b.com.z).sum() };
        let along = |j: usize, s: f64| {
            let mut p = q;
            p[j] += s;
            p
        };
        let grad = SVector::<f64, 8>::from_fn(|j, _| d1f(|s| potential(&along(j, s)), H));
        let mut jac = SMatrix::<f64, 8, 8>::zeros();
        for j in 0..8 {
            jac.set_column(j, &d1f(|s| actuators(m, &along(j, s)), H));
        }
        let want = jac.transpose().lu().solve(&grad).unwrap();
        let tau = id.actuator_forces_n(m, &q, &[0.0; 8], &[0.0; 8]).unwrap();
        let e = rel_err(&tau, want.as_slice());
        // measured 2e-12; gravity is vertical, the rails horizontal: exactly 0
        assert!(e < 1e-9, "{tau:?} vs {want:?} ({e:.1e})");
        assert!(tau[0].abs() < 1e-6 && tau[1].abs() < 1e-6, "rails {tau:?}");
    }

    /// A smooth trajectory inside the workspace: (q, q̇, q̈) at t s.
    fn trajectory(t: f64) -> ([f64; 8], [f64; 8], [f64; 8]) {
        const MID: [f64; 8] = [0.2, -0.3, 0.02, -0.01, 0.03, 0.02, -0.03, 0.05];
        const AMP: [f64; 8] = [0.8, 0.6, 0.08, 0.06, 0.05, 0.06, 0.05, 0.08];
        const RATE: [f64; 8] = [1.1, 1.6, 2.3, 2.9, 3.7, 2.6, 3.1, 1.9];
        const PHASE: [f64; 8] = [0.3, 1.2, 2.0, 0.7, 2.9, 1.6, 0.1, 2.4];
        let mut out = ([0.0; 8], [0.0; 8], [0.0; 8]);
        for j in 0..8 {
            let (s, c) = (RATE[j] * t + PHASE[j]).sin_cos();
            out.0[j] = MID[j] + AMP[j] * s;
            out.1[j] = AMP[j] * RATE[j] * c;
            out.2[j] = -AMP[j] * RATE[j] * RATE[j] * s;
        }
        out
    }

    /// Kinetic + potential energy, J, with each link's velocities from time differences of
    /// `link_poses` along the trajectory.
    fn energy_j(m: &Mechanism, t: f64, dt: f64) -> f64 {
        let samples = OFFS.map(|k| bodies(m, &trajectory(t + k * dt).0));
        (0..samples[2].len())
            .map(|i| {
                let b = &samples[2][i];
                let v = d1(std::array::from_fn(|k| samples[k][i].com), dt);
                let w = d1(
                    std::array::from_fn(|k| (samples[k][i].rot * b.rot.inverse()).scaled_axis()),
                    dt,
                );
                0.5 * b.mass * v.norm_squared()
                    + 0.5 * w.dot(&(b.inertia * w))
                    + b.mass * G_MPS2 * b.com.z
            })
            .sum()
    }

    #[test]
    fn actuator_power_equals_the_rate_of_change_of_energy_along_a_trajectory() {
        let m = Mechanism::bundled();
        let id = InverseDynamics::new(m);
        const DT: f64 = 1e-3;
        let mut worst: f64 = 0.0;
        for t in [0.0, 0.37, 1.1, 2.45, 3.9] {
            let (q, qd, qdd) = trajectory(t);
            assert!(
                m.violations(&Pose8::from_dofs(&q)).is_empty(),
                "t {t}: unreachable"
            );
            let tau = SVector::from(id.actuator_forces_n(m, &q, &qd, &qdd).unwrap());
            let rates = d1f(|s| actuators(m, &trajectory(t + s).0), DT);
            let power = tau.dot(&rates);
            let scale: f64 = tau.component_mul(&rates).abs().sum();
            let de_dt = d1f(|s| energy_j(m, t + s, DT), DT);
            let e = (power - de_dt).abs() / scale;
            worst = worst.max(e);
        }
        assert!(
            // measured 4e-11: the nested time differences' error
            worst < 1e-8,
            "power balance off by {worst:.1e} of the actuators' power"
        );
    }

    #[test]
    fn zero_mass_links_are_skipped() {
        let all = InverseDynamics::new(Mechanism::bundled());
        let reduced = InverseDynamics::new(&massless_legs());
        assert!(all.links().iter().any(|l| l.name == "leg3_lower"));
        assert!(all
            .links()
            .iter()
            .all(|l| l.mass_kg > 0.0 && l.name != "cabin"));
        assert_eq!(reduced.links().len(), all.links().len() - 18);
        assert!(reduced.links().iter().all(|l| !l.name.starts_with("leg")));
    }

    #[test]
    fn non_finite_motion_is_an_error_not_a_panic() {
        let m = Mechanism::bundled();
        let mut qd = [0.0; 8];
        qd[4] = f64::NAN;
        let r = InverseDynamics::new(m).actuator_forces_n(m, &[0.0; 8], &qd, &[0.0; 8]);
        assert_eq!(
            r,
            Err(DynamicsError::NonFinite {
                input: "q̇", dof: 4
            })
        );
    }
}
