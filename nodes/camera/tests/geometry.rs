//! Projection, rendering and ground truth.

use predator_camera::render::{Renderer, ID_OBSTACLE, ID_PREY};
use predator_camera::truth::prey_box;
use predator_camera::{
    BodyPose, BoxObstacle, CameraParams, CameraPose, Cylinder, DavisSim, Scene, HEIGHT, WIDTH,
};

fn camera() -> CameraPose {
    CameraPose {
        x: 1.0,
        y: 3.35,
        yaw: 0.0,
        height: 0.45,
    }
}

fn focal() -> f64 {
    CameraParams::default().focal_px()
}

/// Columns and rows (inclusive ranges) where `ids` shows `id`.
fn extent(ids: &[u8], id: u8) -> Option<(usize, usize, usize, usize)> {
    let mut ext: Option<(usize, usize, usize, usize)> = None;
    for x in 0..WIDTH {
        for y in 0..HEIGHT {
            if ids[x * HEIGHT + y] == id {
                let e = ext.get_or_insert((x, x, y, y));
                *e = (e.0.min(x), e.1.max(x), e.2.min(y), e.3.max(y));
            }
        }
    }
    ext
}

#[test]
fn a_known_box_projects_to_the_known_pixels() {
    // Front face 2.5 m ahead, 1 m wide, 1 m tall: columns 120 +- 140.5 * 0.5 / 2.5 = 91.9..148.1
    // (pixel centres x + 0.5 inside: 92..=147), rows 90 + 140.5 * (z - 0.45) / 2.5 for z in
    // 0..1 = 64.7..120.9 (65..=120).
    let scene = Scene {
        boxes: vec![BoxObstacle {
            x: 4.0,
            y: 3.35,
            half_x: 0.5,
            half_y: 0.5,
            yaw: 0.0,
            height: 1.0,
        }],
        camera: camera(),
        ..Scene::default()
    };
    let mut r = Renderer::new(focal(), 0);
    r.render(&scene, 1.0, 1.0);
    assert_eq!(extent(&r.ids, ID_OBSTACLE), Some((92, 147, 65, 120)));
    // Its face is uniform, and differs from the floor below it.
    let face = r.image[120 * HEIGHT + 100];
    assert_eq!(r.image[100 * HEIGHT + 70], face);
    assert_ne!(r.image[120 * HEIGHT + 30], face);
}

#[test]
fn the_prey_box_is_the_projection_of_its_body_corners() {
    // Near face 2.635 m ahead (+-0.305 m wide), far face 3.365 m, 0.39 m tall.
    let scene = Scene {
        prey: Some(BodyPose {
            x: 4.0,
            y: 3.35,
            yaw: 0.0,
        }),
        camera: camera(),
        ..Scene::default()
    };
    let f = focal();
    let b = prey_box(&scene, f).expect("in view");
    let close = |a: f32, e: f64| (f64::from(a) - e).abs() < 1e-3;
    assert!(close(b.x_min, 120.0 - f * 0.305 / 2.635), "{b:?}");
    assert!(close(b.x_max, 120.0 + f * 0.305 / 2.635), "{b:?}");
    assert!(close(b.y_min, 90.0 - f * 0.45 / 2.635), "{b:?}");
    assert!(close(b.y_max, 90.0 - f * 0.06 / 3.365), "{b:?}");
    // The rendered prey fills that box (its top plate is seen from the camera's 0.45 m).
    let mut r = Renderer::new(f, 0);
    r.render(&scene, 1.0, 1.0);
    let (x0, x1, y0, y1) = extent(&r.ids, ID_PREY).expect("rendered");
    assert_eq!(
        (x0, x1),
        (b.x_min.round() as usize, b.x_max.round() as usize - 1)
    );
    assert_eq!(
        (y0, y1),
        (b.y_min.round() as usize, b.y_max.round() as usize - 1)
    );
}

fn truth_of(scene: &Scene) -> predator_camera::GroundTruth {
    let mut sim = DavisSim::new(&CameraParams::noiseless()).expect("valid");
    sim.step(scene, 0, &mut Vec::new()).expect("first step")
}

#[test]
fn the_prey_to_the_right_has_a_positive_bearing_and_its_true_distance() {
    let mut scene = Scene {
        prey: Some(BodyPose {
            x: 4.0,
            y: 2.35, // 1 m to the right of a camera looking along +x
            yaw: 1.0,
        }),
        camera: camera(),
        ..Scene::default()
    };
    let t = truth_of(&scene);
    assert!((t.bearing_deg - (1.0f64 / 3.0).atan().to_degrees()).abs() < 1e-9);
    assert!((t.distance_m - 10f64.sqrt()).abs() < 1e-9);
    assert!(t.visible);
    let (cx, _) = t.bbox.expect("in view").centre();
    assert!(cx > 120.0, "right of the centre: {cx}");
    scene.prey = Some(BodyPose {
        x: 4.0,
        y: 4.35,
        yaw: 1.0,
    });
    let left = truth_of(&scene);
    assert!(left.bearing_deg < 0.0 && left.bbox.expect("in view").centre().0 < 120.0);
}

#[test]
fn a_prey_behind_the_camera_or_outside_the_field_of_view_is_not_visible() {
    for (x, y) in [(0.3, 3.35), (1.5, 1.0), (1.2, 5.5)] {
        let scene = Scene {
            prey: Some(BodyPose { x, y, yaw: 0.0 }),
            camera: CameraPose { x: 2.0, ..camera() },
            ..Scene::default()
        };
        let t = truth_of(&scene);
        assert!(t.has_prey && !t.visible, "({x}, {y}): {t:?}");
        assert_eq!(t.bbox, None, "({x}, {y})");
    }
    let none = truth_of(&Scene::default());
    assert!(!none.has_prey && !none.visible && none.bearing_deg.is_nan());
}

#[test]
fn a_prey_hidden_behind_a_person_or_a_box_is_not_visible_but_keeps_its_box() {
    let prey = Some(BodyPose {
        x: 5.0,
        y: 3.35,
        yaw: 0.0,
    });
    let behind_person = Scene {
        people: vec![Cylinder::person(2.0, 3.35)],
        prey,
        camera: camera(),
        ..Scene::default()
    };
    let t = truth_of(&behind_person);
    assert!(
        !t.visible && t.bbox.is_some() && t.visible_fraction == 0.0,
        "{t:?}"
    );
    let behind_box = Scene {
        boxes: vec![BoxObstacle {
            x: 3.0,
            y: 3.35,
            half_x: 0.2,
            half_y: 0.6,
            yaw: 0.0,
            height: 0.5,
        }],
        prey,
        camera: camera(),
        ..Scene::default()
    };
    assert!(!truth_of(&behind_box).visible);
    // Half hidden: a person covering the prey's left half leaves it visible.
    let half = Scene {
        people: vec![Cylinder::person(2.0, 3.6)],
        prey,
        camera: camera(),
        ..Scene::default()
    };
    let t = truth_of(&half);
    assert!(t.visible && t.visible_fraction < 0.9, "{t:?}");
}

#[test]
fn random_scenes_and_odd_poses_render_with_events_in_bounds() {
    use predator_camera::rng::Rng;
    let mut rng = Rng::new(42);
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    let mut sim = DavisSim::new(&CameraParams::default()).expect("valid");
    let mut events = Vec::new();
    for i in 0..60 {
        // Cameras inside and outside the arena, inside bodies, bodies through walls.
        let scene = Scene {
            boxes: (0..3)
                .map(|_| BoxObstacle {
                    x: u(-1.0, 10.5),
                    y: u(-1.0, 7.7),
                    half_x: u(0.01, 1.5),
                    half_y: u(0.01, 1.5),
                    yaw: u(-4.0, 4.0),
                    height: u(0.0, 4.0),
                })
                .collect(),
            cylinders: vec![Cylinder {
                x: u(0.0, 9.5),
                y: u(0.0, 6.7),
                radius: u(0.0, 1.0),
                height: u(0.0, 3.0),
            }],
            people: vec![Cylinder::person(u(0.0, 9.5), u(0.0, 6.7))],
            prey: Some(BodyPose {
                x: u(-1.0, 10.5),
                y: u(-1.0, 7.7),
                yaw: u(-4.0, 4.0),
            }),
            camera: CameraPose {
                x: u(-2.0, 11.5),
                y: u(-2.0, 8.7),
                yaw: u(-7.0, 7.0),
                height: u(0.05, 2.9),
            },
            ..Scene::default()
        };
        let truth = sim.step(&scene, i * 1000, &mut events).expect("increasing");
        if let Some(b) = truth.bbox {
            assert!(b.x_min >= 0.0 && b.x_max <= 240.0 && b.y_min >= 0.0 && b.y_max <= 180.0);
            assert!(b.x_min < b.x_max && b.y_min < b.y_max);
        }
        assert!(truth.bearing_deg.abs() <= 180.0 && truth.distance_m >= 0.0);
        assert!(sim
            .last_intensity()
            .iter()
            .all(|i| i.is_finite() && *i >= 0.0));
    }
    assert!(!events.is_empty());
    assert!(events
        .iter()
        .all(|e| (e.x as usize) < WIDTH && (e.y as usize) < HEIGHT));
    assert!(events.windows(2).all(|w| w[0].t_us <= w[1].t_us));
}

/// The box of `a_known_box_projects_to_the_known_pixels`, its left edge at `y` metres.
fn box_scene(left_y: f64) -> Scene {
    Scene {
        boxes: vec![BoxObstacle {
            x: 4.0,
            y: left_y - 0.5,
            half_x: 0.5,
            half_y: 0.5,
            yaw: 0.0,
            height: 1.0,
        }],
        camera: camera(),
        ..Scene::default()
    }
}

#[test]
fn subcolumns_blend_the_pixel_a_vertical_edge_crosses() {
    // Left edge at u = 120 - 140.5 * 0.51 / 2.5 = 91.34: column 91's sub-column rays at
    // 91.375, 91.625, 91.875 hit the box, the one at 91.125 the wall behind.
    let scene = box_scene(3.35 + 0.51);
    let mut one = Renderer::new(focal(), 0);
    let mut four = Renderer::with_subcolumns(focal(), 0, 4);
    one.render(&scene, 1.0, 1.0);
    four.render(&scene, 1.0, 1.0);
    let at = |r: &Renderer, x: usize| r.image[x * HEIGHT + 100];
    let (face, wall) = (at(&one, 100), at(&one, 90));
    assert_eq!(at(&one, 91), face, "one ray: the centre is on the box");
    let blended = at(&four, 91);
    assert!(blended < face.max(wall) && blended > face.min(wall));
    assert!((blended - (0.75 * face + 0.25 * wall)).abs() < 0.02 * face.max(wall));
    assert_eq!(at(&four, 100), face, "inside the face nothing changes");
}

#[test]
fn subcolumns_spread_a_slow_edges_events_over_more_renders() {
    // The edge moves 0.05 px per ms: 20 ms across one pixel.
    let renders_with_events = |subcolumns: u32| {
        let params = CameraParams {
            subcolumns,
            ..CameraParams::noiseless()
        };
        let mut sim = DavisSim::new(&params).expect("valid");
        let mut events = Vec::new();
        for i in 0..40 {
            let y = 3.35 + 0.51 - 0.05 * 2.5 / 140.5 * i as f64;
            sim.step(&box_scene(y), i * 1000, &mut events)
                .expect("increasing");
        }
        let mut renders: Vec<i64> = events
            .iter()
            .filter(|e| e.y == 100)
            .map(|e| (e.t_us - 1) / 1000)
            .collect();
        renders.dedup();
        renders.len()
    };
    let (one, four) = (renders_with_events(1), renders_with_events(4));
    assert!(one >= 1 && four >= 3 * one, "{one} vs {four}");
}

#[test]
fn a_horizontal_edge_mixes_the_pixel_it_crosses_by_coverage() {
    // The box of `a_known_box_projects_to_the_known_pixels`: its top edge at row coordinate
    // 90 + 140.5 * 0.55 / 2.5 = 120.91 (pixel 120 is 91 % box), its foot at
    // 90 - 140.5 * 0.45 / 2.5 = 64.71 (pixel 64 is 29 % box).
    let scene = box_scene(3.35 + 0.5);
    let mut r = Renderer::new(focal(), 0);
    r.render(&scene, 1.0, 1.0);
    let at = |y: usize| r.image[120 * HEIGHT + y];
    let f = focal();
    let (face, wall) = (at(100), at(123));
    let top = 90.0 + f * 0.55 / 2.5;
    let cover = (top - 120.0) as f32;
    assert!(
        (at(120) - (wall + cover * (face - wall))).abs() < 1e-4,
        "{} {face} {wall}",
        at(120)
    );
    let foot = 90.0 - f * 0.45 / 2.5;
    let cover = (65.0 - foot) as f32;
    let mut bare = Renderer::new(f, 0);
    bare.render(
        &Scene {
            camera: camera(),
            ..Scene::default()
        },
        1.0,
        1.0,
    );
    let floor = bare.image[120 * HEIGHT + 64];
    assert!(
        (at(64) - (floor + cover * (face - floor))).abs() < 1e-4,
        "{} {face} {floor}",
        at(64)
    );
    assert!(floor != face && (cover - 0.29).abs() < 0.01);
    // The surface classes stay centre-sampled.
    assert_eq!(r.ids[120 * HEIGHT + 120], ID_OBSTACLE);
    assert_eq!(r.ids[120 * HEIGHT + 64], 0);
}
