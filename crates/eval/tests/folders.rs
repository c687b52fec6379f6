//! Case ids become folder names only once they are one safe path component.

use eval::suite::folder_name;

#[test]
fn a_folder_name_is_one_component_that_cannot_climb_or_hide() {
    for id in [
        "../../x",
        "..",
        ".",
        "/etc/passwd",
        "a\\b",
        "",
        "name\0nul",
        "ü/..",
        ".hidden",
    ] {
        let f = folder_name(id);
        assert!(!f.is_empty(), "{id:?}");
        assert!(
            !f.contains('/') && !f.contains('\\') && !f.contains('\0'),
            "{id:?} → {f}"
        );
        assert!(!f.starts_with('.'), "{id:?} → {f}");
        let p = std::path::Path::new(&f);
        assert_eq!(p.components().count(), 1, "{id:?} → {f}");
        assert!(matches!(
            p.components().next(),
            Some(std::path::Component::Normal(_))
        ));
    }
}

#[test]
fn ordinary_ids_keep_their_names() {
    for id in [
        "urban",
        "step_surge@light_tilt",
        "iso3888_double_lane_change",
        "a-b+c.d",
    ] {
        assert_eq!(folder_name(id), id);
    }
}
