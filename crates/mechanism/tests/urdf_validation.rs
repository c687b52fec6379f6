//! URDF validation: starting from the bundled model, one element at a time is removed or
//! mangled; each edit is refused with an error that names the file, the element and a fix,
//! and the bundled file itself still loads.

use std::path::{Path, PathBuf};

use mechanism::{Mechanism, MechanismError, JOINT_TYPES};

fn bundled_text() -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    std::fs::read_to_string(p).unwrap()
}

/// The span of the element that starts with `start` (e.g. `<joint name="cabin_mount"`),
/// through its closing `</tag>` (or `/>` when it has no children).
fn span(t: &str, start: &str) -> (usize, usize) {
    let a = t
        .find(start)
        .unwrap_or_else(|| panic!("no `{start}` in the URDF"));
    let tag: String = start[1..]
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
        .collect();
    let open_end = a + t[a..].find('>').unwrap();
    if t[..open_end].ends_with('/') {
        return (a, open_end + 1);
    }
    let close = format!("</{tag}>");
    let b = open_end + t[open_end..].find(&close).unwrap() + close.len();
    (a, b)
}

/// Removes the element starting with `start`.
fn remove(t: &str, start: &str) -> String {
    let (a, b) = span(t, start);
    format!("{}{}", &t[..a], &t[b..])
}

/// Replaces the first `old` inside the element starting with `start`.
fn edit(t: &str, start: &str, old: &str, new: &str) -> String {
    let (a, b) = span(t, start);
    let inner = &t[a..b];
    assert!(inner.contains(old), "no `{old}` in `{start}`");
    format!("{}{}{}", &t[..a], inner.replacen(old, new, 1), &t[b..])
}

fn load(text: &str) -> Result<Mechanism, MechanismError> {
    Mechanism::from_str(text, Path::new("bad.urdf"))
}

#[test]
fn the_bundled_urdf_still_loads() {
    let m = load(&bundled_text()).unwrap();
    assert_eq!(m.legs.len(), 6);
    let names: Vec<&str> = m.loops.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(
        names,
        (1..=6)
            .map(|i| format!("leg{i}_spherical"))
            .collect::<Vec<_>>()
    );
}

type Edit = fn(&str) -> String;

#[test]
fn every_removed_or_mangled_element_is_named_in_the_error() {
    let cases: Vec<(&str, Edit, &[&str])> = vec![
        // elements the twin and the renderer look up by name
        (
            "cabin_mount removed",
            |t| remove(t, "<joint name=\"cabin_mount\""),
            &["cabin_mount", "missing"],
        ),
        (
            "seat_mount removed",
            |t| remove(t, "<joint name=\"seat_mount\""),
            &["seat_mount", "missing"],
        ),
        (
            "head_mount removed",
            |t| remove(t, "<joint name=\"head_mount\""),
            &["head_mount", "missing"],
        ),
        (
            "hexapod_mount removed",
            |t| remove(t, "<joint name=\"hexapod_mount\""),
            &["hexapod_mount", "missing"],
        ),
        (
            "platform_float removed",
            |t| remove(t, "<joint name=\"platform_float\""),
            &["platform_float"],
        ),
        (
            "rail_y renamed",
            |t| {
                edit(
                    t,
                    "<joint name=\"rail_y\"",
                    "name=\"rail_y\"",
                    "name=\"rail_yy\"",
                )
            },
            &["rail_y", "missing"],
        ),
        (
            "cabin link and joint removed",
            |t| {
                remove(
                    &remove(t, "<joint name=\"cabin_mount\""),
                    "<link name=\"cabin\"",
                )
            },
            &["cabin_mount"],
        ),
        (
            "leg4_lower without inertial",
            |t| {
                remove(t, "<link name=\"leg4_lower\"").replacen(
                    "<joint name=\"leg4_ujoint_y\"",
                    "<link name=\"leg4_lower\"/>\n  <joint name=\"leg4_ujoint_y\"",
                    1,
                )
            },
            &["leg4_lower", "<inertial>"],
        ),
        (
            "leg2 U-joint about y",
            |t| {
                edit(
                    t,
                    "<joint name=\"leg2_ujoint_x\"",
                    "<axis xyz=\"1 0 0\"/>",
                    "<axis xyz=\"0 1 0\"/>",
                )
            },
            &["leg2_ujoint_x", "<axis>"],
        ),
        (
            "rail_x along y",
            |t| {
                edit(
                    t,
                    "<joint name=\"rail_x\"",
                    "<axis xyz=\"1 0 0\"/>",
                    "<axis xyz=\"0 1 0\"/>",
                )
            },
            &["rail_x", "<axis>"],
        ),
        (
            "head_mount rotated",
            |t| {
                edit(
                    t,
                    "<joint name=\"head_mount\"",
                    "rpy=\"0 0 0\"",
                    "rpy=\"0 0.1 0\"",
                )
            },
            &["head_mount", "rpy"],
        ),
        (
            "cabin_mount from the base",
            |t| {
                edit(
                    t,
                    "<joint name=\"cabin_mount\"",
                    "<parent link=\"platform\"/>",
                    "<parent link=\"hexapod_base\"/>",
                )
            },
            &["cabin_mount", "hexapod_base"],
        ),
        (
            "root not named world",
            |t| t.replace("\"world\"", "\"ground\""),
            &["world"],
        ),
        // numbers that do not parse, are not finite, or are not physical
        (
            "limit upper abc",
            |t| {
                edit(
                    t,
                    "<joint name=\"leg3_actuator\"",
                    "upper=\"0.36\"",
                    "upper=\"abc\"",
                )
            },
            &[
                "<joint name=\"leg3_actuator\">",
                "<limit> upper=\"abc\" is not a number",
            ],
        ),
        (
            "limit velocity negative",
            |t| {
                edit(
                    t,
                    "<joint name=\"rail_y\"",
                    "velocity=\"3\"",
                    "velocity=\"-3\"",
                )
            },
            &["<joint name=\"rail_y\">", "velocity=\"-3\""],
        ),
        (
            "limit velocity missing",
            |t| edit(t, "<joint name=\"rail_x\"", " velocity=\"2\"", ""),
            &["<joint name=\"rail_x\">", "velocity"],
        ),
        (
            "limit lower above upper",
            |t| {
                edit(
                    t,
                    "<joint name=\"leg1_actuator\"",
                    "lower=\"0\"",
                    "lower=\"0.5\"",
                )
            },
            &["leg1_actuator", "lower=\"0.5\" is above upper"],
        ),
        (
            "limit effort 1e300",
            |t| {
                edit(
                    t,
                    "<joint name=\"leg5_actuator\"",
                    "effort=\"15000\"",
                    "effort=\"1e300\"",
                )
            },
            &["leg5_actuator", "effort"],
        ),
        (
            "limit removed",
            |t| remove(t, "<limit lower=\"0\" upper=\"0.36\""),
            &["leg1_actuator", "<limit>"],
        ),
        (
            "mass negative",
            |t| {
                edit(
                    t,
                    "<link name=\"platform\"",
                    "<mass value=\"1500\"/>",
                    "<mass value=\"-1\"/>",
                )
            },
            &[
                "<link name=\"platform\">",
                "<mass> value=\"-1\"",
                "mass must be > 0",
            ],
        ),
        (
            "mass abc",
            |t| {
                edit(
                    t,
                    "<link name=\"leg6_upper\"",
                    "<mass value=\"16\"/>",
                    "<mass value=\"abc\"/>",
                )
            },
            &[
                "<link name=\"leg6_upper\">",
                "value=\"abc\" is not a number",
            ],
        ),
        (
            "mass removed",
            |t| {
                edit(
                    t,
                    "<link name=\"hexapod_base\"",
                    "<mass value=\"800\"/>",
                    "",
                )
            },
            &["hexapod_base", "<mass>"],
        ),
        (
            "inertia ixx negative",
            |t| {
                edit(
                    t,
                    "<link name=\"rail_y_carriage\"",
                    "ixx=\"966.666667\"",
                    "ixx=\"-1\"",
                )
            },
            &["rail_y_carriage", "ixx"],
        ),
        (
            "inertia not a triangle",
            |t| edit(t, "<link name=\"platform\"", "izz=\"820\"", "izz=\"5000\""),
            &["<link name=\"platform\">", "principal moments"],
        ),
        (
            "inertia not positive definite",
            |t| edit(t, "<link name=\"platform\"", "ixy=\"0\"", "ixy=\"700\""),
            &["<link name=\"platform\">", "principal moments"],
        ),
        (
            "inertia nan",
            |t| {
                edit(
                    t,
                    "<link name=\"leg2_cross\"",
                    "iyy=\"0.001\"",
                    "iyy=\"nan\"",
                )
            },
            &["leg2_cross", "iyy=\"nan\"", "not finite"],
        ),
        (
            "origin xyz nan",
            |t| {
                edit(
                    t,
                    "<joint name=\"rail_x\"",
                    "xyz=\"0 0 0.29999999999999999\"",
                    "xyz=\"0 0 NaN\"",
                )
            },
            &["<joint name=\"rail_x\">", "<origin> xyz"],
        ),
        (
            "origin xyz two values",
            |t| {
                edit(
                    t,
                    "<joint name=\"seat_mount\"",
                    "xyz=\"-0.10000000000000001 0.34999999999999998 0.33000000000000002\"",
                    "xyz=\"-0.1 0.35\"",
                )
            },
            &["seat_mount", "has 2 values"],
        ),
        (
            "origin xyz 1e300",
            |t| {
                edit(
                    t,
                    "<joint name=\"wall_front_fixed\"",
                    "xyz=\"7.0499999999999998 0 2.5\"",
                    "xyz=\"1e300 0 2.5\"",
                )
            },
            &["wall_front_fixed", "xyz"],
        ),
        (
            "origin rpy inf",
            |t| {
                edit(
                    t,
                    "<joint name=\"leg3_ujoint_x\"",
                    "rpy=\"0.61051046657830155",
                    "rpy=\"inf",
                )
            },
            &["leg3_ujoint_x", "rpy"],
        ),
        (
            "axis zero",
            |t| {
                edit(
                    t,
                    "<joint name=\"rail_y\"",
                    "<axis xyz=\"0 1 0\"/>",
                    "<axis xyz=\"0 0 0\"/>",
                )
            },
            &["rail_y", "<axis>", "zero"],
        ),
        (
            "axis not unit",
            |t| {
                edit(
                    t,
                    "<joint name=\"leg4_ujoint_y\"",
                    "<axis xyz=\"0 1 0\"/>",
                    "<axis xyz=\"0 2 0\"/>",
                )
            },
            &["leg4_ujoint_y", "<axis>", "length 2"],
        ),
        (
            "box size zero",
            |t| {
                edit(
                    t,
                    "<link name=\"cabin\"",
                    "<box size=\"2 1.6000000000000001 1.3\"/>",
                    "<box size=\"2 0 1.3\"/>",
                )
            },
            &["<link name=\"cabin\">", "<box>", "> 0"],
        ),
        (
            "box size 1e300",
            |t| {
                edit(
                    t,
                    "<link name=\"floor\"",
                    "<box size=\"14 14 0.10000000000000001\"/>",
                    "<box size=\"1e300 14 0.1\"/>",
                )
            },
            &["<link name=\"floor\">", "size"],
        ),
        (
            "cylinder radius negative",
            |t| {
                edit(
                    t,
                    "<link name=\"leg1_lower\"",
                    "radius=\"0.07\"",
                    "radius=\"-0.07\"",
                )
            },
            &["leg1_lower", "<cylinder> radius"],
        ),
        (
            "sphere radius abc",
            |t| {
                edit(
                    t,
                    "<link name=\"leg1_cross\"",
                    "<sphere radius=\"0.06\"/>",
                    "<sphere radius=\"x\"/>",
                )
            },
            &["leg1_cross", "<sphere> radius=\"x\" is not a number"],
        ),
        (
            "unknown shape",
            |t| {
                edit(
                    t,
                    "<link name=\"seat\"",
                    "<box size=\"0.5 0.5 0.5\"/>",
                    "<cone size=\"1\"/>",
                )
            },
            &["<link name=\"seat\">", "<cone>"],
        ),
        (
            "color out of range",
            |t| {
                t.replacen(
                    "<color rgba=\"0.55 0.57 0.6 1\"/>",
                    "<color rgba=\"2 0.57 0.6 1\"/>",
                    1,
                )
            },
            &["<material name=\"steel\">", "rgba"],
        ),
        // joint types, ends and the tree
        (
            "unknown joint type",
            |t| {
                edit(
                    t,
                    "<joint name=\"leg2_ujoint_y\"",
                    "type=\"revolute\"",
                    "type=\"slider\"",
                )
            },
            &[
                "<joint name=\"leg2_ujoint_y\">",
                "type=\"slider\"",
                "revolute, continuous, prismatic, fixed, floating, planar",
            ],
        ),
        (
            "wrong joint type",
            |t| {
                edit(
                    t,
                    "<joint name=\"cabin_mount\"",
                    "type=\"fixed\"",
                    "type=\"floating\"",
                )
            },
            &["cabin_mount", "Floating"],
        ),
        (
            "unknown parent link",
            |t| {
                edit(
                    t,
                    "<joint name=\"x_stop_front_fixed\"",
                    "<parent link=\"world\"/>",
                    "<parent link=\"wrld\"/>",
                )
            },
            &["x_stop_front_fixed", "unknown link `wrld`"],
        ),
        (
            "child missing",
            |t| {
                edit(
                    t,
                    "<joint name=\"wall_left_fixed\"",
                    "<child link=\"wall_left\"/>",
                    "",
                )
            },
            &["wall_left_fixed", "<child"],
        ),
        (
            "link declared twice",
            |t| {
                t.replacen(
                    "<link name=\"world\">",
                    "<link name=\"floor\"></link>\n  <link name=\"world\">",
                    1,
                )
            },
            &["<link name=\"floor\">", "twice"],
        ),
        (
            "joint declared twice",
            |t| {
                edit(
                    t,
                    "<joint name=\"wall_back_fixed\"",
                    "name=\"wall_back_fixed\"",
                    "name=\"wall_front_fixed\"",
                )
            },
            &["wall_front_fixed", "twice"],
        ),
        (
            "a link with two parents",
            |t| {
                edit(
                    t,
                    "<joint name=\"wall_back_fixed\"",
                    "<child link=\"wall_back\"/>",
                    "<child link=\"wall_front\"/>",
                )
            },
            &["wall_back_fixed", "wall_front", "second time"],
        ),
        (
            "a second root",
            |t| remove(t, "<joint name=\"floor_fixed\""),
            &["root links", "floor"],
        ),
        (
            "a cycle",
            |t| {
                edit(
                    t,
                    "<joint name=\"y_stop_left_fixed\"",
                    "<parent link=\"rail_x_carriage\"/>",
                    "<parent link=\"y_stop_right\"/>",
                )
                .replacen(
                    "<parent link=\"rail_x_carriage\"/><child link=\"y_stop_right\"/>",
                    "<parent link=\"y_stop_left\"/><child link=\"y_stop_right\"/>",
                    1,
                )
            },
            &["cycle"],
        ),
        (
            "joined to itself",
            |t| {
                edit(
                    t,
                    "<joint name=\"wall_right_fixed\"",
                    "<parent link=\"world\"/>",
                    "<parent link=\"wall_right\"/>",
                )
            },
            &["wall_right_fixed", "itself"],
        ),
        // loop closures
        (
            "loop cone abc",
            |t| {
                edit(
                    t,
                    "<cuetwin:loop_joint name=\"leg5_spherical\"",
                    "cone_limit=\"0.610865238\"",
                    "cone_limit=\"abc\"",
                )
            },
            &["leg5_spherical", "cone_limit=\"abc\""],
        ),
        (
            "loop cone 10 rad",
            |t| {
                edit(
                    t,
                    "<cuetwin:loop_joint name=\"leg5_spherical\"",
                    "cone_limit=\"0.610865238\"",
                    "cone_limit=\"10\"",
                )
            },
            &["leg5_spherical", "cone_limit=\"10\""],
        ),
        (
            "loop not spherical",
            |t| {
                edit(
                    t,
                    "<cuetwin:loop_joint name=\"leg1_spherical\"",
                    "type=\"spherical\"",
                    "type=\"revolute\"",
                )
            },
            &["leg1_spherical", "type=\"revolute\""],
        ),
        (
            "loop xyz nan",
            |t| {
                edit(
                    t,
                    "<cuetwin:loop_joint name=\"leg3_spherical\"",
                    "xyz=\"0 0 1.04\"",
                    "xyz=\"0 0 nan\"",
                )
            },
            &["leg3_spherical", "<parent> xyz=\"0 0 nan\""],
        ),
        (
            "loop removed",
            |t| remove(t, "<cuetwin:loop_joint name=\"leg6_spherical\""),
            &["leg6", "loop"],
        ),
        (
            "an extra loop",
            |t| {
                t.replacen("</robot>", "  <cuetwin:loop_joint name=\"leg7_spherical\" type=\"spherical\" cone_limit=\"0.6\"><parent link=\"leg1_upper\" xyz=\"0 0 1\"/><child link=\"platform\" xyz=\"0 0 0\"/></cuetwin:loop_joint>\n</robot>", 1)
            },
            &["leg7_spherical", "closes no leg"],
        ),
        (
            "a leg missing",
            |t| t.replace("leg6_ujoint_x", "legX_ujoint_x"),
            &["leg6"],
        ),
    ];
    let text = bundled_text();
    let mut failures = Vec::new();
    for (what, edit, expected) in &cases {
        let mangled = edit(&text);
        assert_ne!(mangled, text, "{what}: the edit must change the file");
        match load(&mangled) {
            Ok(_) => failures.push(format!("{what}: accepted")),
            Err(e) => {
                let msg = e.to_string();
                let missing: Vec<&&str> = expected.iter().filter(|x| !msg.contains(**x)).collect();
                if !(msg.starts_with("bad.urdf: ") && msg.contains("fix:") && missing.is_empty()) {
                    failures.push(format!("{what}: lacks {missing:?}: {msg}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn errors_carry_the_line_of_the_element() {
    let text = bundled_text();
    let line = 1 + text[..text.find("<joint name=\"leg3_actuator\"").unwrap()]
        .matches('\n')
        .count();
    let e = load(&edit(
        &text,
        "<joint name=\"leg3_actuator\"",
        "upper=\"0.36\"",
        "upper=\"abc\"",
    ))
    .unwrap_err();
    match e {
        MechanismError::Model {
            element, problem, ..
        } => {
            assert_eq!(
                element,
                format!("<joint name=\"leg3_actuator\"> (line {line})")
            );
            assert_eq!(problem, "<limit> upper=\"abc\" is not a number");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn accepted_joint_types_are_the_urdf_specifications() {
    assert_eq!(
        JOINT_TYPES,
        [
            "revolute",
            "continuous",
            "prismatic",
            "fixed",
            "floating",
            "planar"
        ]
    );
}

#[test]
fn bundled_mechanism_is_the_repository_urdf_and_valid() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let on_disk = std::fs::read_to_string(root.join(mechanism::BUNDLED_URDF_PATH)).unwrap();
    assert_eq!(on_disk, mechanism::BUNDLED_URDF);
    let m = mechanism::Mechanism::bundled();
    let loaded = mechanism::Mechanism::load(root.join(mechanism::BUNDLED_URDF_PATH)).unwrap();
    assert_eq!(m.legs, loaded.legs);
    assert_eq!(m.legs.len(), 6);
}
