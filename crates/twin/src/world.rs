//! Building the Rapier world from the mechanism and stepping it.

use mechanism::{urdf_rs, Mechanism, Pose6, Pose8, ViolationKind};

use crate::end_stops::EndStops;
use crate::momentum::Momenta;
use crate::monitor::{BreachKind, Monitor};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use mechanism::G_MPS2;

/// Servo gains (SI): stiffness N/m, damping N·s/m, integral 1/s on the position error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoGains {
    pub stiffness: f64,
    pub damping: f64,
    pub integral_per_s: f64,
}

/// Twin settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwinConfig {
    /// Physics step, s (default 2 ms: five physics steps per 10 ms cueing tick; the tick must
    /// be a whole number of steps).
    pub physics_dt_s: f64,
    /// Rapier substeps per step (Rapier's `num_solver_iterations`: each rebuilds every joint
    /// constraint from the current poses, solves velocities and integrates positions).
    pub solver_iterations: usize,
    /// Projected Gauss-Seidel sweeps of the velocity solve in each substep.
    pub pgs_iterations: usize,
    /// Sweeps of the position-error (stabilisation) solve in each substep.
    pub stabilization_iterations: usize,
    pub leg_servo: ServoGains,
    pub rail_servo: ServoGains,
    /// Tracking-error thresholds of the monitor: hexapod translations m, rotations rad, rails m
    /// (the rails' servos are an order of magnitude slower than the legs').
    pub tracking_limit_m: f64,
    pub tracking_limit_rad: f64,
    pub tracking_limit_rail_m: f64,
    /// Hexapod DOF boxes (x, y, z, roll, pitch, yaw) the monitor checks (Table I), if any.
    pub dof_limits: Option<[f64; 6]>,
}

/// Wall-clock time spent in the twin, s, by part.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TwinTiming {
    /// Rapier's step (collision detection, constraint solver, integration).
    pub physics_s: f64,
    /// The servo models (targets, motors).
    pub servo_s: f64,
    /// The monitor's checks (kinematics of the measured pose, limits, events).
    pub monitor_s: f64,
}

/// An injected fault, from `start_s` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// Leg `n` (1-based) loses its actuator force.
    LegStall(usize),
    /// Leg `n`'s servo drives to its upper end stop at full speed.
    LegRunaway(usize),
    /// The cueing output is held (the setpoint generator stops taking commands).
    CommandFreeze,
    /// Rail 0 (X) or 1 (Y) is clamped by its brake.
    RailBrake(usize),
}

impl Default for TwinConfig {
    fn default() -> Self {
        Self {
            // 2 ms steps of three substeps (0.67 ms) with 4 velocity and 4 position sweeps:
            // urban / highway / slalom track to 3.17/3.07/4.91 mm with twin-vs-ideal f̂x RMSE
            // 0.031/0.023/0.031 m/s², within 4 % of 1 ms × 2 × 4 × 4 (3.18/3.26/5.12,
            // 0.030/0.022/0.030), at three quarters of its substeps and half its steps (the
            // narrow phase, servos and monitor run per step). Rejected, measured the same way
            // (loop-closure gap ≤ 1.7 µm in all): 1 ms × 1 × 4 × 4 and 2 ms × 2 × 4 × 4
            // (1 ms substeps) let a loop closed on the raw measured velocity go unstable
            // (urban, braking law: 5 422 and 9 infeasible QPs, highway 4 846; 0 here); 1 ms ×
            // 2 × 2 × 2 likewise; 2 ms × 3 × 3 × 3 left 1/0/2 there and f̂x +6 %; 5 ms steps let
            // f̂x RMSE rise 10–20 % (the setpoint moves in 5 ms jumps). Rapier's joint warm
            // starting changed none of these by more than 1 %.
            physics_dt_s: 2e-3,
            solver_iterations: 3,
            pgs_iterations: 4,
            stabilization_iterations: 4,
            // ≈ 45 Hz on ~250 kg per leg, ζ ≈ 0.85. At 6e6 N/m (≈ 25 Hz) the MPC's measured-
            // state feedback through the servo lag went unstable at urban's first braking.
            leg_servo: ServoGains {
                stiffness: 2.0e7,
                damping: 1.2e5,
                integral_per_s: 20.0,
            },
            // ≈ 3 Hz on the moving mass of the rails
            rail_servo: ServoGains {
                stiffness: 2.0e6,
                damping: 2.0e5,
                integral_per_s: 2.0,
            },
            tracking_limit_m: 5e-3,
            tracking_limit_rad: 0.5f64.to_radians(),
            tracking_limit_rail_m: 0.02,
            dof_limits: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    #[error("twin: the URDF has no link `{0}` with an <inertial>; fix: give every moving link a mass and inertia")]
    MissingInertia(String),
    #[error("twin: pose command is not finite ({0})")]
    NonFinite(String),
    #[error("twin: the mechanism has no joint `{0}`; fix: load the URDF with mechanism::Mechanism::load, which requires it (see the mechanism crate docs)")]
    MissingJoint(String),
    #[error("twin: the mechanism has {0}; fix: load the URDF with mechanism::Mechanism::load, which requires six legs each closed by its leg{{i}}_spherical loop joint")]
    BadLegs(String),
}

/// What the twin measures at the end of a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwinMeasurement {
    /// Measured 8-DOF pose (platform relative to the hexapod base, rails from their carriages).
    pub pose: Pose8,
    /// Rates of the 8 DOFs at the end of the last physics step: rails m/s; platform linear m/s
    /// in the base frame; roll/pitch/yaw rates (Euler-angle rates), rad/s. The positions'
    /// change over the step plus half the velocity change over it (`Twin::measured_rates`),
    /// not Rapier's velocities, which read +3.3 mm/s of heave at rest and up to 15 mm/s off in
    /// a 2 Hz heave.
    pub rates: [f64; 8],
    /// Specific force at the head, head frame, m/s² (mean over the last tick).
    pub head_specific_force_mps2: Vector3<f64>,
    /// Angular velocity of the head frame in the head frame, rad/s.
    pub head_angular_velocity_radps: Vector3<f64>,
    /// Leg lengths between joint centres, m.
    pub leg_lengths_m: [f64; 6],
    /// Largest gap between the two halves of a loop-closing spherical joint, m.
    pub loop_gap_m: f64,
}

struct Servo {
    /// `rail_x`, `rail_y`, `leg{n}_actuator`: the element its events name.
    name: String,
    joint: ImpulseJointHandle,
    /// NaN while the drive is stalled (its force cap forced to zero by a fault), else 0.
    commanded_force_n: f64,
    target_m: f64,
    integral_m: f64,
    gains: ServoGains,
    velocity_limit: f64,
    effort_limit: f64,
    lower: f64,
    upper: f64,
}

/// The running twin.
pub struct Twin {
    pub mechanism: Mechanism,
    pub config: TwinConfig,
    world: PhysicsWorld,
    rail_x: RigidBodyHandle,
    base: RigidBodyHandle,
    platform: RigidBodyHandle,
    rail_x_origin: Vector3<f64>,
    base_origin: Vector3<f64>,
    servos: Vec<Servo>,
    time_s: f64,
    pub monitor: Monitor,
    pub timing: TwinTiming,
    pub(crate) end_stops: EndStops,
    /// Link name of each collider (indexed by its user data).
    collider_links: Vec<String>,
    /// Every URDF link but the legs': the body it rides on and its origin in that body's frame.
    links: Vec<(String, RigidBodyHandle, Vector3<f64>)>,
    /// Each leg's lower body (cross and lower leg) and upper body.
    legs: Vec<[RigidBodyHandle; 2]>,
    faults: Vec<(Fault, f64)>,
    /// Set by the setpoint generator while it holds a command other than the MCA's (the
    /// largest difference, m/s² or rad/s²).
    pub(crate) stale_command: Option<f64>,
    head_velocity: Vector3<f64>,
    head_specific_force: Vector3<f64>,
    /// Per servo (rails then legs), the force its drive and end stop applied over the last
    /// physics step, N (see [`Twin::actuator_forces_n`]).
    step_forces_n: Vec<f64>,
    /// The measured DOF rates after the last physics step ([`Twin::measured_rates`]), and the
    /// DOFs and Rapier's DOF rates then, where the next step starts from.
    rates: [f64; 8],
    last_dofs: [f64; 8],
    last_solver_rates: [f64; 8],
    /// The bodies' momenta at the start of the physics step, for the actuators' forces.
    momenta: Momenta,
    /// Whether the last narrow phase found a collider pair within Rapier's prediction
    /// distance (2 cm): a contact may act in the next step.
    contact_near: bool,
    substepped_steps: usize,
    /// The momentum-derived forces of the last step (computed in every step).
    momentum_forces_n: [f64; 8],
    /// Sum the substeps' impulses in every step (the unit tests' check of the momenta).
    pub(crate) always_by_impulses: bool,
}

fn v(a: &Vector3<f64>) -> Vec3 {
    Vec3::new(a.x as f32, a.y as f32, a.z as f32)
}

fn nv(a: Vec3) -> Vector3<f64> {
    Vector3::new(a.x as f64, a.y as f64, a.z as f64)
}

fn quat(r: &Rotation3<f64>) -> Rotation {
    let q = UnitQuaternion::from_rotation_matrix(r);
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

fn nrot(q: &Rotation) -> Rotation3<f64> {
    let uq = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ));
    uq.to_rotation_matrix()
}

fn pose(t: &Vector3<f64>, r: &Rotation3<f64>) -> Pose {
    Pose::from_parts(v(t), quat(r))
}

/// Mass properties of a URDF link in the link frame.
fn link_mass(m: &Mechanism, name: &str) -> Result<MassProperties, TwinError> {
    let link = m
        .robot
        .links
        .iter()
        .find(|l| l.name == name)
        .ok_or_else(|| TwinError::MissingInertia(name.into()))?;
    let i = &link.inertial;
    if i.mass.value <= 0.0 {
        return Err(TwinError::MissingInertia(name.into()));
    }
    let t = &i.inertia;
    let inertia = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    let o = &i.origin;
    let rot = Rotation3::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]);
    // inertia about the COM expressed in the link frame
    let inertia_link = rot.matrix() * inertia * rot.matrix().transpose();
    let mat = rapier3d::math::Matrix::from_cols(
        v(&inertia_link.column(0).into_owned()),
        v(&inertia_link.column(1).into_owned()),
        v(&inertia_link.column(2).into_owned()),
    );
    Ok(MassProperties::with_inertia_matrix(
        Vec3::new(o.xyz[0] as f32, o.xyz[1] as f32, o.xyz[2] as f32),
        i.mass.value as f32,
        mat,
    ))
}

fn joint_origin(m: &Mechanism, name: &str) -> Result<(Vector3<f64>, Rotation3<f64>), TwinError> {
    // validated by the mechanism crate; a typed error anyway (a hand-built Mechanism)
    let j = m
        .robot
        .joints
        .iter()
        .find(|j| j.name == name)
        .ok_or_else(|| TwinError::MissingJoint(name.into()))?;
    let o = &j.origin;
    Ok((
        Vector3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
        Rotation3::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
    ))
}

impl Twin {
    /// Builds the world at the neutral pose and lets it settle under gravity for `settle_s`.
    pub fn new(mechanism: &Mechanism, config: TwinConfig) -> Result<Self, TwinError> {
        let m = mechanism.clone();
        let mut world = PhysicsWorld::new();
        world.gravity = Vec3::new(0.0, 0.0, -G_MPS2 as f32);
        world.integration_parameters.dt = config.physics_dt_s as f32;
        world.integration_parameters.num_solver_iterations = config.solver_iterations.max(1);
        world.integration_parameters.num_internal_pgs_iterations = config.pgs_iterations.max(1);
        world
            .integration_parameters
            .num_internal_stabilization_iterations = config.stabilization_iterations.max(1);
        // nothing in the machine moves fast enough to tunnel through a collider in a step
        world.integration_parameters.max_ccd_substeps = 0;
        let ground = world.bodies.insert(RigidBodyBuilder::fixed().build());

        // World poses at neutral, from the joint origins.
        if m.legs.len() != 6 || m.loops.len() != m.legs.len() {
            return Err(TwinError::BadLegs(format!(
                "{} legs and {} loop closures",
                m.legs.len(),
                m.loops.len()
            )));
        }
        let (rx_o, _) = joint_origin(&m, "rail_x")?;
        let (ry_o, _) = joint_origin(&m, "rail_y")?;
        let (mount_o, _) = joint_origin(&m, "hexapod_mount")?;
        let rail_x_origin = rx_o;
        let base_origin = rx_o + ry_o + mount_o;
        let eye = Rotation3::identity();

        let dynamic = |p: Pose, mp: MassProperties| {
            RigidBodyBuilder::dynamic()
                .pose(p)
                .additional_mass_properties(mp)
                .can_sleep(false)
                .build()
        };
        let rail_x = world.bodies.insert(dynamic(
            pose(&rail_x_origin, &eye),
            link_mass(&m, "rail_x_carriage")?,
        ));
        // Y carriage and hexapod base are one body, in the base's frame.
        let carriage_y =
            link_mass(&m, "rail_y_carriage")?.transform_by(&Pose::from_translation(v(&(-mount_o))));
        let base = world.bodies.insert(dynamic(
            pose(&base_origin, &eye),
            carriage_y + link_mass(&m, "hexapod_base")?,
        ));
        let platform_origin = base_origin + m.platform_neutral_m;
        let platform = world.bodies.insert(dynamic(
            pose(&platform_origin, &eye),
            link_mass(&m, "platform")?,
        ));

        let rail = |axis: Vec3,
                    anchor1: Vector3<f64>,
                    anchor2: Vector3<f64>,
                    lim: mechanism::RailLimits| {
            PrismaticJointBuilder::new(axis)
                .local_anchor1(v(&anchor1))
                .local_anchor2(v(&anchor2))
                .limits([lim.lower_m as f32, lim.upper_m as f32])
                .motor_model(MotorModel::ForceBased)
                .motor_max_force(lim.effort_n as f32)
                .contacts_enabled(false)
                .build()
        };
        let jx = world.impulse_joints.insert(
            ground,
            rail_x,
            rail(Vec3::X, rail_x_origin, Vector3::zeros(), m.rail_x),
            true,
        );
        let jy = world.impulse_joints.insert(
            rail_x,
            base,
            rail(Vec3::Y, ry_o, -mount_o, m.rail_y),
            true,
        );
        let mut servos = vec![
            Servo {
                name: "rail_x".into(),
                commanded_force_n: 0.0,
                joint: jx,
                target_m: 0.0,
                integral_m: 0.0,
                gains: config.rail_servo,
                velocity_limit: m.rail_x.velocity_mps,
                effort_limit: m.rail_x.effort_n,
                lower: m.rail_x.lower_m,
                upper: m.rail_x.upper_m,
            },
            Servo {
                name: "rail_y".into(),
                commanded_force_n: 0.0,
                joint: jy,
                target_m: 0.0,
                integral_m: 0.0,
                gains: config.rail_servo,
                velocity_limit: m.rail_y.velocity_mps,
                effort_limit: m.rail_y.effort_n,
                lower: m.rail_y.lower_m,
                upper: m.rail_y.upper_m,
            },
        ];

        let neutral = m.inverse(&Pose6::default());
        let to_z = Rotation3::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2);
        let mut leg_bodies: Vec<[RigidBodyHandle; 2]> = Vec::new();
        for (i, leg) in m.legs.iter().enumerate() {
            let n = i + 1;
            let frame = leg.ujoint_frame;
            let at = base_origin + leg.base_point_m;
            let q0 = neutral.actuator_m[i];
            // the cross rides on the lower leg: its 1 kg turns with the lower leg about the
            // U-joint's first axis and the centre, and a body less in each of six closed
            // chains is fewer constraints per substep and a better-conditioned solve
            let lower = world.bodies.insert(dynamic(
                pose(&at, &frame),
                link_mass(&m, &format!("leg{n}_cross"))? + link_mass(&m, &format!("leg{n}_lower"))?,
            ));
            let upper_at = at + frame * Vector3::new(0.0, 0.0, q0);
            let upper = world.bodies.insert(dynamic(
                pose(&upper_at, &frame),
                link_mass(&m, &format!("leg{n}_upper"))?,
            ));
            let [(ax_lo, ax_hi), (ay_lo, ay_hi)] = leg.ujoint_limits_rad;
            // U-joint: the centre and the spin about the leg axis locked, tilt about the
            // U-frame's x and y free. Rapier locks the spin's quaternion component, so the
            // lower leg may spin by up to ½·θx·θy against a Hooke joint's cross: nothing the
            // leg carries depends on it (the rod's tip is a spherical joint) and the reported
            // link frames are the exact Hooke ones (`hooke_frames`).
            let mask = JointAxesMask::LIN_AXES | JointAxesMask::ANG_Z;
            let ujoint = GenericJointBuilder::new(mask)
                .local_frame1(pose(&leg.base_point_m, &frame))
                .local_frame2(Pose::identity())
                .limits(JointAxis::AngX, [ax_lo as f32, ax_hi as f32])
                .limits(JointAxis::AngY, [ay_lo as f32, ay_hi as f32])
                .contacts_enabled(false)
                .build();
            world.impulse_joints.insert(base, lower, ujoint, true);
            // actuator along the leg (joint X = leg z); joint coordinate = q
            let (s_lo, s_hi) = leg.stroke_m;
            let act = GenericJointBuilder::new(JointAxesMask::LOCKED_PRISMATIC_AXES)
                .local_frame1(pose(&Vector3::zeros(), &to_z))
                .local_frame2(pose(&Vector3::zeros(), &to_z))
                .limits(JointAxis::LinX, [s_lo as f32, s_hi as f32])
                .motor_model(JointAxis::LinX, MotorModel::ForceBased)
                .motor_max_force(JointAxis::LinX, leg.force_limit_n as f32)
                .contacts_enabled(false)
                .build();
            let ja = world.impulse_joints.insert(lower, upper, act, true);
            servos.push(Servo {
                name: format!("{}_actuator", leg.name),
                commanded_force_n: 0.0,
                joint: ja,
                target_m: q0,
                integral_m: 0.0,
                gains: config.leg_servo,
                velocity_limit: leg.velocity_limit_mps,
                effort_limit: leg.force_limit_n,
                lower: s_lo,
                upper: s_hi,
            });
            // loop closure: spherical from the rod's tip to the platform point
            let lp = m
                .loops
                .iter()
                .find(|l| l.name == format!("leg{n}_spherical"))
                .ok_or_else(|| TwinError::BadLegs(format!("no loop closure leg{n}_spherical")))?;
            let sph = SphericalJointBuilder::new()
                .local_anchor1(v(&lp.parent_xyz_m))
                .local_anchor2(v(&lp.child_xyz_m))
                .contacts_enabled(false)
                .build();
            world.impulse_joints.insert(upper, platform, sph, true);
            leg_bodies.push([lower, upper]);
        }
        // Colliders from the URDF's collision geometry, on the body each link belongs to.
        let (cab_o, _) = joint_origin(&m, "cabin_mount")?;
        let (seat_o, _) = joint_origin(&m, "seat_mount")?;
        let mut placement: Vec<(String, RigidBodyHandle, Vector3<f64>)> = vec![
            ("rail_x_carriage".into(), rail_x, Vector3::zeros()),
            ("rail_y_carriage".into(), base, -mount_o),
            ("hexapod_base".into(), base, Vector3::zeros()),
            ("platform".into(), platform, Vector3::zeros()),
            ("cabin".into(), platform, cab_o),
            ("seat".into(), platform, seat_o),
        ];
        for j in m
            .robot
            .joints
            .iter()
            .filter(|j| j.joint_type == urdf_rs::JointType::Fixed)
        {
            let body = match j.parent.link.as_str() {
                // each environment link on a fixed body of its own: contacts are off between
                // jointed bodies, and the X carriage is jointed to the ground body
                "world" => world.bodies.insert(RigidBodyBuilder::fixed().build()),
                "rail_x_carriage" => rail_x,
                _ => continue,
            };
            let o = &j.origin.xyz;
            placement.push((j.child.link.clone(), body, Vector3::new(o[0], o[1], o[2])));
        }
        // the legs' links are posed by `link_poses` from their joints (`hooke_frames`)
        let mut links = placement.clone();
        for (i, [lower, upper]) in leg_bodies.iter().enumerate() {
            for (part, h) in [("cross", lower), ("lower", lower), ("upper", upper)] {
                placement.push((format!("leg{}_{part}", i + 1), *h, Vector3::zeros()));
            }
        }
        let (head_o, _) = joint_origin(&m, "head_mount")?;
        links.push(("head".into(), platform, head_o));
        links.push(("world".into(), ground, Vector3::zeros()));
        let mut collider_links = Vec::new();
        for (link_name, body, offset) in &placement {
            let Some(link) = m.robot.links.iter().find(|l| &l.name == link_name) else {
                continue;
            };
            for c in &link.collision {
                let o = &c.origin;
                let rot = Rotation3::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]);
                let at = offset + Vector3::new(o.xyz[0], o.xyz[1], o.xyz[2]);
                let builder = match &c.geometry {
                    urdf_rs::Geometry::Box { size } => ColliderBuilder::cuboid(
                        (size[0] / 2.0) as f32,
                        (size[1] / 2.0) as f32,
                        (size[2] / 2.0) as f32,
                    )
                    .position(pose(&at, &rot)),
                    urdf_rs::Geometry::Sphere { radius } => {
                        ColliderBuilder::ball(*radius as f32).position(pose(&at, &rot))
                    }
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        // Rapier's cylinders run along y, URDF's along z
                        let y_to_z = Rotation3::from_axis_angle(
                            &Vector3::x_axis(),
                            std::f64::consts::FRAC_PI_2,
                        );
                        ColliderBuilder::cylinder((length / 2.0) as f32, *radius as f32)
                            .position(pose(&at, &(rot * y_to_z)))
                    }
                    _ => continue,
                };
                let collider = builder
                    .density(0.0)
                    .user_data(collider_links.len() as u128)
                    .build();
                world
                    .colliders
                    .insert_with_parent(collider, *body, &mut world.bodies);
                collider_links.push(link_name.clone());
            }
        }
        world.integration_parameters.contact_recycling = false;
        let end_stops = EndStops::new(&world.impulse_joints, &world.bodies, |h| {
            servos
                .iter()
                .find(|s| s.joint == h)
                .map_or(0.0, |s| s.velocity_limit)
        });
        let servo_count = servos.len();
        let mut momentum_bodies = vec![rail_x, base, platform];
        for [lo, up] in &leg_bodies {
            momentum_bodies.extend([*lo, *up]);
        }
        let anchors = (1..=6)
            .map(|n| {
                m.loops
                    .iter()
                    .find(|l| l.name == format!("leg{n}_spherical"))
                    .map_or(Vector3::zeros(), |l| l.child_xyz_m)
            })
            .collect();
        let momenta = Momenta::new(&world.bodies, &momentum_bodies, anchors);
        let mut twin = Self {
            mechanism: m,
            config,
            world,
            rail_x,
            base,
            platform,
            rail_x_origin,
            base_origin,
            servos,
            end_stops,
            time_s: 0.0,
            monitor: Monitor::default(),
            timing: TwinTiming::default(),
            collider_links,
            links,
            legs: leg_bodies,
            faults: Vec::new(),
            stale_command: None,
            head_velocity: Vector3::zeros(),
            head_specific_force: Vector3::new(0.0, 0.0, G_MPS2),
            step_forces_n: vec![0.0; servo_count],
            rates: [0.0; 8],
            last_dofs: [0.0; 8],
            last_solver_rates: [0.0; 8],
            momenta,
            contact_near: false,
            momentum_forces_n: [0.0; 8],
            substepped_steps: 0,
            always_by_impulses: false,
        };
        let pose = twin.pose_now();
        twin.last_dofs = pose.dofs();
        twin.last_solver_rates = twin.solver_rates(&pose.hexapod);
        Ok(twin)
    }

    /// World pose of every URDF link, from the bodies as simulated (leg links included, so a
    /// recording shows the legs as they bend and stretch).
    pub fn link_poses(&self) -> Vec<(String, nalgebra::Isometry3<f64>)> {
        let iso = |t: Vector3<f64>, r: &Rotation3<f64>| {
            nalgebra::Isometry3::from_parts(t.into(), UnitQuaternion::from_rotation_matrix(r))
        };
        let mut poses: Vec<_> = self
            .links
            .iter()
            .map(|(name, body, offset)| {
                let b = &self.world.bodies[*body];
                let r = nrot(b.rotation());
                (name.clone(), iso(nv(b.translation()) + r * offset, &r))
            })
            .collect();
        for (i, [lower, upper]) in self.legs.iter().enumerate() {
            let (cross_r, lower_r) = self.hooke_frames(i);
            let at = nv(self.world.bodies[*lower].translation());
            let tip = nv(self.world.bodies[*upper].translation());
            let n = i + 1;
            poses.push((format!("leg{n}_cross"), iso(at, &cross_r)));
            poses.push((format!("leg{n}_lower"), iso(at, &lower_r)));
            poses.push((format!("leg{n}_upper"), iso(tip, &lower_r)));
        }
        poses
    }

    /// World orientations of leg `i`'s cross and lower leg as a Hooke joint has them for the
    /// simulated leg axis: the cross turned about the U-frame's x, the leg about the cross's y.
    fn hooke_frames(&self, i: usize) -> (Rotation3<f64>, Rotation3<f64>) {
        let base = nrot(self.world.bodies[self.base].rotation());
        let u_frame = base * self.mechanism.legs[i].ujoint_frame;
        let lower = nrot(self.world.bodies[self.legs[i][0]].rotation());
        let axis = u_frame.inverse() * (lower * Vector3::z());
        let about_x = (-axis.y).atan2(axis.z);
        let about_y = axis.x.clamp(-1.0, 1.0).asin();
        let cross = u_frame * Rotation3::from_axis_angle(&Vector3::x_axis(), about_x);
        let leg = cross * Rotation3::from_axis_angle(&Vector3::y_axis(), about_y);
        (cross, leg)
    }

    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Schedules a fault at `start_s` (twin time).
    pub fn inject(&mut self, fault: Fault, start_s: f64) {
        self.faults.push((fault, start_s));
    }

    /// Force of each actuator over the last physics step (rails then legs), N: the impulse
    /// its drive and its end stop applied over all the step's substeps, divided by the step
    /// (from the bodies' momentum changes, or the impulses summed substep by substep while a
    /// contact or an end stop can act; see `physics_step`). Positive along the joint's axis on the moving side: a
    /// leg's pushes it longer, a rail's drives its carriage towards +x / +y. The monitor's
    /// leg and rail force checks judge these values.
    pub fn actuator_forces_n(&self) -> Vec<f64> {
        self.step_forces_n.clone()
    }

    /// The impulse of a joint's motor plus end stop along its free axis in the last Rapier
    /// step (one substep), N·s, on the joint's second body along the axis. Rapier's rows apply
    /// `+impulse` to the first body and `−impulse` to the second.
    fn axis_impulse_ns(&self, joint: ImpulseJointHandle) -> f64 {
        self.world.impulse_joints.get(joint).map_or(0.0, |j| {
            let motor = j.data.motor(JointAxis::LinX).map_or(0.0, |m| m.impulse);
            let stop = j.data.limits(JointAxis::LinX).map_or(0.0, |l| l.impulse);
            -(motor + stop) as f64
        })
    }

    /// One physics step of Rapier, each actuator's force over it and the measured rates at its
    /// end. Rapier keeps only the last substep's joint impulses (a leg servo's spring force
    /// changes by ~k·v·h from one substep to the next: the last substep's alone read
    /// −7 300 N·s/m × the leg's own extension rate off), so the forces come from the bodies'
    /// momentum changes over the step ([`Momenta`]: the drives' summed impulses to 4.5 N) —
    /// except while a contact or an end stop can act (within Rapier's 2 cm contact prediction
    /// distance, or armed by `end_stops`), whose impulses the momenta cannot tell from a
    /// drive's: then the step runs as its substeps, one Rapier step of one solver iteration
    /// each (the same motion to f32 rounding, at about twice the cost), and the drives' and end
    /// stops' own impulses are summed. None of urban's first 30 s needs this.
    fn physics_step(&mut self, dt: f64) {
        let substeps = self.config.solver_iterations.max(1);
        let by_impulses = self.always_by_impulses
            || substeps == 1
            || self.contact_near
            || self.end_stops.any_armed();
        let mut forces = std::mem::take(&mut self.step_forces_n);
        if by_impulses {
            self.substepped_steps += 1;
            let whole = self.world.integration_parameters;
            self.world.integration_parameters.dt = (dt / substeps as f64) as f32;
            self.world.integration_parameters.num_solver_iterations = 1;
            forces.iter_mut().for_each(|f| *f = 0.0);
            for _ in 0..substeps {
                self.world.step();
                for (sum, s) in forces.iter_mut().zip(&self.servos) {
                    *sum += self.axis_impulse_ns(s.joint) / dt;
                }
            }
            self.world.integration_parameters = whole;
            self.momentum_forces_n = self.momenta.forces_n(&self.world.bodies, dt);
        } else {
            self.world.step();
            self.momentum_forces_n = self.momenta.forces_n(&self.world.bodies, dt);
            forces.clear();
            forces.extend_from_slice(&self.momentum_forces_n);
        }
        self.step_forces_n = forces;
        self.contact_near = self
            .world
            .narrow_phase
            .contact_pairs()
            .any(|p| p.has_any_active_contact());
        let pose = self.pose_now();
        let q = pose.dofs();
        let r = self.solver_rates(&pose.hexapod);
        self.rates = Self::measured_rates(&self.last_dofs, &q, &self.last_solver_rates, &r, dt);
        self.last_dofs = q;
        self.last_solver_rates = r;
    }

    /// How many physics steps so far ran substep by substep (a contact or an end stop within
    /// reach; see `physics_step`).
    pub fn substepped_steps(&self) -> usize {
        self.substepped_steps
    }

    pub(crate) fn fault_active(&self, f: Fault) -> bool {
        self.faults
            .iter()
            .any(|(x, t)| *x == f && self.time_s >= *t)
    }

    /// Drives the servos towards a fixed 8-DOF pose (with its DOF rates as velocity
    /// feed-forward) for `duration_s`, in physics steps; returns the measurement at the end.
    pub fn run_command(
        &mut self,
        pose: &Pose8,
        rates: &[f64; 8],
        duration_s: f64,
    ) -> Result<TwinMeasurement, TwinError> {
        let p = (pose).dofs();
        self.drive(&p, rates, &[0.0; 8], false, duration_s)
    }

    /// Drives the servos along the constant-acceleration trajectory of the 8 DOFs that starts
    /// at `pos`, `vel` (DOF coordinates: m, rad; m/s, Euler-angle rates) with `acc` for
    /// `duration_s`: the setpoint is interpolated at every physics step, as a motion
    /// controller does between the cueing layer's ticks (a target that jumps once per tick
    /// rings the servos at the tick rate). Returns the measurement at the end.
    pub fn run_trajectory(
        &mut self,
        pos: &[f64; 8],
        vel: &[f64; 8],
        acc: &[f64; 8],
        duration_s: f64,
    ) -> Result<TwinMeasurement, TwinError> {
        self.drive(pos, vel, acc, true, duration_s)
    }

    fn drive(
        &mut self,
        pos: &[f64; 8],
        vel: &[f64; 8],
        acc: &[f64; 8],
        moving: bool,
        duration_s: f64,
    ) -> Result<TwinMeasurement, TwinError> {
        if let Some(k) = pos
            .iter()
            .chain(vel)
            .chain(acc)
            .position(|x| !x.is_finite())
        {
            return Err(TwinError::NonFinite(format!("component {k}")));
        }
        let dt = self.config.physics_dt_s;
        let steps = (duration_s / dt).round().max(1.0) as usize;
        let v_start = self.head_velocity_now();
        let mut targets = [0.0; 8];
        let mut target_rates = [0.0; 8];
        for n in 1..=steps {
            let t0 = std::time::Instant::now();
            let t = if moving { n as f64 * dt } else { 0.0 };
            let mut p = [0.0; 8];
            let mut v = [0.0; 8];
            for d in 0..8 {
                p[d] = pos[d] + vel[d] * t + 0.5 * acc[d] * t * t;
                v[d] = vel[d] + acc[d] * t;
            }
            let pose = Pose8::from_dofs(&p);
            // a fixed target needs its inverse kinematics once, a moving one every step
            if moving || n == 1 {
                let h = pose.hexapod;
                let legs = self.mechanism.inverse(&h);
                let twist = mechanism::Twist {
                    linear: [v[2], v[3], v[4]],
                    angular: h.omega_of_euler_rates([v[5], v[6], v[7]]),
                };
                let leg_rates = self.mechanism.leg_velocities(&h, &twist);
                targets = [p[0], p[1], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
                target_rates = [v[0], v[1], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
                for i in 0..6 {
                    targets[2 + i] = legs.actuator_m[i];
                    target_rates[2 + i] = leg_rates[i];
                }
            }
            self.servo_step(&targets, &target_rates, dt);
            self.end_stops
                .update(&mut self.world.impulse_joints, &self.world.bodies, dt);
            let t1 = std::time::Instant::now();
            self.physics_step(dt);
            let t2 = std::time::Instant::now();
            self.time_s += dt;
            self.watch(&pose, &targets[2..], dt);
            let t3 = std::time::Instant::now();
            self.timing.servo_s += (t1 - t0).as_secs_f64();
            self.timing.physics_s += (t2 - t1).as_secs_f64();
            self.timing.monitor_s += (t3 - t2).as_secs_f64();
        }
        self.head_specific_force = self.mean_specific_force_since(v_start, steps as f64 * dt);
        self.head_velocity = self.head_velocity_now();
        Ok(self.measure())
    }

    /// The monitor's checks after one physics step.
    /// `leg_targets` are the actuator positions of the setpoint's inverse kinematics (computed
    /// once per tick by the caller).
    fn watch(&mut self, setpoint: &Pose8, leg_targets: &[f64], dt: f64) {
        let t = self.time_s;
        let m = self.measure();
        let mut checks: Vec<(BreachKind, String, f64, f64)> = Vec::new();
        // drive level: each leg's servo target against the inverse kinematics of the setpoint
        // (a runaway drive leaves it at full speed; normal rate limiting stays within a step)
        for i in 0..6 {
            let s = &self.servos[2 + i];
            let want = leg_targets[i].clamp(s.lower, s.upper);
            let err = s.target_m - want;
            if err.abs() > self.config.tracking_limit_m.min(2e-3)
                && (s.target_m - want).abs() > s.velocity_limit * dt * 1.5
            {
                checks.push((
                    BreachKind::TrackingError,
                    s.name.clone(),
                    err,
                    self.config.tracking_limit_m.min(2e-3),
                ));
            }
        }
        for k in 0..self.servos.len() {
            let s = &self.servos[k];
            let q = self.joint_position(s);
            let force = self.step_forces_n[k];
            let speed = m.rates_joint(k, &self.mechanism);
            let name = &s.name;
            let (stroke, speed_kind, force_kind) = if k < 2 {
                (
                    BreachKind::RailTravel,
                    BreachKind::RailSpeed,
                    BreachKind::RailForce,
                )
            } else {
                (
                    BreachKind::LegStroke,
                    BreachKind::LegSpeed,
                    BreachKind::LegForce,
                )
            };
            // at an end stop: within 0.5 mm of either end
            let end = if q > 0.5 * (s.lower + s.upper) {
                s.upper
            } else {
                s.lower
            };
            if (q - end).abs() < 5e-4 {
                checks.push((stroke, name.clone(), q, end));
            }
            if speed.abs() > s.velocity_limit * 1.05 {
                checks.push((speed_kind, name.clone(), speed, s.velocity_limit));
            }
            if force.abs() > s.effort_limit * 1.02 {
                checks.push((force_kind, name.clone(), force, s.effort_limit));
            }
            // a drive that delivers nothing while enabled is a stall: its cap is gone
            if s.commanded_force_n.is_nan() {
                checks.push((BreachKind::ActuatorFault, name.clone(), force, 0.0));
            }
        }
        for v in self.mechanism.violations(&m.pose) {
            let kind = match v.kind {
                ViolationKind::UniversalJoint => BreachKind::UniversalJoint,
                ViolationKind::SphericalJoint => BreachKind::SphericalJoint,
                ViolationKind::LegStroke => BreachKind::LegStroke,
                ViolationKind::RailTravel => BreachKind::RailTravel,
            };
            // one quantity per event: a leg's stroke in actuator coordinates, as the end-stop
            // check above reports it under the same name (not the leg's length)
            let fixed_m = match v.kind {
                ViolationKind::LegStroke => self
                    .mechanism
                    .legs
                    .iter()
                    .find(|l| v.element == format!("{}_actuator", l.name))
                    .map_or(0.0, |l| l.fixed_length_m),
                _ => 0.0,
            };
            checks.push((
                kind,
                v.element.clone(),
                v.value - fixed_m,
                v.limit - fixed_m,
            ));
        }
        if let Some(diff) = self.stale_command {
            checks.push((
                BreachKind::CommandStale,
                "setpoint_generator".into(),
                diff,
                0.0,
            ));
        }
        let meas = (&m.pose).dofs();
        let want = (setpoint).dofs();
        const NAMES: [&str; 8] = ["rail_x", "rail_y", "x", "y", "z", "roll", "pitch", "yaw"];
        for d in 0..8 {
            let limit = match d {
                0 | 1 => self.config.tracking_limit_rail_m,
                5..=7 => self.config.tracking_limit_rad,
                _ => self.config.tracking_limit_m,
            };
            let err = meas[d] - want[d];
            if err.abs() > limit {
                checks.push((BreachKind::TrackingError, NAMES[d].to_string(), err, limit));
            }
            if let (Some(box6), true) = (self.config.dof_limits, d >= 2) {
                if meas[d].abs() > box6[d - 2] {
                    checks.push((
                        BreachKind::DofLimit,
                        NAMES[d].to_string(),
                        meas[d],
                        box6[d - 2],
                    ));
                }
            }
        }
        self.monitor.begin_step();
        for (kind, el, value, limit) in checks {
            self.monitor.flag(t, kind, &el, value, limit);
        }
        for (pair, depth, point) in self.contacts() {
            self.monitor
                .flag_at(t, BreachKind::Collision, &pair, depth, 0.0, Some(point));
        }
        self.monitor.end_step(t);
    }

    /// Touching or intersecting collider pairs (jointed pairs never are): "linkA|linkB" in name
    /// order, penetration depth (m, ≥ 0) and the world point of the deepest contact.
    fn contacts(&self) -> Vec<(String, f64, [f64; 3])> {
        let mut out: Vec<(String, f64, [f64; 3])> = Vec::new();
        for pair in self.world.narrow_phase.contact_pairs() {
            let PairContacts::Rigid(rigid) = &pair.contacts else {
                continue;
            };
            let (Some(c1), Some(c2)) = (
                self.world.colliders.get(pair.collider1),
                self.world.colliders.get(pair.collider2),
            ) else {
                continue;
            };
            let mut deepest: Option<(f64, [f64; 3])> = None;
            for manifold in &rigid.manifolds {
                for p in &manifold.points {
                    if p.dist <= 0.0 && deepest.is_none_or(|(d, _)| -(p.dist as f64) > d) {
                        let w = c1.position().transform_point(p.local_p1);
                        deepest = Some((-(p.dist as f64), [w.x as f64, w.y as f64, w.z as f64]));
                    }
                }
            }
            if let Some((depth, point)) = deepest {
                let mut names = [
                    self.collider_links[c1.user_data as usize].clone(),
                    self.collider_links[c2.user_data as usize].clone(),
                ];
                names.sort();
                let key = format!("{}|{}", names[0], names[1]);
                match out.iter_mut().find(|(k, _, _)| *k == key) {
                    Some(e) if e.1 < depth => *e = (key, depth, point),
                    Some(_) => {}
                    None => out.push((key, depth, point)),
                }
            }
        }
        out
    }

    /// The head point's world velocity now, m/s.
    pub fn head_velocity_mps(&self) -> Vector3<f64> {
        self.head_velocity_now()
    }

    /// The specific force at the head in the head frame, m/s², over the last `duration_s`
    /// seconds, in which the head's velocity went from `v_start` (world, m/s) to its velocity
    /// now: the mean acceleration over that span.
    pub fn mean_specific_force_since(
        &self,
        v_start: Vector3<f64>,
        duration_s: f64,
    ) -> Vector3<f64> {
        let a_world = (self.head_velocity_now() - v_start) / duration_s;
        let r = nrot(self.world.bodies[self.platform].rotation());
        r.inverse() * (a_world + Vector3::new(0.0, 0.0, G_MPS2))
    }

    fn head_velocity_now(&self) -> Vector3<f64> {
        let body = &self.world.bodies[self.platform];
        let head_world = body
            .position()
            .transform_point(v(&self.mechanism.head_in_platform_m));
        nv(body.velocity_at_point(head_world))
    }

    fn joint_position(&self, s: &Servo) -> f64 {
        let j = self
            .world
            .impulse_joints
            .get(s.joint)
            .expect("servo joint exists");
        let b1 = &self.world.bodies[j.body1()];
        let b2 = &self.world.bodies[j.body2()];
        let f1 = b1.position() * j.data.local_frame1;
        let f2 = b2.position() * j.data.local_frame2;
        let d = nv(f2.translation - f1.translation);
        let axis = nv(f1.rotation * Vec3::X);
        d.dot(&axis)
    }

    /// One physics step of every servo: rate-limited position target with integral correction,
    /// velocity feed-forward clamped to the joint's speed limit, force capped at its effort.
    fn servo_step(&mut self, targets: &[f64; 8], rates: &[f64; 8], dt: f64) {
        for k in 0..self.servos.len() {
            let q = self.joint_position(&self.servos[k]);
            let runaway = k >= 2 && self.fault_active(Fault::LegRunaway(k - 1));
            let stalled = k >= 2 && self.fault_active(Fault::LegStall(k - 1));
            let braked = k < 2 && self.fault_active(Fault::RailBrake(k));
            let s = &mut self.servos[k];
            if braked {
                // the brake clamps the carriage where it is, far beyond the drive's force
                let joint = s.joint;
                let clamp_force = 20.0 * s.effort_limit;
                s.target_m = q;
                if let Some(j) = self.world.impulse_joints.get_mut(joint, false) {
                    j.data.set_motor(JointAxis::LinX, q as f32, 0.0, 1e9, 1e8);
                    j.data
                        .set_motor_max_force(JointAxis::LinX, clamp_force as f32);
                }
                continue;
            }
            let wanted = if runaway { s.upper } else { targets[k] };
            let step = (wanted - s.target_m).clamp(-s.velocity_limit * dt, s.velocity_limit * dt);
            s.target_m = (s.target_m + step).clamp(s.lower, s.upper);
            s.integral_m =
                (s.integral_m + s.gains.integral_per_s * (s.target_m - q) * dt).clamp(-1e-3, 1e-3);
            let vel = if runaway {
                s.velocity_limit
            } else {
                rates[k].clamp(-s.velocity_limit, s.velocity_limit)
            };
            let (joint, pos, g) = (s.joint, s.target_m + s.integral_m, s.gains);
            let eff = if stalled { 0.0 } else { s.effort_limit };
            s.commanded_force_n = if stalled { f64::NAN } else { 0.0 };
            if let Some(j) = self.world.impulse_joints.get_mut(joint, false) {
                j.data.set_motor(
                    JointAxis::LinX,
                    pos as f32,
                    vel as f32,
                    g.stiffness as f32,
                    g.damping as f32,
                );
                j.data.set_motor_max_force(JointAxis::LinX, eff as f32);
            }
        }
    }

    /// The 8-DOF pose now: the platform relative to the hexapod base, the rails from their
    /// carriages.
    fn pose_now(&self) -> Pose8 {
        let bodies = &self.world.bodies;
        let base = &bodies[self.base];
        let plat = &bodies[self.platform];
        let rail_x = nv(bodies[self.rail_x].translation()).x - self.rail_x_origin.x;
        let rail_y = nv(base.translation()).y - self.base_origin.y;
        let rb = nrot(base.rotation());
        let rel_t = rb.inverse() * (nv(plat.translation()) - nv(base.translation()))
            - self.mechanism.platform_neutral_m;
        let rel_r = rb.inverse() * nrot(plat.rotation());
        let (roll, pitch, yaw) = rel_r.euler_angles();
        Pose8 {
            rail_x,
            rail_y,
            hexapod: Pose6 {
                x: rel_t.x,
                y: rel_t.y,
                z: rel_t.z,
                roll,
                pitch,
                yaw,
            },
        }
    }

    /// The DOF rates of the bodies' velocities as Rapier leaves them after a step (those of its
    /// last stabilisation sweep, not the velocities that moved the bodies; see
    /// [`Twin::measured_rates`]).
    fn solver_rates(&self, hex: &Pose6) -> [f64; 8] {
        let bodies = &self.world.bodies;
        let base = &bodies[self.base];
        let plat = &bodies[self.platform];
        let rb = nrot(base.rotation());
        // linvel() is the centre of mass's velocity: take the velocity of the frame origins
        let v_plat = nv(plat.velocity_at_point(plat.translation()));
        let v_base = nv(base.velocity_at_point(base.translation()));
        let v_rel = rb.inverse() * (v_plat - v_base);
        let w_rel = rb.inverse() * (nv(plat.angvel()) - nv(base.angvel()));
        let euler_rates = hex.euler_rates_of_omega(&w_rel);
        [
            nv(bodies[self.rail_x].linvel()).x,
            nv(base.linvel()).y,
            v_rel.x,
            v_rel.y,
            v_rel.z,
            euler_rates[0],
            euler_rates[1],
            euler_rates[2],
        ]
    }

    /// The DOF rates at the end of a physics step that took the DOFs from `q0` to `q1` while
    /// Rapier's velocities went from `r0` to `r1`: the step's mean velocity (the positions'
    /// change over the step) plus half the velocity change over it, exact for a constant
    /// acceleration over the step. Rapier's own velocities are not the ones that moved the
    /// bodies: each substep integrates the positions with the velocities of its biased solve
    /// and then its stabilisation sweeps take the joints' position-correction velocities out
    /// again, so under a steady load (the platform's weight on the soft joints) they read an
    /// offset (+3.3 mm/s of heave at rest) that no position change follows. Their change over
    /// a step is the impulses' exactly, offset or not.
    fn measured_rates(
        q0: &[f64; 8],
        q1: &[f64; 8],
        r0: &[f64; 8],
        r1: &[f64; 8],
        dt: f64,
    ) -> [f64; 8] {
        std::array::from_fn(|d| {
            let mut dq = q1[d] - q0[d];
            if d >= 5 {
                // Euler angles across ±π
                dq = (dq + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                    - std::f64::consts::PI;
            }
            dq / dt + 0.5 * (r1[d] - r0[d])
        })
    }

    /// The measured state now.
    pub fn measure(&self) -> TwinMeasurement {
        let bodies = &self.world.bodies;
        let plat = &bodies[self.platform];
        let rp = nrot(plat.rotation());
        let pose = self.pose_now();
        let rates = self.rates;
        let mut leg_lengths = [0.0; 6];
        for i in 0..6 {
            leg_lengths[i] =
                self.mechanism.legs[i].fixed_length_m + self.joint_position(&self.servos[2 + i]);
        }
        // loop gap: distance between the rod tip and the platform point of every leg
        let mut gap: f64 = 0.0;
        for (lp, [_, upper]) in self.mechanism.loops.iter().zip(&self.legs) {
            let tip = bodies[*upper]
                .position()
                .transform_point(v(&lp.parent_xyz_m));
            let pp = plat.position().transform_point(v(&lp.child_xyz_m));
            gap = gap.max(nv(tip - pp).norm());
        }
        TwinMeasurement {
            pose,
            rates,
            head_specific_force_mps2: self.head_specific_force,
            head_angular_velocity_radps: rp.inverse() * nv(plat.angvel()),
            leg_lengths_m: leg_lengths,
            loop_gap_m: gap,
        }
    }
}

/// The 8 DOFs in cuetwin's order: rails, then x, y, z, roll, pitch, yaw.
impl TwinMeasurement {
    /// Speed of servo `k`'s joint: rails from their rates, legs from the platform twist.
    fn rates_joint(&self, k: usize, m: &Mechanism) -> f64 {
        if k < 2 {
            return self.rates[k];
        }
        let h = self.pose.hexapod;
        let w = h.omega_of_euler_rates([self.rates[5], self.rates[6], self.rates[7]]);
        let tw = mechanism::Twist {
            linear: [self.rates[2], self.rates[3], self.rates[4]],
            angular: w,
        };
        m.leg_velocities(&h, &tw)[k - 2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mechanism_from(text: Option<String>) -> Mechanism {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/urdf/ultimate8.urdf");
        match text {
            Some(t) => Mechanism::from_str(&t, &path).unwrap(),
            None => Mechanism::load(path).unwrap(),
        }
    }

    /// Every DOF at once, the rails at their force limits: the forces from the bodies' momentum
    /// changes against the drives' impulses summed over the substeps, on one and the same
    /// motion (wherever no stop or contact would have the twin sum the impulses itself).
    #[test]
    fn momentum_derived_forces_equal_the_drives_summed_substep_impulses() {
        let mut t = Twin::new(&mechanism_from(None), TwinConfig::default()).unwrap();
        t.always_by_impulses = true;
        t.run_command(&Pose8::default(), &[0.0; 8], 0.5).unwrap();
        let dt = t.config.physics_dt_s;
        let mut worst = [0.0f64; 8];
        let mut largest = [0.0f64; 8];
        for n in 0..1500 {
            let s = n as f64 * dt;
            let ramp = (s / 0.5).min(1.0);
            let w = |f: f64| 2.0 * std::f64::consts::PI * f;
            let amp = [0.3, 0.3, 0.02, 0.02, 0.05, 0.03, 0.03, 0.03];
            let freq = [0.7, 0.9, 1.3, 1.1, 2.0, 0.9, 1.2, 0.7];
            let p: [f64; 8] = std::array::from_fn(|d| ramp * amp[d] * (w(freq[d]) * s).sin());
            let v: [f64; 8] =
                std::array::from_fn(|d| ramp * amp[d] * w(freq[d]) * (w(freq[d]) * s).cos());
            t.run_trajectory(&p, &v, &[0.0; 8], dt).unwrap();
            assert!(
                !t.contact_near && !t.end_stops.any_armed(),
                "step {n}: contact {} stops {:?}",
                t.contact_near,
                t.end_stops.armed_list()
            );
            for k in 0..8 {
                let f = t.step_forces_n[k];
                worst[k] = worst[k].max((t.momentum_forces_n[k] - f).abs());
                largest[k] = largest[k].max(f.abs());
            }
        }
        eprintln!("momenta − impulses: worst {worst:.2?} N of {largest:.0?} N");
        for k in 0..8 {
            assert!(worst[k] < 10.0, "actuator {k}: {} N apart", worst[k]);
            assert!(
                largest[k] > 6e3,
                "actuator {k} was loaded ({} N)",
                largest[k]
            );
        }
    }

    /// The X carriage driven into a stop moved inside its travel: pressed against it, the drive
    /// pushes at its force limit while the bodies' momenta hardly change, so the step runs
    /// substep by substep and reports the drive's own impulses.
    #[test]
    fn a_drive_pressing_against_a_collider_reports_its_own_force() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/urdf/ultimate8.urdf");
        let text = std::fs::read_to_string(path).unwrap();
        let start = text.find("<joint name=\"x_stop_front_fixed\"").unwrap();
        let at = start + text[start..].find("<origin xyz=\"").unwrap() + "<origin xyz=\"".len();
        let end = at + text[at..].find(' ').unwrap();
        let mut moved = text.clone();
        moved.replace_range(at..end, "3.5");
        let mut t = Twin::new(&mechanism_from(Some(moved)), TwinConfig::default()).unwrap();
        t.run_command(&Pose8::default(), &[0.0; 8], 0.2).unwrap();
        assert_eq!(t.substepped_steps(), 0, "nothing near a collider at rest");
        let mut pose = Pose8::default();
        for k in 1..=250 {
            pose.rail_x = 0.01 * k as f64;
            t.run_command(&pose, &[0.0; 8], 0.01).unwrap();
        }
        t.run_command(&pose, &[0.0; 8], 0.5).unwrap();
        let f = t.actuator_forces_n()[0];
        let effort = t.mechanism.rail_x.effort_n;
        eprintln!(
            "pressed: reported {f:.0} N, momenta {:.0} N, {} steps substepped",
            t.momentum_forces_n[0],
            t.substepped_steps()
        );
        assert!(t.substepped_steps() > 50);
        assert!((f - effort).abs() < 0.01 * effort, "rail force {f} N");
        // what the momenta alone would have said: the stop's push on the carriage in it
        assert!((t.momentum_forces_n[0] - f).abs() > 0.2 * effort);
    }
}
