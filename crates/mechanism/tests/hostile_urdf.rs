//! URDFs built to break the reader rather than the model: elements nested far deeper than any
//! URDF (the reader recursed once per level and aborted on a stack overflow), and names with
//! control characters or of absurd length. Each is refused with an error naming the file, what
//! is wrong and the limit; the bundled file with the same edits kept within the limits loads.

use std::path::Path;

use mechanism::{Mechanism, MechanismError, BUNDLED_URDF};

fn load(text: &str) -> Result<Mechanism, MechanismError> {
    Mechanism::from_str(text, Path::new("hostile.urdf"))
}

/// The bundled URDF with `extra` added as the last element of `<robot>`.
fn with_extra(extra: &str) -> String {
    let end = BUNDLED_URDF.rfind("</robot>").expect("a closing </robot>");
    format!("{}{extra}\n{}", &BUNDLED_URDF[..end], &BUNDLED_URDF[end..])
}

/// `levels` nested `<level>` elements inside a `<gazebo>` extension (which urdf-rs skips).
fn nested(levels: usize) -> String {
    format!(
        "<gazebo>{}{}</gazebo>",
        "<level>".repeat(levels),
        "</level>".repeat(levels)
    )
}

#[test]
fn a_urdf_nested_100000_elements_deep_is_refused_naming_file_depth_and_limit() {
    let levels = 100_000;
    // <robot> is level 1, <gazebo> level 2, then the nested elements
    let deepest = 2 + levels;
    let e = load(&with_extra(&nested(levels)))
        .expect_err("refused")
        .to_string();
    assert!(e.starts_with("hostile.urdf: "), "{e}");
    assert!(e.contains(&format!("nest {deepest} levels deep")), "{e}");
    assert!(e.contains(&Mechanism::MAX_XML_DEPTH.to_string()), "{e}");
    assert!(e.contains("<level>"), "{e}");
    assert!(e.contains("fix: "), "{e}");
    assert!(e.len() < 400, "a short message, not the file: {e}");
}

#[test]
fn nesting_one_level_past_the_limit_is_refused_and_at_the_limit_loads() {
    // levels so that the deepest element sits exactly at the limit
    let at_limit = Mechanism::MAX_XML_DEPTH - 2;
    let m = load(&with_extra(&nested(at_limit))).expect("at the limit: loads");
    assert_eq!(m.legs.len(), 6);
    let e = load(&with_extra(&nested(at_limit + 1)))
        .expect_err("one past the limit")
        .to_string();
    assert!(
        e.contains(&format!(
            "level {} of elements that nest {} levels deep",
            Mechanism::MAX_XML_DEPTH + 1,
            Mechanism::MAX_XML_DEPTH + 1
        )),
        "{e}"
    );
}

#[test]
fn the_depth_limit_leaves_room_for_every_level_of_the_bundled_urdf() {
    let doc = roxmltree::Document::parse(BUNDLED_URDF).unwrap();
    let deepest = doc
        .descendants()
        .filter(|n| n.is_element())
        .map(|n| n.ancestors().filter(|a| a.is_element()).count())
        .max()
        .unwrap();
    assert!(
        deepest * 4 <= Mechanism::MAX_XML_DEPTH,
        "bundled depth {deepest}"
    );
}

#[test]
fn a_name_with_a_control_character_is_refused_with_the_character_escaped() {
    // a newline (a character reference: XML keeps it) and a C1 CSI, which starts a
    // terminal escape sequence, in a joint name, a visual's material and a joint's link reference
    let cases = [
        (
            BUNDLED_URDF.replace(
                "<joint name=\"cabin_mount\"",
                "<joint name=\"cabin&#10;mount\"",
            ),
            "cabin\\nmount",
            "U+000A",
        ),
        (
            // a visual's material, nested inside its link
            BUNDLED_URDF.replacen(
                "<material name=\"floor\"/>",
                "<material name=\"fl\u{9b}31moor\"/>",
                1,
            ),
            "fl\\u{9b}31moor",
            "U+009B",
        ),
        (
            BUNDLED_URDF.replacen(
                "<parent link=\"world\"/>",
                "<parent link=\"wor&#127;ld\"/>",
                1,
            ),
            "wor\\u{7f}ld",
            "U+007F",
        ),
    ];
    for (text, shown, code) in cases {
        let e = load(&text).expect_err("refused").to_string();
        assert!(e.starts_with("hostile.urdf: "), "{e}");
        assert!(e.contains(shown) && e.contains(code), "{e}");
        assert!(e.contains("control character"), "{e}");
        assert!(
            !e.chars().any(char::is_control),
            "the message itself is printable: {e:?}"
        );
    }
}

#[test]
fn an_absurdly_long_name_is_refused_without_echoing_it() {
    let long = "x".repeat(100_000);
    let text = BUNDLED_URDF.replace(
        "<joint name=\"cabin_mount\"",
        &format!("<joint name=\"{long}\""),
    );
    let e = load(&text).expect_err("refused").to_string();
    assert!(e.contains("100000 characters long"), "{e}");
    assert!(
        e.contains(&format!("more than {}", Mechanism::MAX_NAME_CHARS)),
        "{e}"
    );
    assert!(e.len() < 600, "{} bytes", e.len());
}

#[test]
fn a_name_at_the_length_limit_loads() {
    let name = "m".repeat(Mechanism::MAX_NAME_CHARS);
    let m = load(&with_extra(&format!(
        "<material name=\"{name}\"><color rgba=\"0 0 0 1\"/></material>"
    )))
    .expect("a name at the limit is accepted");
    assert_eq!(m.legs.len(), 6);
}
