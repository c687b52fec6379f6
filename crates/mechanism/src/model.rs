//! Reading and validating the mechanism from the URDF.

use std::path::{Path, PathBuf};

use nalgebra::{Rotation3, Vector3};

use crate::MechanismError;

/// Local name of the loop-closure element (any namespace prefix, conventionally `cuetwin:`).
pub(crate) const LOOP_TAG: &str = "loop_joint";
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

/// The bundled ULTIMATE 8-DOF mechanism's URDF, compiled in.
pub const BUNDLED_URDF: &str = include_str!("../../../assets/urdf/ultimate8.urdf");
/// The name the bundled URDF carries in errors and recordings.
pub const BUNDLED_URDF_PATH: &str = "assets/urdf/ultimate8.urdf";

impl Mechanism {
    /// Deepest element nesting a URDF may have: the URDF's own elements nest five deep
    /// (`<robot><link><visual><geometry><box/>`), vendor extensions a few more; deeper is
    /// refused before the URDF reader, which recurses once per level, runs.
    pub const MAX_XML_DEPTH: usize = crate::validate::MAX_XML_DEPTH;
    /// Longest link, joint or other element name, characters (the bundled names are under 20;
    /// names become recording topics, CSV columns and report text).
    pub const MAX_NAME_CHARS: usize = crate::validate::MAX_NAME_CHARS;

    /// The bundled mechanism (parsed once; a test proves it valid).
    pub fn bundled() -> &'static Mechanism {
        static M: std::sync::OnceLock<Mechanism> = std::sync::OnceLock::new();
        M.get_or_init(|| {
            Self::from_str(BUNDLED_URDF, Path::new(BUNDLED_URDF_PATH))
                .expect("the bundled URDF is valid (tested by bundled_urdf_parses)")
        })
    }

    /// This mechanism with every leg's stroke `stroke_m` shorter at both ends and its U-joint
    /// limits and spherical cone `joint_rad` narrower: a workspace that keeps a margin from
    /// the real one (what a planner or a safety filter aims inside).
    pub fn with_margins(&self, stroke_m: f64, joint_rad: f64) -> Mechanism {
        let mut m = self.clone();
        for leg in &mut m.legs {
            leg.stroke_m = (leg.stroke_m.0 + stroke_m, leg.stroke_m.1 - stroke_m);
            for (lo, hi) in &mut leg.ujoint_limits_rad {
                *lo += joint_rad;
                *hi -= joint_rad;
            }
            leg.spherical_cone_limit_rad -= joint_rad;
        }
        m
    }

    /// Loads and validates a URDF file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, MechanismError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| MechanismError::Io {
            path: path.to_path_buf(),
            error,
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
        let checker = crate::validate::Checker { path, doc: &doc };
        // the nesting first: urdf-rs recurses once per level
        checker.check_depth()?;
        // every element, name, number, joint type and the tree, with errors that name the element
        checker.check()?;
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

        // What the twin, the renderer and the recorder look up by name.
        let mut needs_inertial = vec![
            "rail_x_carriage".to_string(),
            "rail_y_carriage".into(),
            "hexapod_base".into(),
            "platform".into(),
        ];
        for i in 1..=LEGS {
            for part in ["cross", "lower", "upper"] {
                needs_inertial.push(format!("leg{i}_{part}"));
            }
        }
        for name in &needs_inertial {
            let Some(node) = element_of("link", name) else {
                return Err(err(
                    format!("link `{name}`"),
                    "is missing: the twin simulates it as a rigid body".into(),
                    "declare it as in assets/urdf/ultimate8.urdf (see the mechanism crate docs)",
                ));
            };
            if !node.children().any(|n| n.tag_name().name() == "inertial") {
                return Err(err(
                    format!("link `{name}` (line {})", line(node)),
                    "has no <inertial>: the twin simulates it as a rigid body".into(),
                    "add <inertial> with its <mass> and <inertia> in SI units",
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
        // A joint between named links; `axis` when the twin assumes it; `zero_rpy` when the twin
        // places the child by the joint's translation only.
        let need_chain = |name: &str,
                          kind: urdf_rs::JointType,
                          parent: &str,
                          child: &str,
                          axis: Option<[f64; 3]>,
                          zero_rpy: bool,
                          why: &str|
         -> Result<&urdf_rs::Joint, MechanismError> {
            let kind_name = format!("{kind:?}").to_lowercase();
            let j = need_joint(name, kind).map_err(|e| match e {
                MechanismError::Model {
                    path,
                    element,
                    problem,
                    ..
                } if problem == "is missing" => MechanismError::Model {
                    path,
                    element,
                    problem: format!("is missing ({why})"),
                    fix: format!(
                        "declare <joint name=\"{name}\" type=\"{kind_name}\"> from `{parent}` to `{child}` as in assets/urdf/ultimate8.urdf (see the mechanism crate docs)"
                    ),
                },
                other => other,
            })?;
            if j.parent.link != parent || j.child.link != child {
                return Err(err(
                    format!("joint `{name}`"),
                    format!("connects `{}` to `{}` ({why})", j.parent.link, j.child.link),
                    &format!("make it go from `{parent}` to `{child}`"),
                ));
            }
            if let Some(a) = axis {
                if v3(&j.axis.xyz) != Vector3::from(a) {
                    return Err(err(
                        format!("joint `{name}` <axis>"),
                        format!(
                            "is ({}, {}, {}), the twin assumes ({}, {}, {})",
                            j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2], a[0], a[1], a[2]
                        ),
                        &format!("write <axis xyz=\"{} {} {}\"/> and orient the frame with the origin's rpy", a[0], a[1], a[2]),
                    ));
                }
            }
            if zero_rpy && v3(&j.origin.rpy) != Vector3::zeros() {
                return Err(err(
                    format!("joint `{name}` <origin>"),
                    format!(
                        "rpy is ({}, {}, {}); the twin places `{child}` by the translation only",
                        j.origin.rpy[0], j.origin.rpy[1], j.origin.rpy[2]
                    ),
                    "write rpy=\"0 0 0\" (rotate the child's geometry inside its link instead)",
                ));
            }
            Ok(j)
        };
        {
            use urdf_rs::JointType::{Fixed, Floating, Prismatic};
            need_chain(
                "rail_x",
                Prismatic,
                "world",
                "rail_x_carriage",
                Some([1.0, 0.0, 0.0]),
                true,
                "the X rail",
            )?;
            need_chain(
                "rail_y",
                Prismatic,
                "rail_x_carriage",
                "rail_y_carriage",
                Some([0.0, 1.0, 0.0]),
                true,
                "the Y rail",
            )?;
            need_chain(
                "hexapod_mount",
                Fixed,
                "rail_y_carriage",
                "hexapod_base",
                None,
                true,
                "the twin mounts the hexapod on the Y carriage by it",
            )?;
            need_chain(
                "platform_float",
                Floating,
                "hexapod_base",
                "platform",
                None,
                true,
                "the platform's neutral pose",
            )?;
            need_chain(
                "cabin_mount",
                Fixed,
                "platform",
                "cabin",
                None,
                true,
                "the twin places the cabin's collision geometry by it",
            )?;
            need_chain(
                "seat_mount",
                Fixed,
                "platform",
                "seat",
                None,
                true,
                "the twin places the seat's collision geometry by it",
            )?;
            need_chain(
                "head_mount",
                Fixed,
                "platform",
                "head",
                None,
                true,
                "the driver's head point, where the twin measures the cues",
            )?;
            for i in 1..=LEGS {
                use urdf_rs::JointType::Revolute;
                if joint(&format!("leg{i}_ujoint_x")).is_none() {
                    break; // reported below as a missing leg
                }
                let why = format!("leg{i}'s chain");
                need_chain(
                    &format!("leg{i}_ujoint_x"),
                    Revolute,
                    "hexapod_base",
                    &format!("leg{i}_cross"),
                    Some([1.0, 0.0, 0.0]),
                    false,
                    &why,
                )?;
                need_chain(
                    &format!("leg{i}_ujoint_y"),
                    Revolute,
                    &format!("leg{i}_cross"),
                    &format!("leg{i}_lower"),
                    Some([0.0, 1.0, 0.0]),
                    true,
                    &why,
                )?;
                need_chain(
                    &format!("leg{i}_actuator"),
                    Prismatic,
                    &format!("leg{i}_lower"),
                    &format!("leg{i}_upper"),
                    Some([0.0, 0.0, 1.0]),
                    true,
                    &why,
                )?;
            }
        }
        // only now the tree (a missing joint above shows as a second root otherwise)
        crate::validate::Checker { path, doc: &doc }.check_tree()?;
        {
            let root_link = robot
                .links
                .iter()
                .find(|l| !robot.joints.iter().any(|j| j.child.link == l.name))
                .map(|l| l.name.as_str())
                .unwrap_or("");
            if root_link != "world" {
                return Err(err(
                    format!("link `{root_link}`"),
                    "is the root link but is not named `world`".into(),
                    "name the root link `world`: the twin anchors the rails and the hall's fixed links (walls, floor, stops) to it by that name",
                ));
            }
        }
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
            .find(|j| {
                j.name == "head_mount" && j.child.link == "head" && j.parent.link == "platform"
            })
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
            if loops.iter().any(|l: &LoopJoint| l.name == name) {
                return Err(err(
                    at,
                    "is declared twice".into(),
                    "give every loop joint a unique name",
                ));
            }
            let kind = n.attribute("type").unwrap_or("spherical");
            if kind != "spherical" {
                return Err(err(
                    at,
                    format!("type=\"{kind}\" is not supported"),
                    "loop closures are spherical joints: type=\"spherical\"",
                ));
            }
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
                let text = e.attribute("xyz").unwrap_or("0 0 0");
                let xyz = parse_xyz(text)
                    .filter(|v| v.amax() <= crate::MAX_EXTENT_M)
                    .ok_or_else(|| {
                        err(
                            at.clone(),
                            format!(
                                "<{tag}> xyz=\"{text}\" is not three finite numbers within ±{} m",
                                crate::MAX_EXTENT_M
                            ),
                            "write xyz=\"x y z\" in metres",
                        )
                    })?;
                Ok((link, xyz))
            };
            let (parent_link, parent_xyz_m) = end("parent")?;
            let (child_link, child_xyz_m) = end("child")?;
            let cone_limit_rad = match n.attribute("cone_limit") {
                Some(s) => s.parse::<f64>().ok().filter(|x| *x > 0.0 && *x <= std::f64::consts::PI).ok_or_else(|| err(at.clone(), format!("cone_limit=\"{s}\" is not an angle in 0 < x <= π rad"), "give the joint's cone half-angle in radians"))?,
                None => return Err(err(at.clone(), "has no cone_limit".into(), "give the spherical joint's cone half-angle in radians, e.g. cone_limit=\"0.61\"")),
            };
            loops.push(LoopJoint {
                name,
                kind: kind.to_string(),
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
        // one loop closure per leg, in leg order (the twin pairs loops[i] with leg i + 1)
        if let Some(extra) = loops
            .iter()
            .find(|l| !(1..=LEGS).any(|i| l.name == format!("leg{i}_spherical")))
        {
            return Err(err(
                format!("<cuetwin:loop_joint name=\"{}\">", extra.name),
                "closes no leg: the mechanism has one loop per leg, leg1_spherical … leg6_spherical".into(),
                "remove it or name it after its leg",
            ));
        }
        loops.sort_by_key(|l| {
            (1..=LEGS)
                .position(|i| l.name == format!("leg{i}_spherical"))
                .unwrap_or(LEGS)
        });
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
