//! The renderer against geometry: silhouettes, determinism, highlights, video.

use std::collections::HashMap;
use std::path::PathBuf;

use mechanism::{Mechanism, Pose8};
use nalgebra::{Isometry3, Matrix4, Point3, Translation3, UnitQuaternion, Vector3};
use render::{Camera, DrawList, Instance, Renderer, Scene, Shape};

fn mech() -> Mechanism {
    Mechanism::load(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf"),
    )
    .unwrap()
}

const BACKGROUND: [u8; 3] = [196, 207, 219];

fn is_background(p: &image::Rgba<u8>) -> bool {
    (0..3).all(|k| (p.0[k] as i32 - BACKGROUND[k] as i32).abs() <= 2)
}

/// Shoelace area of the convex hull of 2-D points.
fn hull_area(mut pts: Vec<(f64, f64)>) -> f64 {
    pts.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    let n = hull.len();
    (0..n)
        .map(|i| hull[i].0 * hull[(i + 1) % n].1 - hull[(i + 1) % n].0 * hull[i].1)
        .sum::<f64>()
        .abs()
        / 2.0
}

#[test]
fn a_box_silhouette_matches_its_analytic_projection() {
    let (w, h) = (640, 480);
    let mut r = Renderer::new(w, h).unwrap();
    eprintln!("adapter: {}", r.adapter);
    let size = Vector3::new(1.2, 0.8, 0.5);
    let pose = Isometry3::from_parts(
        Translation3::new(0.3, -0.2, 1.0),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7),
    );
    let model = pose.to_homogeneous() * Matrix4::new_nonuniform_scaling(&size);
    let camera = Camera {
        eye: Point3::new(4.0, -3.0, 2.5),
        target: Point3::new(0.3, -0.2, 1.0),
        fov_deg: 40.0,
    };
    let normal = model
        .fixed_view::<3, 3>(0, 0)
        .try_inverse()
        .unwrap()
        .transpose();
    let d = DrawList {
        opaque: vec![(
            Shape::Box,
            Instance::new(&model.cast(), &normal.cast(), [0.8, 0.3, 0.1, 1.0]),
        )],
        ghost: vec![],
        ground_z_m: None,
    };
    let img = r.render(&camera, &d).unwrap();
    let pixels = img.pixels().filter(|p| !is_background(p)).count() as f64;
    let corners: Vec<(f64, f64)> = (0..8)
        .map(|k| {
            let c = Vector3::new(
                if k & 1 == 0 { -0.5 } else { 0.5 },
                if k & 2 == 0 { -0.5 } else { 0.5 },
                if k & 4 == 0 { -0.5 } else { 0.5 },
            );
            camera
                .project(Point3::from((model * c.push(1.0)).xyz()), w, h)
                .unwrap()
        })
        .collect();
    let area = hull_area(corners);
    let rel = (pixels - area).abs() / area;
    eprintln!(
        "silhouette {pixels} px, analytic {area:.1} px, {:.3} %",
        100.0 * rel
    );
    assert!(area > 10_000.0, "the box fills a good part of the image");
    assert!(
        rel < 0.02,
        "silhouette {pixels} px vs analytic {area:.1} px"
    );
}

fn machine_frame(r: &mut Renderer, highlight: &HashMap<String, [f32; 4]>) -> render::Frame {
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let poses: HashMap<_, _> = m.link_poses(&Pose8::default()).into_iter().collect();
    let cam = render::CameraSpec::Iso.camera(Point3::new(0.0, 0.35, 2.3));
    let d = render::draw_list(&scene, &poses, highlight, None, true, Some(&cam));
    r.render(&cam, &d).unwrap()
}

#[test]
fn the_same_frame_renders_bit_identically_twice() {
    let mut r = Renderer::new(320, 240).unwrap();
    let a = machine_frame(&mut r, &HashMap::new());
    let b = machine_frame(&mut r, &HashMap::new());
    let mut fresh = Renderer::new(320, 240).unwrap();
    let c = machine_frame(&mut fresh, &HashMap::new());
    assert!(a.as_raw() == b.as_raw() && a.as_raw() == c.as_raw());
    let out = std::env::temp_dir().join("cuetwin-render-iso.png");
    a.save(&out).unwrap();
}

#[test]
fn links_in_collision_show_red_at_the_projected_contact_point() {
    // The twin with legs 1 and 6 thickened until their lower tubes overlap (no reachable pose
    // of the bundled geometry brings two legs together): the monitor's contact point, projected
    // by the camera, must land on red pixels once the pair is highlighted.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for leg in ["leg1_lower", "leg6_lower"] {
        let start = text.find(&format!("<link name=\"{leg}\">")).unwrap();
        for tag in ["<visual>", "<collision>"] {
            let at = start + text[start..].find(tag).unwrap();
            let r = at + text[at..].find("radius=\"0.07\"").unwrap();
            text.replace_range(r..r + "radius=\"0.07\"".len(), "radius=\"0.25\"");
        }
    }
    let m = Mechanism::from_str(&text, &path).unwrap();
    let mut t = twin::Twin::new(&m, twin::TwinConfig::default()).unwrap();
    for _ in 0..20 {
        t.run_command(&Pose8::default(), &[0.0; 8], 0.01).unwrap();
    }
    let hit = t
        .monitor
        .events()
        .into_iter()
        .find(|e| e.kind == twin::BreachKind::Collision && e.element == "leg1_lower|leg6_lower")
        .expect("the thickened legs collide");
    let p = hit.point_m.unwrap();
    let contact = Point3::new(p[0], p[1], p[2]);
    let poses: HashMap<_, _> = t.link_poses().into_iter().collect();
    let scene = Scene::from_mechanism(&m).unwrap();
    let red: HashMap<String, [f32; 4]> = ["leg1_lower", "leg6_lower"]
        .iter()
        .map(|l| (l.to_string(), render::CONTACT_RED))
        .collect();
    // look at the contact from outside the leg circle
    let out = Vector3::new(contact.x, contact.y, 0.0).normalize();
    let camera = Camera {
        eye: contact + out * 3.0 + Vector3::new(0.0, 0.0, 0.4),
        target: contact,
        fov_deg: 35.0,
    };
    let (w, h) = (480, 360);
    let mut r = Renderer::new(w, h).unwrap();
    let img = r
        .render(
            &camera,
            &render::draw_list(&scene, &poses, &red, None, true, Some(&camera)),
        )
        .unwrap();
    let (px, py) = camera.project(contact, w, h).unwrap();
    let reddish = |x: i64, y: i64| {
        let p = img
            .get_pixel(
                x.clamp(0, w as i64 - 1) as u32,
                y.clamp(0, h as i64 - 1) as u32,
            )
            .0;
        p[0] > 120 && p[1] < 70 && p[2] < 70
    };
    let near: usize = (-4..=4)
        .flat_map(|dx| (-4..=4).map(move |dy| (dx, dy)))
        .filter(|(dx, dy)| reddish(px.round() as i64 + dx, py.round() as i64 + dy))
        .count();
    img.save(std::env::temp_dir().join("cuetwin-render-collision.png"))
        .unwrap();
    assert!(
        near >= 40,
        "{near} of 81 pixels around ({px:.0}, {py:.0}) are red"
    );
    // and without the highlight, the same pixels are not
    let plain = r
        .render(
            &camera,
            &render::draw_list(&scene, &poses, &HashMap::new(), None, true, Some(&camera)),
        )
        .unwrap();
    let p0 = plain.get_pixel(px.round() as u32, py.round() as u32).0;
    assert!(
        !(p0[0] > 120 && p0[1] < 70 && p0[2] < 70),
        "unhighlighted pixel {p0:?}"
    );
}

#[test]
fn a_rendered_video_has_duration_times_fps_frames_and_decodes() {
    let m = mech();
    let scene = Scene::from_mechanism(&m).unwrap();
    let (fps, seconds) = (10u32, 1.5f64);
    let times: Vec<f64> = (0..=(seconds / 0.01).round() as usize)
        .map(|k| k as f64 * 0.01)
        .collect();
    let poses = times
        .iter()
        .map(|t| {
            let mut p = Pose8::default();
            p.hexapod.z = 0.1 * (2.0 * std::f64::consts::PI * t).sin();
            p.rail_x = 0.5 * t;
            m.link_poses(&p).into_iter().collect()
        })
        .collect();
    let run = render::review::RunView {
        scenario: "test".into(),
        times_s: times,
        poses,
        ..Default::default()
    };
    let dir = std::env::temp_dir().join(format!("cuetwin-render-video-{}", std::process::id()));
    let video = dir.join("review.mp4");
    let mut r = Renderer::new(320, 240).unwrap();
    let o = render::review::ReviewOptions {
        camera: render::CameraSpec::Side,
        ghost: false,
        hud: true,
    };
    let stats = render::review::render_run(
        &mut r,
        &scene,
        &run,
        &o,
        fps,
        Some(&video),
        None,
        &mut |_, _| {},
    )
    .unwrap();
    assert_eq!(stats.frames, (seconds * fps as f64).round() as usize);
    let d = render::video::decode(&video).unwrap();
    assert_eq!(
        d.frames as usize, stats.frames,
        "every encoded frame decodes"
    );
    assert_eq!((d.width, d.height), (320, 240));
    assert!(
        (d.duration_s - seconds).abs() < 1e-6,
        "duration {}",
        d.duration_s
    );
    // the decoded first frame looks like the rendered one (lossy, so on average)
    let first = render::review::frame_at(&mut r, &scene, &run, 0.0, &o).unwrap();
    let dec = d.first.unwrap();
    let diff: f64 = first
        .pixels()
        .zip(dec.pixels())
        .map(|(a, b)| {
            (0..3)
                .map(|k| (a.0[k] as f64 - b.0[k] as f64).abs())
                .sum::<f64>()
        })
        .sum::<f64>()
        / (320.0 * 240.0 * 3.0);
    assert!(diff < 4.0, "mean absolute difference {diff} per channel");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_camera_preset_sees_the_cabin_and_follow_tracks_it() {
    let head = Point3::new(0.0, 0.35, 2.3);
    for spec in [
        "iso",
        "side",
        "front",
        "top",
        "follow",
        "eye=6,-5,3 target=0,0,1.2 fov=50",
    ] {
        let cam = spec.parse::<render::CameraSpec>().unwrap().camera(head);
        let (x, y) = cam
            .project(head, 1280, 720)
            .unwrap_or_else(|| panic!("{spec}: head behind the camera"));
        assert!(
            (0.0..1280.0).contains(&x) && (0.0..720.0).contains(&y),
            "{spec}: head at ({x}, {y})"
        );
    }
    let follow = render::CameraSpec::Follow;
    let moved = Point3::new(1.0, -0.5, 2.4);
    let (a, b) = (follow.camera(head), follow.camera(moved));
    assert!(((b.eye - a.eye) - (moved - head)).norm() < 1e-12 && b.target == moved);
    assert!("spin".parse::<render::CameraSpec>().is_err());
}
