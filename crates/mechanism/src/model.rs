//! Reading and validating the mechanism from the URDF.

use std::path::{Path, PathBuf};

use nalgebra::{Rotation3, Vector3};

use crate::MechanismError;

/// Local name of the loop-closure element (any namespace prefix, conventionally `cuetwin:`).
const LOOP_TAG: &str = "loop_joint";
const LEGS: usize = 6;

/// Limits of a rail (prismatic joint): travel in m, speed in m/s, force in N.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RailLimits {
    pub lower_m: f64,
    pub upper_m: f64,
    pub velocity_mps: f64,
    pub effort_n: f64,
}

/// A loop closure declared with `<cuetwin:loop_joint>`.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopJoint {
    pub name: String,
    pub kind: String,
    pub parent_link: String,
    pub parent_xyz_m: Vector3<f64>,
    pub child_link: String,
    pub child_xyz_m: Vector3<f64>,
    pub cone_limit_rad: f64,
}

/// One leg, as read from the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct Leg {
    pub name: String,
    /// Base universal-joint centre in the hexapod-base frame, m.
    pub base_point_m: Vector3<f64>,
    /// Platform spherical-joint centre in the platform frame, m.
    pub platform_point_m: Vector3<f64>,
    /// Orientation of the U-joint frame in the base frame (its z is the neutral leg axis).
    pub ujoint_frame: Rotation3<f64>,
    /// Limits of the U-joint's two revolutes (about its x, then y), rad.
    pub ujoint_limits_rad: [(f64, f64); 2],
    /// Leg length between joint centres at actuator position 0, m.
    pub fixed_length_m: f64,
    /// Actuator stroke (lower, upper), m.
    pub stroke_m: (f64, f64),
    pub velocity_limit_mps: f64,
    pub force_limit_n: f64,
    pub spherical_cone_limit_rad: f64,
}

impl Leg {
    pub fn length_range_m(&self) -> (f64, f64) {
        (
            self.fixed_length_m + self.stroke_m.0,
            self.fixed_length_m + self.stroke_m.1,
        )
    }
}

/// The mechanism: the URDF (as urdf-rs reads it, for the physics builder) and what the
/// kinematics need from it.
#[derive(Debug, Clone)]
pub struct Mechanism {
    pub path: PathBuf,
    pub robot: urdf_rs::Robot,
    pub legs: Vec<Leg>,
    pub loops: Vec<LoopJoint>,
    pub rail_x: RailLimits,
    pub rail_y: RailLimits,
    /// Platform frame origin at the neutral pose, in the hexapod-base frame, m.
    pub platform_neutral_m: Vector3<f64>,
    /// The driver's head point in the platform frame, m (from the `head` link's fixed joint).
    pub head_in_platform_m: Vector3<f64>,
}

fn v3(v: &urdf_rs::Vec3) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

fn parse_xyz(s: &str) -> Option<Vector3<f64>> {
    let v: Vec<f64> = s
        .split_whitespace()
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    (v.len() == 3 && v.iter().all(|x| x.is_finite())).then(|| Vector3::new(v[0], v[1], v[2]))
}

impl Mechanism {
    /// Loads and validates a URDF file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, MechanismError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| MechanismError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_str(&text, path)
    }

    /// Parses URDF text; `path` names the file in errors.
    pub fn from_str(text: &str, path: &Path) -> Result<Self, MechanismError> {
        let err = |element: String, problem: String, fix: &str| MechanismError::Model {
            path: path.to_path_buf(),
            element,
            problem,
            fix: fix.to_string(),
        };
        let doc = roxmltree::Document::parse(text).map_err(|e| MechanismError::Urdf {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let robot = urdf_rs::read_from_string(text).map_err(|e| MechanismError::Urdf {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let root = doc.root_element();
        let element_of = |tag: &str, name: &str| {
            root.children().find(|n| {
                n.is_element() && n.tag_name().name() == tag && n.attribute("name") == Some(name)
            })
        };
        let line = |n: roxmltree::Node| doc.text_pos_at(n.range().start).row;
        let link_exists = |name: &str| robot.links.iter().any(|l| l.name == name);

        // Inertia of every link that declares one: positive mass, positive-definite and
        // physically consistent (triangle inequality) principal moments.
        for l in root
            .children()
            .filter(|n| n.is_element() && n.tag_name().name() == "link")
        {
            let name = l.attribute("name").unwrap_or("?");
            let Some(inertial) = l.children().find(|n| n.tag_name().name() == "inertial") else {
                continue;
            };
            let link = robot
                .links
                .iter()
                .find(|x| x.name == name)
                .expect("urdf-rs read the same links");
            let m = link.inertial.mass.value;
            let i = &link.inertial.inertia;
            let ok = m > 0.0
                && i.ixx > 0.0
                && i.iyy > 0.0
                && i.izz > 0.0
                && i.ixx + i.iyy >= i.izz
                && i.iyy + i.izz >= i.ixx
                && i.ixx + i.izz >= i.iyy;
            if !ok {
                return Err(err(
                    format!("link `{name}` <inertial> (line {})", line(inertial)),
                    format!("mass {m} kg, principal moments ({}, {}, {}) kg·m² are not physical", i.ixx, i.iyy, i.izz),
                    "give a positive mass and moments that are positive and satisfy the triangle inequality",
                ));
            }
        }

        let joint = |name: &str| robot.joints.iter().find(|j| j.name == name);
        let need_joint =
            |name: &str, kind: urdf_rs::JointType| -> Result<&urdf_rs::Joint, MechanismError> {
                let j = joint(name).ok_or_else(|| {
                    err(
                    format!("joint `{name}`"),
                    "is missing".into(),
                    "declare it as in assets/urdf/ultimate8.urdf (see the mechanism crate docs)",
                )
                })?;
                if j.joint_type != kind {
                    return Err(err(
                        format!("joint `{name}`"),
                        format!("has type {:?}, expected {kind:?}", j.joint_type),
                        "change its type attribute",
                    ));
                }
                Ok(j)
            };
        // urdf-rs fills a missing <limit> with zeros: look at the XML itself.
        let need_limit = |name: &str| -> Result<(), MechanismError> {
            let node = element_of("joint", name).expect("joint exists");
            if node.children().any(|n| n.tag_name().name() == "limit") {
                Ok(())
            } else {
                Err(err(
                    format!("joint `{name}` (line {})", line(node)),
                    "is actuated but has no <limit>".into(),
                    "add <limit lower=… upper=… velocity=… effort=…/> in SI units",
                ))
            }
        };
        let rail = |name: &str| -> Result<RailLimits, MechanismError> {
            let j = need_joint(name, urdf_rs::JointType::Prismatic)?;
            need_limit(name)?;
            let l = &j.limit;
            if !(l.lower < l.upper && l.velocity > 0.0 && l.effort > 0.0) {
                return Err(err(
                    format!("joint `{name}` <limit>"),
                    format!("{l:?}"),
                    "travel lower < upper, positive velocity and effort",
                ));
            }
            Ok(RailLimits {
                lower_m: l.lower,
                upper_m: l.upper,
                velocity_mps: l.velocity,
                effort_n: l.effort,
            })
        };
        let rail_x = rail("rail_x")?;
        let rail_y = rail("rail_y")?;

        let float = need_joint("platform_float", urdf_rs::JointType::Floating)?;
        if float.parent.link != "hexapod_base" || float.child.link != "platform" {
            return Err(err(
                "joint `platform_float`".into(),
                format!("connects `{}` to `{}`", float.parent.link, float.child.link),
                "the floating joint must go from hexapod_base to platform",
            ));
        }
        let platform_neutral_m = v3(&float.origin.xyz);
        let head_in_platform_m = robot
            .joints
            .iter()
            .find(|j| j.child.link == "head" && j.parent.link == "platform")
            .map(|j| v3(&j.origin.xyz))
            .ok_or_else(|| {
                err(
                    "link `head`".into(),
                    "is missing or not fixed to `platform`".into(),
                    "add a `head` link on a fixed joint from platform at the driver's head point",
                )
            })?;

        // Loop closures.
        let mut loops = Vec::new();
        for n in root.children().filter(|n| {
            n.is_element() && n.tag_name().name() == LOOP_TAG && n.tag_name().namespace().is_some()
        }) {
            let name = n.attribute("name").unwrap_or("").to_string();
            let at = format!("<cuetwin:loop_joint name=\"{name}\"> (line {})", line(n));
            let end = |tag: &str| -> Result<(String, Vector3<f64>), MechanismError> {
                let e = n
                    .children()
                    .find(|c| c.tag_name().name() == tag)
                    .ok_or_else(|| {
                        err(
                            at.clone(),
                            format!("has no <{tag}>"),
                            "give <parent link=… xyz=…/> and <child link=… xyz=…/>",
                        )
                    })?;
                let link = e.attribute("link").unwrap_or("").to_string();
                if !link_exists(&link) {
                    return Err(err(
                        at.clone(),
                        format!("<{tag}> names unknown link `{link}`"),
                        "name a link declared in this file",
                    ));
                }
                let xyz = parse_xyz(e.attribute("xyz").unwrap_or("0 0 0")).ok_or_else(|| {
                    err(
                        at.clone(),
                        format!("<{tag}> xyz is not three numbers"),
                        "write xyz=\"x y z\" in metres",
                    )
                })?;
                Ok((link, xyz))
            };
            let (parent_link, parent_xyz_m) = end("parent")?;
            let (child_link, child_xyz_m) = end("child")?;
            let cone_limit_rad = match n.attribute("cone_limit") {
                Some(s) => s.parse::<f64>().ok().filter(|x| *x > 0.0 && x.is_finite()).ok_or_else(|| err(at.clone(), format!("cone_limit `{s}` is not a positive angle"), "give the joint's cone half-angle in radians"))?,
                None => return Err(err(at.clone(), "has no cone_limit".into(), "give the spherical joint's cone half-angle in radians, e.g. cone_limit=\"0.61\"")),
            };
            loops.push(LoopJoint {
                name,
                kind: n.attribute("type").unwrap_or("spherical").to_string(),
                parent_link,
                parent_xyz_m,
                child_link,
                child_xyz_m,
                cone_limit_rad,
            });
        }

        let mut legs = Vec::with_capacity(LEGS);
        for i in 1..=LEGS {
            let ux = need_joint(&format!("leg{i}_ujoint_x"), urdf_rs::JointType::Revolute)
                .map_err(|e| missing_leg(e, path, i))?;
            let uy = need_joint(&format!("leg{i}_ujoint_y"), urdf_rs::JointType::Revolute)?;
            let act_name = format!("leg{i}_actuator");
            let act = need_joint(&act_name, urdf_rs::JointType::Prismatic)?;
            need_limit(&act_name)?;
            need_limit(&format!("leg{i}_ujoint_x"))?;
            need_limit(&format!("leg{i}_ujoint_y"))?;
            if ux.parent.link != "hexapod_base" {
                return Err(err(
                    format!("joint `leg{i}_ujoint_x`"),
                    format!("hangs from `{}`", ux.parent.link),
                    "attach every leg's first U-joint revolute to hexapod_base",
                ));
            }
            if v3(&uy.origin.xyz).norm() > 1e-12
                || v3(&act.origin.xyz).norm() > 1e-12
                || v3(&act.axis.xyz) != Vector3::z()
            {
                return Err(err(format!("leg{i}"), "U-joint axes or actuator are offset from the leg axis".into(), "put leg{i}_ujoint_y and leg{i}_actuator at the U-joint centre, the actuator along z"));
            }
            let lp = loops.iter().find(|l| l.name == format!("leg{i}_spherical")).ok_or_else(|| {
                err(format!("leg{i}"), "has no loop closure".into(), &format!("declare <cuetwin:loop_joint name=\"leg{i}_spherical\"> from leg{i}_upper to platform"))
            })?;
            if lp.parent_link != format!("leg{i}_upper") || lp.child_link != "platform" {
                return Err(err(
                    format!("<cuetwin:loop_joint name=\"leg{i}_spherical\">"),
                    format!("closes `{}` to `{}`", lp.parent_link, lp.child_link),
                    &format!("close leg{i}_upper to platform"),
                ));
            }
            let r = &ux.origin.rpy;
            let ujoint_frame = Rotation3::from_euler_angles(r[0], r[1], r[2]);
            let a = &act.limit;
            if !(a.lower < a.upper && a.velocity > 0.0 && a.effort > 0.0) {
                return Err(err(
                    format!("joint `{act_name}` <limit>"),
                    format!("{a:?}"),
                    "stroke lower < upper, positive velocity and effort",
                ));
            }
            legs.push(Leg {
                name: format!("leg{i}"),
                base_point_m: v3(&ux.origin.xyz),
                platform_point_m: lp.child_xyz_m,
                ujoint_frame,
                ujoint_limits_rad: [
                    (ux.limit.lower, ux.limit.upper),
                    (uy.limit.lower, uy.limit.upper),
                ],
                fixed_length_m: lp.parent_xyz_m.norm(),
                stroke_m: (a.lower, a.upper),
                velocity_limit_mps: a.velocity,
                force_limit_n: a.effort,
                spherical_cone_limit_rad: lp.cone_limit_rad,
            });
        }
        let mech = Self {
            path: path.to_path_buf(),
            robot,
            legs,
            loops,
            rail_x,
            rail_y,
            platform_neutral_m,
            head_in_platform_m,
        };
        // The neutral pose must be reachable and the U-joint frames must point along the legs.
        for leg in &mech.legs {
            let d = mech.platform_neutral_m + leg.platform_point_m - leg.base_point_m;
            let (lo, hi) = leg.length_range_m();
            if d.norm() < lo || d.norm() > hi {
                return Err(err(
                    format!("{} at the neutral pose", leg.name),
                    format!(
                        "length {:.4} m outside its {lo:.4}–{hi:.4} m stroke",
                        d.norm()
                    ),
                    "adjust platform_float's height or the actuator limits",
                ));
            }
            let axis = leg.ujoint_frame * Vector3::z();
            if (axis - d.normalize()).norm() > 1e-6 {
                return Err(err(format!("joint `{}_ujoint_x`", leg.name), "rpy does not point z along the neutral leg".into(), "orient the U-joint frame with z from the base point to the platform point at neutral"));
            }
        }
        Ok(mech)
    }
}

fn missing_leg(e: MechanismError, path: &Path, i: usize) -> MechanismError {
    match e {
        MechanismError::Model { .. } => MechanismError::Model {
            path: path.to_path_buf(),
            element: format!("leg{i}"),
            problem: format!("is missing (no joint `leg{i}_ujoint_x`); a hexapod needs six legs"),
            fix: format!("declare leg{i}'s chain as the mechanism crate docs describe"),
        },
        other => other,
    }
}
