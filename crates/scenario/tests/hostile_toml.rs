//! Scenario text built to break the TOML reader rather than the scenario: arrays and inline
//! tables nested far deeper than any scenario, keys of a hundred thousand segments, and names
//! with control characters or of absurd length. Each is refused with a short error naming the
//! file, the field and the limit; the same constructs within the limits still load.

use std::path::Path;

use scenario::{Scenario, ScenarioError, MAX_NAME_CHARS, MAX_TOML_NESTING};

const BASE: &str = include_str!("../../../scenarios/step_surge.toml");

fn load(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text, Path::new("deep.toml"))
}

/// The bundled step with `extra` appended as a `[cueing]` table (free-form: the scenario
/// reader keeps it as a table for the cueing config).
fn with_cueing(extra: &str) -> String {
    assert!(!BASE.contains("[cueing]"), "the base has no [cueing] yet");
    format!("{BASE}\n[cueing]\n{extra}\n")
}

/// `levels` nested arrays around a number.
fn arrays(levels: usize) -> String {
    format!("{}1{}", "[".repeat(levels), "]".repeat(levels))
}

#[test]
fn arrays_nested_100000_deep_are_refused_naming_file_field_depth_and_limit() {
    let levels = 100_000;
    let e = load(&with_cueing(&format!("a = {}", arrays(levels))))
        .expect_err("refused")
        .to_string();
    assert!(e.starts_with("deep.toml: field `cueing.a`: "), "{e}");
    assert!(e.contains(&format!("nest {levels} levels deep")), "{e}");
    assert!(
        e.contains(&format!("more than the {MAX_TOML_NESTING}")),
        "{e}"
    );
    assert!(e.contains("fix: "), "{e}");
    assert!(
        e.len() < 400,
        "a short message, not the line: {} bytes",
        e.len()
    );
}

#[test]
fn inline_tables_and_arrays_of_tables_nested_deep_are_refused_too() {
    let levels = 50_000;
    for value in [
        format!("{}1{}", "{ b = ".repeat(levels), "}".repeat(levels)),
        format!(
            "{}1{}",
            "[{ b = ".repeat(levels / 2),
            "}]".repeat(levels / 2)
        ),
    ] {
        let e = load(&with_cueing(&format!("a = {value}")))
            .expect_err("refused")
            .to_string();
        assert!(e.contains(&format!("nest {levels} levels deep")), "{e}");
        assert!(e.len() < 400, "{} bytes", e.len());
    }
}

#[test]
fn nesting_at_the_limit_loads_and_one_level_more_is_refused() {
    let at = load(&with_cueing(&format!("a = {}", arrays(MAX_TOML_NESTING))))
        .expect("at the limit: loads");
    let mut v = &at.cueing["a"];
    let mut levels = 0;
    while let Some(inner) = v.as_array() {
        v = &inner[0];
        levels += 1;
    }
    assert_eq!(levels, MAX_TOML_NESTING);
    let e = load(&with_cueing(&format!(
        "a = {}",
        arrays(MAX_TOML_NESTING + 1)
    )))
    .expect_err("one past the limit")
    .to_string();
    assert!(
        e.contains(&format!("nest {} levels deep", MAX_TOML_NESTING + 1)),
        "{e}"
    );
}

#[test]
fn brackets_in_strings_and_comments_do_not_count_as_nesting() {
    let deep = "[{".repeat(1000);
    let text = format!(
        "{}\n# {deep}\n[cueing]\nnote = \"{deep}\"\nliteral = '{deep}'\nmulti = \"\"\"\n{deep}\n\"\"\"\nraw = '''\n{deep}\n'''\n",
        BASE.replacen(
            "description = \"",
            &format!("description = \"{}", "]}".repeat(1000)),
            1
        )
    );
    let s = load(&text).expect("brackets in text are text");
    assert_eq!(s.cueing["note"].as_str(), Some(deep.as_str()));
    assert_eq!(s.cueing["literal"].as_str(), Some(deep.as_str()));
}

#[test]
fn a_key_of_100000_segments_is_refused_with_a_short_message() {
    // dotted keys and table headers: the parser's own recursion limit refuses them, and the
    // message must not quote the line whole
    for text in [
        with_cueing(&format!("{} = 1", vec!["k"; 100_000].join("."))),
        format!("{BASE}\n[{}]\n", vec!["k"; 100_000].join(".")),
    ] {
        let e = load(&text).expect_err("refused").to_string();
        assert!(e.starts_with("deep.toml: TOML parse error at line "), "{e}");
        assert!(e.contains("column"), "{e}");
        assert!(
            e.len() < 600,
            "{} bytes: {}",
            e.len(),
            &e[..600.min(e.len())]
        );
    }
}

#[test]
fn a_short_parse_error_keeps_the_parsers_own_message() {
    let e = load(&format!("{BASE}\n[cueing\n"))
        .expect_err("refused")
        .to_string();
    // the parser's message, which quotes the line and points at the column
    assert!(e.contains("TOML parse error at line"), "{e}");
    assert!(e.contains("[cueing"), "{e}");
    assert!(e.contains('^'), "{e}");
}

#[test]
fn a_scenario_name_with_a_control_character_is_refused_with_it_escaped() {
    for (written, shown, code) in [
        ("step\\u001b[31m", "step\\u{1b}[31m", "U+001B"),
        ("two\\nlines", "two\\nlines", "U+000A"),
        ("csi\\u009b", "csi\\u{9b}", "U+009B"),
    ] {
        let text = BASE.replacen("name = \"step_surge\"", &format!("name = \"{written}\""), 1);
        let e = load(&text).expect_err("refused").to_string();
        assert!(e.starts_with("deep.toml: field `name`: "), "{e}");
        assert!(e.contains(shown) && e.contains(code), "{e}");
        assert!(!e.chars().any(char::is_control), "{e:?}");
    }
}

#[test]
fn an_absurdly_long_scenario_name_is_refused_and_one_at_the_limit_loads() {
    let named = |n: usize| {
        BASE.replacen(
            "name = \"step_surge\"",
            &format!("name = \"{}\"", "s".repeat(n)),
            1,
        )
    };
    let e = load(&named(100_000)).expect_err("refused").to_string();
    assert!(e.contains("100000 characters long"), "{e}");
    assert!(e.contains(&format!("more than {MAX_NAME_CHARS}")), "{e}");
    assert!(e.len() < 400, "{} bytes", e.len());
    let s = load(&named(MAX_NAME_CHARS)).expect("at the limit: loads");
    assert_eq!(s.name.chars().count(), MAX_NAME_CHARS);
}

#[test]
fn check_name_is_the_rule_for_other_files_names_too() {
    let p = Path::new("suite.toml");
    assert!(scenario::check_name(p, "variant[0].name", "braking").is_ok());
    let e = scenario::check_name(p, "variant[0].name", "a\u{7}b")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("suite.toml: field `variant[0].name`: "),
        "{e}"
    );
    assert!(e.contains("U+0007"), "{e}");
    assert!(scenario::check_name(p, "variant[0].name", " ").is_err());
}

#[test]
fn check_toml_nesting_refuses_a_deep_suite_file_before_it_is_parsed() {
    let text = format!("[[case]]\nname = \"x\"\nlist = {}\n", arrays(1000));
    let e = scenario::check_toml_nesting(&text, Path::new("suite.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("suite.toml: field `case.list`: "), "{e}");
    assert!(e.contains("nest 1000 levels deep from line 3"), "{e}");
    assert!(scenario::check_toml_nesting(BASE, Path::new("s.toml")).is_ok());
}
