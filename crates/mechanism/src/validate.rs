//! The URDF's XML checked element by element before urdf-rs reads it: every number parses, is
//! finite and physically sensible, every joint has a known type and joins declared links, and
//! the joints form one tree. Errors name the element (`<joint name="leg3_actuator"> (line 170)`)
//! and the attribute (`<limit> upper="abc" is not a number`).

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Matrix3, SymmetricEigen};
use roxmltree::{Document, Node};

use crate::{
    MechanismError, MAX_ANGLE_RAD, MAX_EFFORT, MAX_EXTENT_M, MAX_INERTIA_KGM2, MAX_JOINT_SPEED,
    MAX_MASS_KG,
};

/// The joint types of the URDF specification (urdf-rs also reads a non-standard `spherical`,
/// which no other URDF tool accepts).
pub const JOINT_TYPES: [&str; 6] = [
    "revolute",
    "continuous",
    "prismatic",
    "fixed",
    "floating",
    "planar",
];

/// Tolerance on an axis' unit length.
const UNIT_TOLERANCE: f64 = 1e-6;

/// Deepest element nesting read ([`crate::Mechanism::MAX_XML_DEPTH`]).
pub(crate) const MAX_XML_DEPTH: usize = 32;
/// Longest name read ([`crate::Mechanism::MAX_NAME_CHARS`]).
pub(crate) const MAX_NAME_CHARS: usize = 128;

/// A name as an error shows it: control characters escaped, an absurdly long one cut short
/// (a message must not carry a terminal escape or a megabyte of name).
pub(crate) fn shown_name(name: &str) -> String {
    let escaped: String = name.chars().flat_map(char::escape_debug).collect();
    let escaped = if name.chars().any(char::is_control) {
        escaped
    } else {
        name.to_string()
    };
    if escaped.chars().count() > MAX_NAME_CHARS {
        let head: String = escaped.chars().take(40).collect();
        format!("{head}…")
    } else {
        escaped
    }
}

/// A number as a person reads it: `1e300`, not three hundred digits.
fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

pub(crate) struct Checker<'a, 'input> {
    pub path: &'a Path,
    pub doc: &'a Document<'input>,
}

fn child<'a, 'i>(n: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

fn children<'a, 'i>(n: Node<'a, 'i>, tag: &'a str) -> impl Iterator<Item = Node<'a, 'i>> + 'a {
    n.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == tag)
}

impl<'a, 'input> Checker<'a, 'input> {
    /// `<joint name="x"> (line N)` for a top-level element.
    pub fn at(&self, n: Node) -> String {
        let line = self.doc.text_pos_at(n.range().start).row;
        let tag = shown_name(n.tag_name().name());
        match n.attribute("name") {
            Some(name) => format!("<{tag} name=\"{}\"> (line {line})", shown_name(name)),
            None => format!("<{tag}> (line {line})"),
        }
    }

    /// Elements nest at most [`MAX_XML_DEPTH`] deep (the URDF's own nest five: robot, link,
    /// visual, geometry, box). Checked on the parsed tree without recursion, before urdf-rs,
    /// whose reader recurses once per level and overflows the stack on a deep file.
    pub fn check_depth(&self) -> Result<(), MechanismError> {
        // in document order a parent comes before its children: each element's depth is its
        // parent's plus one (node ids index the document's nodes)
        let mut depth_of = vec![0usize; self.doc.descendants().count() + 1];
        let mut deepest = 0usize;
        let mut first_too_deep: Option<Node> = None;
        for n in self.doc.descendants().filter(|n| n.is_element()) {
            let parent = n.parent().map_or(0, |p| depth_of[p.id().get_usize()]);
            let depth = parent + 1;
            depth_of[n.id().get_usize()] = depth;
            deepest = deepest.max(depth);
            if depth > MAX_XML_DEPTH && first_too_deep.is_none() {
                first_too_deep = Some(n);
            }
        }
        match first_too_deep {
            None => Ok(()),
            Some(n) => Err(self.err(
                self.at(n),
                format!(
                    "is level {} of elements that nest {deepest} levels deep, more than the {MAX_XML_DEPTH} read",
                    MAX_XML_DEPTH + 1
                ),
                format!(
                    "a URDF nests 5 deep (<robot><link><visual><geometry><box/>): remove the extra levels, at most {MAX_XML_DEPTH}"
                ),
            )),
        }
    }

    /// A name (`what`, e.g. `name` or `<parent> link`) of element `top`: printable and at
    /// most [`MAX_NAME_CHARS`] long. Names become recording topics, CSV columns, file and
    /// report text; a control character or a megabyte of name has no place there.
    fn check_name(&self, top: Node, what: &str, name: &str) -> Result<(), MechanismError> {
        let len = name.chars().count();
        if len > MAX_NAME_CHARS {
            return Err(self.err(
                self.at(top),
                format!(
                    "{what} \"{}\" is {len} characters long, more than {MAX_NAME_CHARS}",
                    shown_name(name)
                ),
                format!(
                    "use a short name (letters, digits, `_`), at most {MAX_NAME_CHARS} characters"
                ),
            ));
        }
        if let Some((i, c)) = name.chars().enumerate().find(|(_, c)| c.is_control()) {
            return Err(self.err(
                self.at(top),
                format!(
                    "{what} \"{}\" has the control character U+{:04X} at character {}",
                    shown_name(name),
                    u32::from(c),
                    i + 1
                ),
                "names are printable text: use letters, digits and `_`",
            ));
        }
        Ok(())
    }

    pub fn err(&self, element: String, problem: String, fix: impl Into<String>) -> MechanismError {
        MechanismError::Model {
            path: self.path.to_path_buf(),
            element,
            problem,
            fix: fix.into(),
        }
    }

    /// Attribute `attr` of `n` as numbers (exactly `count` of them), each finite and within
    /// `lo..=hi`; `what` prefixes the problem (e.g. `<limit>`).
    #[allow(clippy::too_many_arguments)]
    fn numbers(
        &self,
        top: Node,
        what: &str,
        n: Node,
        attr: &str,
        count: usize,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<Option<Vec<f64>>, MechanismError> {
        let Some(text) = n.attribute(attr) else {
            return Ok(None);
        };
        let shown = format!("{what} {attr}=\"{text}\"");
        let values: Option<Vec<f64>> = text.split_whitespace().map(|x| x.parse().ok()).collect();
        let Some(values) = values else {
            let fix = if count == 1 {
                format!("write one plain decimal number in {unit}")
            } else {
                format!("write {count} plain decimal numbers separated by spaces, in {unit}")
            };
            let noun = if count == 1 { "a number" } else { "numbers" };
            return Err(self.err(self.at(top), format!("{shown} is not {noun}"), fix));
        };
        if values.len() != count {
            return Err(self.err(
                self.at(top),
                format!("{shown} has {} values, expected {count}", values.len()),
                format!("write {count} numbers in {unit}"),
            ));
        }
        for &x in &values {
            if !(x.is_finite() && x >= lo && x <= hi) {
                let problem = if x.is_finite() {
                    format!("{shown}: {} is outside {lo} … {hi} {unit}", fmt_num(x))
                } else {
                    format!("{shown}: {x} is not finite")
                };
                return Err(self.err(
                    self.at(top),
                    problem,
                    format!("use finite values in {lo} … {hi} {unit}"),
                ));
            }
        }
        Ok(Some(values))
    }

    fn number(
        &self,
        top: Node,
        what: &str,
        n: Node,
        attr: &str,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<Option<f64>, MechanismError> {
        Ok(self
            .numbers(top, what, n, attr, 1, lo, hi, unit)?
            .map(|v| v[0]))
    }

    fn required(
        &self,
        top: Node,
        what: &str,
        value: Option<f64>,
        attr: &str,
        fix: &str,
    ) -> Result<f64, MechanismError> {
        value.ok_or_else(|| self.err(self.at(top), format!("{what} has no {attr}"), fix))
    }

    /// `<origin xyz rpy>` (optional).
    fn origin(&self, top: Node, parent: Node, prefix: &str) -> Result<(), MechanismError> {
        if let Some(o) = child(parent, "origin") {
            let what = format!("{prefix}<origin>");
            self.numbers(top, &what, o, "xyz", 3, -MAX_EXTENT_M, MAX_EXTENT_M, "m")?;
            self.numbers(
                top,
                &what,
                o,
                "rpy",
                3,
                -MAX_ANGLE_RAD,
                MAX_ANGLE_RAD,
                "rad",
            )?;
        }
        Ok(())
    }

    fn color(&self, top: Node, material: Node, prefix: &str) -> Result<(), MechanismError> {
        if let Some(c) = child(material, "color") {
            let what = format!("{prefix}<material><color>");
            self.numbers(top, &what, c, "rgba", 4, 0.0, 1.0, "(0 … 1 each)")?;
        }
        Ok(())
    }

    fn geometry(&self, top: Node, shape_of: Node, tag: &str) -> Result<(), MechanismError> {
        let Some(g) = child(shape_of, "geometry") else {
            return Err(self.err(
                self.at(top),
                format!("<{tag}> has no <geometry>"),
                "give it a <geometry> with a <box>, <cylinder>, <sphere> or <mesh>",
            ));
        };
        let shapes: Vec<Node> = g.children().filter(|c| c.is_element()).collect();
        let [shape] = shapes.as_slice() else {
            return Err(self.err(
                self.at(top),
                format!("<{tag}><geometry> has {} shapes", shapes.len()),
                "give exactly one of <box>, <cylinder>, <sphere>, <mesh>",
            ));
        };
        let name = shape.tag_name().name();
        let what = format!("<{tag}><geometry><{name}>");
        let size = |attr: &str| -> Result<f64, MechanismError> {
            let v = self.number(top, &what, *shape, attr, 0.0, MAX_EXTENT_M, "m")?;
            let v = self.required(top, &what, v, attr, "give the size in metres")?;
            if v > 0.0 {
                Ok(v)
            } else {
                Err(self.err(
                    self.at(top),
                    format!("{what} {attr}=\"{v}\": sizes must be > 0"),
                    format!("give a positive size, at most {MAX_EXTENT_M} m"),
                ))
            }
        };
        match name {
            "box" => {
                let s = self.numbers(top, &what, *shape, "size", 3, 0.0, MAX_EXTENT_M, "m")?;
                let s = s.ok_or_else(|| {
                    self.err(
                        self.at(top),
                        format!("{what} has no size"),
                        "write size=\"x y z\" in metres",
                    )
                })?;
                if s.iter().any(|x| *x <= 0.0) {
                    return Err(self.err(
                        self.at(top),
                        format!(
                            "{what} size=\"{} {} {}\": sizes must be > 0",
                            s[0], s[1], s[2]
                        ),
                        "give three positive edge lengths in metres",
                    ));
                }
            }
            "cylinder" | "capsule" => {
                size("radius")?;
                size("length")?;
            }
            "sphere" => {
                size("radius")?;
            }
            "mesh" => {
                if shape
                    .attribute("filename")
                    .is_none_or(|f| f.trim().is_empty())
                {
                    return Err(self.err(
                        self.at(top),
                        format!("{what} has no filename"),
                        "name the mesh file, filename=\"package://…\"",
                    ));
                }
                if let Some(s) =
                    self.numbers(top, &what, *shape, "scale", 3, -1e6, 1e6, "(scale factors)")?
                {
                    if s.iter().any(|x| *x == 0.0) {
                        return Err(self.err(
                            self.at(top),
                            format!("{what} scale has a zero factor"),
                            "use non-zero scale factors",
                        ));
                    }
                }
            }
            other => {
                return Err(self.err(
                    self.at(top),
                    format!("<{tag}><geometry> has an unknown shape <{other}>"),
                    "use <box>, <cylinder>, <sphere> or <mesh>",
                ))
            }
        }
        Ok(())
    }

    fn link(&self, l: Node) -> Result<(), MechanismError> {
        if let Some(inertial) = child(l, "inertial") {
            self.origin(l, inertial, "<inertial>")?;
            let Some(mass) = child(inertial, "mass") else {
                return Err(self.err(
                    self.at(l),
                    "<inertial> has no <mass>".into(),
                    "add <mass value=\"…\"/> in kg",
                ));
            };
            let what = "<inertial><mass>";
            let m = self.number(l, what, mass, "value", f64::MIN, f64::MAX, "kg")?;
            let m = self.required(l, what, m, "value", "write <mass value=\"…\"/> in kg")?;
            if !(m > 0.0 && m <= MAX_MASS_KG) {
                return Err(self.err(
                    self.at(l),
                    format!("{what} value=\"{m}\": mass must be > 0 and at most {MAX_MASS_KG} kg"),
                    "give the link's mass in kg, > 0",
                ));
            }
            let Some(inertia) = child(inertial, "inertia") else {
                return Err(self.err(
                    self.at(l),
                    "<inertial> has no <inertia>".into(),
                    "add <inertia ixx=… ixy=… ixz=… iyy=… iyz=… izz=…/> in kg·m²",
                ));
            };
            let what = "<inertial><inertia>";
            let mut v = [0.0; 6];
            for (slot, attr) in v.iter_mut().zip(["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]) {
                let x = self.number(
                    l,
                    what,
                    inertia,
                    attr,
                    -MAX_INERTIA_KGM2,
                    MAX_INERTIA_KGM2,
                    "kg·m²",
                )?;
                *slot =
                    self.required(l, what, x, attr, "give all six inertia components in kg·m²")?;
            }
            let [ixx, ixy, ixz, iyy, iyz, izz] = v;
            let bad_diag = [("ixx", ixx), ("iyy", iyy), ("izz", izz)]
                .into_iter()
                .find(|(_, x)| *x <= 0.0);
            if let Some((attr, x)) = bad_diag {
                return Err(self.err(
                    self.at(l),
                    format!("{what} {attr}=\"{x}\": the diagonal moments must be > 0"),
                    "give positive moments of inertia in kg·m²",
                ));
            }
            // principal moments: positive and a triangle (no body has one moment larger than
            // the sum of the other two)
            let i = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
            let e = SymmetricEigen::new(i).eigenvalues;
            let tol = 1e-9 * (ixx + iyy + izz);
            let (a, b, c) = (e[0], e[1], e[2]);
            let physical = a > 0.0
                && b > 0.0
                && c > 0.0
                && a + b >= c - tol
                && b + c >= a - tol
                && a + c >= b - tol;
            if !physical {
                return Err(self.err(
                    self.at(l),
                    format!(
                        "{what} principal moments ({a:.6e}, {b:.6e}, {c:.6e}) kg·m² are not physical"
                    ),
                    "give a positive-definite inertia whose principal moments satisfy the triangle inequality",
                ));
            }
        }
        for tag in ["visual", "collision"] {
            for shape_of in children(l, tag) {
                self.origin(l, shape_of, &format!("<{tag}>"))?;
                self.geometry(l, shape_of, tag)?;
                if let Some(mat) = child(shape_of, "material") {
                    self.color(l, mat, &format!("<{tag}>"))?;
                }
            }
        }
        Ok(())
    }

    fn joint(&self, j: Node, links: &HashSet<&str>) -> Result<(), MechanismError> {
        let ty = j.attribute("type").unwrap_or("");
        if !JOINT_TYPES.contains(&ty) {
            return Err(self.err(
                self.at(j),
                format!("type=\"{ty}\" is not a URDF joint type"),
                format!("use one of {}", JOINT_TYPES.join(", ")),
            ));
        }
        for end in ["parent", "child"] {
            let link = child(j, end).and_then(|e| e.attribute("link"));
            if let Some(name) = link {
                self.check_name(j, &format!("<{end}> link"), name)?;
            }
            match link {
                None => {
                    return Err(self.err(
                        self.at(j),
                        format!("has no <{end} link=\"…\"/>"),
                        format!("name the {end} link"),
                    ))
                }
                Some(name) if !links.contains(name) => {
                    return Err(self.err(
                        self.at(j),
                        format!("<{end}> names unknown link `{name}`"),
                        "name a link declared in this file",
                    ))
                }
                Some(_) => {}
            }
        }
        self.origin(j, j, "")?;
        if let Some(axis) = child(j, "axis") {
            if let Some(a) =
                self.numbers(j, "<axis>", axis, "xyz", 3, -1e3, 1e3, "(unit vector)")?
            {
                let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                if norm == 0.0 {
                    return Err(self.err(
                        self.at(j),
                        "<axis> xyz=\"0 0 0\" is zero".into(),
                        "give the joint axis as a unit vector, e.g. xyz=\"0 0 1\"",
                    ));
                }
                if (norm - 1.0).abs() > UNIT_TOLERANCE {
                    return Err(self.err(
                        self.at(j),
                        format!(
                            "<axis> xyz=\"{} {} {}\" has length {norm}, not 1",
                            a[0], a[1], a[2]
                        ),
                        "normalise the axis (the kinematics scale the joint's motion by it)",
                    ));
                }
            }
        }
        let limit = child(j, "limit");
        if limit.is_none() && (ty == "revolute" || ty == "prismatic") {
            return Err(self.err(
                self.at(j),
                format!("is {ty} but has no <limit>"),
                "add <limit lower=… upper=… velocity=… effort=…/> in SI units",
            ));
        }
        if let Some(lim) = limit {
            let (range, unit_pos, unit_vel, unit_eff) = if ty == "prismatic" {
                (MAX_EXTENT_M, "m", "m/s", "N")
            } else {
                (MAX_ANGLE_RAD, "rad", "rad/s", "N·m")
            };
            let what = "<limit>";
            let lower = self.number(j, what, lim, "lower", -range, range, unit_pos)?;
            let upper = self.number(j, what, lim, "upper", -range, range, unit_pos)?;
            let vel = self.number(j, what, lim, "velocity", 0.0, MAX_JOINT_SPEED, unit_vel)?;
            let eff = self.number(j, what, lim, "effort", 0.0, MAX_EFFORT, unit_eff)?;
            if ty == "revolute" || ty == "prismatic" {
                self.required(
                    j,
                    what,
                    vel,
                    "velocity",
                    "give the joint's speed limit, velocity=\"…\"",
                )?;
                self.required(
                    j,
                    what,
                    eff,
                    "effort",
                    "give the joint's force or torque limit, effort=\"…\" (0 for a passive joint)",
                )?;
            }
            let (lo, hi) = (lower.unwrap_or(0.0), upper.unwrap_or(0.0));
            if lo > hi {
                return Err(self.err(
                    self.at(j),
                    format!("<limit> lower=\"{lo}\" is above upper=\"{hi}\""),
                    "give lower <= upper",
                ));
            }
        }
        if let Some(d) = child(j, "dynamics") {
            for attr in ["damping", "friction"] {
                self.number(j, "<dynamics>", d, attr, 0.0, MAX_EFFORT, "SI units")?;
            }
        }
        if let Some(m) = child(j, "mimic") {
            self.number(j, "<mimic>", m, "multiplier", -1e6, 1e6, "")?;
            self.number(j, "<mimic>", m, "offset", -1e6, 1e6, "SI units")?;
        }
        for tag in ["safety_controller", "calibration"] {
            if let Some(s) = child(j, tag) {
                for a in s.attributes() {
                    self.number(j, &format!("<{tag}>"), s, a.name(), -1e9, 1e9, "SI units")?;
                }
            }
        }
        Ok(())
    }

    /// Every element: names, numbers, joint types, joint ends.
    pub fn check(&self) -> Result<(), MechanismError> {
        let root = self.doc.root_element();
        if root.tag_name().name() != "robot" {
            return Err(self.err(
                self.at(root),
                "the root element is not <robot>".into(),
                "a URDF file is one <robot name=\"…\"> element",
            ));
        }
        // every declared name, whatever the element (the robot, links, joints, materials
        // inside visuals, loop joints, extensions)
        for n in root.descendants().filter(|n| n.is_element()) {
            if let Some(name) = n.attribute("name") {
                self.check_name(n, "name", name)?;
            }
        }
        for lp in children(root, crate::model::LOOP_TAG) {
            for end in ["parent", "child"] {
                if let Some(link) = child(lp, end).and_then(|e| e.attribute("link")) {
                    self.check_name(lp, &format!("<{end}> link"), link)?;
                }
            }
        }
        let mut links: HashSet<&str> = HashSet::new();
        for l in children(root, "link") {
            let name = l.attribute("name").unwrap_or("");
            if name.is_empty() {
                return Err(self.err(
                    self.at(l),
                    "has no name".into(),
                    "give every link a unique name",
                ));
            }
            if !links.insert(name) {
                return Err(self.err(
                    self.at(l),
                    "is declared twice".into(),
                    "give every link a unique name",
                ));
            }
            self.link(l)?;
        }
        for m in children(root, "material") {
            self.color(m, m, "")?;
        }
        let mut joints: HashSet<&str> = HashSet::new();
        let mut parent_of: HashMap<&str, &str> = HashMap::new();
        for j in children(root, "joint") {
            let name = j.attribute("name").unwrap_or("");
            if name.is_empty() {
                return Err(self.err(
                    self.at(j),
                    "has no name".into(),
                    "give every joint a unique name",
                ));
            }
            if !joints.insert(name) {
                return Err(self.err(
                    self.at(j),
                    "is declared twice".into(),
                    "give every joint a unique name",
                ));
            }
            self.joint(j, &links)?;
            let p = child(j, "parent")
                .and_then(|e| e.attribute("link"))
                .unwrap_or("");
            let c = child(j, "child")
                .and_then(|e| e.attribute("link"))
                .unwrap_or("");
            if p == c {
                return Err(self.err(
                    self.at(j),
                    format!("joins link `{p}` to itself"),
                    "a joint joins two different links",
                ));
            }
            if let Some(other) = parent_of.insert(c, p) {
                return Err(self.err(
                    self.at(j),
                    format!("makes `{c}` a child a second time (it already hangs from `{other}`)"),
                    "every link has at most one parent joint; close loops with <cuetwin:loop_joint>",
                ));
            }
        }
        Ok(())
    }

    /// The joints form one tree: every link has at most one parent joint (checked with the
    /// elements), a single root, and no cycles. Separate from [`Checker::check`] so that a
    /// missing joint the workspace needs by name is reported by that name first.
    pub fn check_tree(&self) -> Result<(), MechanismError> {
        let root = self.doc.root_element();
        let links: HashSet<&str> = children(root, "link")
            .filter_map(|l| l.attribute("name"))
            .collect();
        let parent_of: HashMap<&str, &str> = children(root, "joint")
            .filter_map(|j| {
                let p = child(j, "parent")?.attribute("link")?;
                let c = child(j, "child")?.attribute("link")?;
                Some((c, p))
            })
            .collect();
        let roots: Vec<&str> = children(root, "link")
            .filter_map(|l| l.attribute("name"))
            .filter(|n| !parent_of.contains_key(n))
            .collect();
        if roots.len() != 1 {
            return Err(self.err(
                format!("<robot name=\"{}\">", root.attribute("name").unwrap_or("")),
                format!("has {} root links ({})", roots.len(), roots.join(", ")),
                "join every link into one tree below a single root link, `world`",
            ));
        }
        for l in children(root, "link") {
            let mut name = l.attribute("name").unwrap_or("");
            let mut steps = 0;
            while let Some(p) = parent_of.get(name) {
                name = p;
                steps += 1;
                if steps > links.len() {
                    return Err(self.err(
                        self.at(l),
                        "lies on a cycle of joints".into(),
                        "the joints must form a tree; close loops with <cuetwin:loop_joint>",
                    ));
                }
            }
        }
        Ok(())
    }
}
