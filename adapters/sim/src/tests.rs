//! Crate tests that need the renderer's internals.

use omnisurf_core::nalgebra::Vector3;

use crate::render::{render_ids, ID_SOLID0, ID_SURFACE};
use crate::*;

fn one_finger(x: f32, y: f32, h: f32, yaw: f32, pitch: f32) -> Scene {
    Scene {
        hands: vec![Hand {
            shape: HandShape::average(),
            fingers: vec![FingerPose {
                id: 1,
                contact_mm: [x, y],
                height_mm: h,
                yaw_deg: yaw,
                pitch_deg: pitch,
            }],
            first_slot: 0,
            curled: true,
        }],
    }
}

/// Camera-frame ray direction (z = 1) through image point (c, r), in world coordinates.
fn world_ray(rig: &Rig, c: f32, r: f32) -> (Vector3<f64>, Vector3<f64>) {
    let (xn, yn) = rig.intrinsics.ray(c, r);
    let o = rig.pose.camera_to_world(&Vector3::zeros());
    let p = rig.pose.camera_to_world(&Vector3::new(xn, yn, 1.0));
    (o.cast::<f64>(), (p - o).cast::<f64>())
}

#[test]
fn touching_fingertip_depth_is_the_analytic_distance() {
    for rig in [Rig::bench(), Rig::wall()] {
        let shape = HandShape::average();
        let (x, y) = (40.0, 1250.0);
        let scene = one_finger(x, y, 0.0, -90.0, 45.0);
        let depth = render_depth(&rig, &Noise::none(), &scene, 1);
        let centre = Vector3::new(f64::from(x), f64::from(y), f64::from(shape.tip_radius_mm));
        let (c, r) = rig
            .project_world([x, y, shape.tip_radius_mm])
            .unwrap_or((f32::NAN, f32::NAN));
        assert!(c.is_finite(), "tip not in view");
        let mut checked = 0;
        for (dc, dr) in [(0, 0), (-2, 0), (2, 0), (0, -2), (0, 2), (1, 1)] {
            let (pc, pr) = (c.round() as i32 + dc, r.round() as i32 + dr);
            // Analytic ray–sphere hit, in camera depth units.
            let (o, d) = world_ray(&rig, pc as f32, pr as f32);
            let oc = o - centre;
            let b = oc.dot(&d);
            let a = d.dot(&d);
            let disc = b * b - a * (oc.dot(&oc) - f64::from(shape.tip_radius_mm).powi(2));
            assert!(disc > 0.0, "pixel {pc},{pr} misses the tip sphere");
            let t = (-b - disc.sqrt()) / a; // camera z, since d has camera-z 1
            let got = depth[pr as usize * 640 + pc as usize];
            assert!(
                (f64::from(got) - t).abs() <= 0.5 + 1e-3,
                "{}: pixel {pc},{pr}: {got} vs {t}",
                rig.name
            );
            checked += 1;
        }
        assert_eq!(checked, 6);
    }
}

#[test]
fn truth_round_trips_through_the_display() {
    for rig in [Rig::wall(), Rig::bench()] {
        let d = rig.display;
        for (u, v) in [(0.0, 0.0), (512.0, 384.0), (1023.0, 10.0), (77.7, 700.1)] {
            let (x, y) = d.from_uv(u, v);
            let (u2, v2) = d.to_uv(x, y);
            assert!((u - u2).abs() < 1e-3 && (v - v2).abs() < 1e-3);
        }
        let h = d.homography();
        assert!(h.is_ok());
        let (x, y) = d.from_uv(300.0, 200.0);
        let uv = h
            .ok()
            .and_then(|h| h.apply(&omnisurf_core::nalgebra::Vector2::new(x, y)));
        assert!(uv.is_some_and(|uv| (uv.x - 300.0).abs() < 1e-2 && (uv.y - 200.0).abs() < 1e-2));
        // Scenario truth uses the same mapping.
        let s = calibration(&rig, 3);
        for t in &s.targets {
            let truth = s.truth(t.frame_start + 3);
            assert_eq!(
                truth.target,
                Some(s.targets.iter().position(|x| x == t).unwrap_or(usize::MAX) as u32)
            );
            assert_eq!(truth.contacts.len(), 1, "one contact in a hold");
            let Some(&c) = truth.contacts.first() else {
                continue;
            };
            assert!(c.touching && c.height_mm == 0.0);
            let (u, v) = d.to_uv(c.x_mm, c.y_mm);
            assert!((u - c.u).abs() < 1e-3 && (v - c.v).abs() < 1e-3);
            assert!(
                (c.u - t.u).abs() < 1e-2 && (c.v - t.v).abs() < 1e-2,
                "{c:?} vs {t:?}"
            );
        }
    }
}

#[test]
fn table_is_missing_at_grazing_angles() {
    for rig in [Rig::bench(), Rig::wall()] {
        let scene = Scene::default();
        let ids = render_ids(&rig, &scene);
        let depth = render_depth(&rig, &Noise::default(), &scene, 5);
        let ideal = render_depth(&rig, &Noise::none(), &scene, 5);
        let (mut grazing, mut seen) = (0, 0);
        for (i, &id) in ids.iter().enumerate() {
            if id != ID_SURFACE {
                continue;
            }
            let (c, r) = ((i % 640) as f32, (i / 640) as f32);
            let (_, d) = world_ray(&rig, c, r);
            let incidence = (d.z.abs() / d.norm()).acos().to_degrees();
            if incidence > 80.0 {
                grazing += 1;
                if depth[i] != 0 {
                    seen += 1;
                }
                assert!(ideal[i] != 0, "the ideal sensor sees the table");
            }
        }
        assert!(
            grazing > 50_000,
            "{}: only {grazing} grazing pixels",
            rig.name
        );
        let frac = f64::from(seen) / f64::from(grazing);
        assert!(
            frac < 1e-3,
            "{}: {seen} of {grazing} grazing table pixels have depth",
            rig.name
        );
        // The zone rows see (next to) nothing without a hand.
        let tau = rig.zone_rows();
        let mut zone_valid = 0;
        for c in 0..640u16 {
            let l = rig.horizon_row_at(f32::from(c)).floor() as i32;
            for r in (l - i32::from(tau)).max(0)..=l.min(479) {
                let d = depth[r as usize * 640 + usize::from(c)];
                let (lo, hi) = rig.depth_range_mm;
                if f32::from(d) >= lo && f32::from(d) <= hi {
                    zone_valid += 1;
                }
            }
        }
        assert!(
            zone_valid < 20,
            "{}: {zone_valid} valid pixels in the zone of an empty scene",
            rig.name
        );
    }
}

#[test]
fn same_seed_same_frames_other_seed_other_frames() {
    let rig = Rig::bench();
    let a = demo(&rig, 11);
    let b = demo(&rig, 11);
    let c = demo(&rig, 12);
    assert_eq!(a, b);
    let mut fa = vec![0u16; a.frame_len()];
    let mut fb = vec![0u16; a.frame_len()];
    let mut fc = vec![0u16; a.frame_len()];
    for i in [0, 30, 60] {
        a.render_frame(i, &mut fa);
        b.render_frame(i, &mut fb);
        c.render_frame(i, &mut fc);
        assert!(fa == fb, "frame {i} differs for one seed");
        assert!(fa != fc, "frame {i} equal for two seeds");
    }
    // Lazy, threaded and fresh-scratch renders agree.
    let many = a.render_range(55..62);
    for (k, f) in many.iter().enumerate() {
        a.render_frame_with(55 + k as u32, &mut fa, &mut Scratch::default());
        assert!(*f == fa, "threaded frame {} differs", 55 + k);
    }
    assert_ne!(a.truth(60), c.truth(60));
}

#[test]
fn hovering_finger_lowest_point_is_at_its_height() {
    let rig = Rig::bench();
    for (h, y, pitch) in [
        (3.16, 1150.0, 40.0),
        (6.33, 1400.0, 55.0),
        (9.5, 1650.0, 35.0),
        (19.0, 1300.0, 65.0),
    ] {
        let scene = one_finger(-60.0, y, h, -80.0, pitch);
        let ids = render_ids(&rig, &scene);
        let depth = render_depth(&rig, &Noise::none(), &scene, 1);
        let mut low = f32::INFINITY;
        for (i, (&id, &d)) in ids.iter().zip(&depth).enumerate() {
            if id < ID_SOLID0 || d == 0 {
                continue;
            }
            let p = rig
                .intrinsics
                .deproject((i % 640) as f32, (i / 640) as f32, f32::from(d));
            low = low.min(rig.pose.camera_to_world(&p).z);
        }
        let footprint = y / rig.intrinsics.fy;
        assert!(
            low >= h - 0.3 && low <= h + footprint + 0.3,
            "h {h}: lowest reconstructed point {low}"
        );
    }
}

#[test]
fn zone_holds_every_target() {
    for (rig, scen) in [
        (Rig::wall(), grid(1)),
        (Rig::bench(), sensitivity(1)),
        (Rig::wall(), calibration(&Rig::wall(), 1)),
    ] {
        let tau = f32::from(rig.zone_rows());
        assert!(!scen.targets.is_empty());
        for t in &scen.targets {
            let (x, y) = rig.display.from_uv(t.u, t.v);
            assert!(
                rig.workspace_contains(x, y),
                "{}: target {t:?} outside the workspace",
                scen.name
            );
            let (c, r) = rig
                .project_world([x, y, 0.0])
                .unwrap_or((f32::NAN, f32::NAN));
            assert!(
                (10.0..630.0).contains(&c),
                "{}: target column {c}",
                scen.name
            );
            let l = rig.horizon_row_at(c);
            assert!(r <= l + 0.01, "{}: contact row {r} below L {l}", scen.name);
            assert!(
                r - 5.0 >= l - tau,
                "{}: contact row {r} too high for the zone ({l}, {tau})",
                scen.name
            );
        }
    }
    // The near edge lies on L, the far corners inside the zone.
    let rig = Rig::wall();
    let (_, _, y0, _) = rig.workspace_bounds();
    let p = rig.project_world([0.0, y0, 0.0]).unwrap_or_default();
    assert!((p.1 - rig.horizon_row_at(p.0)).abs() < 0.05);
}

#[test]
fn render_speed_sanity() {
    let rig = Rig::wall();
    let s = demo(&rig, 1);
    let mut buf = vec![0u16; s.frame_len()];
    let t = std::time::Instant::now();
    let n = 20;
    for i in 0..n {
        s.render_frame(50 + i, &mut buf);
    }
    let ms = t.elapsed().as_secs_f64() * 1e3 / f64::from(n);
    eprintln!(
        "render: {ms:.2} ms/frame ({:.0} frames/s on one thread)",
        1e3 / ms
    );
    assert!(buf.iter().any(|&d| d > 0));
}

#[test]
fn scenario_shapes() {
    let wall = Rig::wall();
    let bench = Rig::bench();
    let cal = calibration(&bench, 2);
    assert_eq!(cal.targets.len(), 13);
    assert!(cal
        .targets
        .iter()
        .all(|t| t.frame_end - t.frame_start + 1 == 20 && t.height_mm == 0.0));
    // The trace covers the workspace: touching contacts reach near every edge.
    let (x0, x1, y0, y1) = bench.workspace_bounds();
    let (mut a, mut b, mut c, mut d) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    for i in 0..cal.len() {
        for t in cal.truth(i).contacts.iter().filter(|t| t.touching) {
            (a, b, c, d) = (a.min(t.x_mm), b.max(t.x_mm), c.min(t.y_mm), d.max(t.y_mm));
        }
    }
    assert!(
        a < x0 + 30.0 && b > x1 - 30.0 && c < y0 + 30.0 && d > y1 - 30.0,
        "trace {a} {b} {c} {d}"
    );

    let g = grid(4);
    assert_eq!(g.targets.len(), 160);
    assert!(g
        .targets
        .iter()
        .all(|t| t.frame_end - t.frame_start + 1 == 12));
    let mut pts: Vec<u32> = g.targets.iter().map(|t| t.point).collect();
    pts.sort_unstable();
    pts.dedup();
    assert_eq!(pts.len(), 160);
    for t in g.targets.iter().step_by(17) {
        let tr = g.truth(t.frame_start + 5);
        assert!(tr.contacts.len() == 1 && tr.contacts.iter().all(|c| c.touching && c.in_workspace));
        let between = g.truth(t.frame_end + 5);
        assert!(between
            .contacts
            .iter()
            .all(|c| !c.touching && c.height_mm > 10.0));
    }

    let s = sensitivity(1);
    assert_eq!(s.targets.len(), 80);
    for t in &s.targets {
        let tr = s.truth((t.frame_start + t.frame_end) / 2);
        assert_eq!(tr.contacts.len(), 1);
        let Some(&c) = tr.contacts.first() else {
            continue;
        };
        assert!((c.height_mm - t.height_mm).abs() < 1e-4);
        assert_eq!(c.touching, t.height_mm == 0.0);
    }

    let e = episodes(&wall, 60.0, 9);
    assert!(e.len() >= 1800);
    let (mut touching, mut hovering, mut none) = (0, 0, 0);
    for i in 0..e.len() {
        let tr = e.truth(i);
        for c in &tr.contacts {
            assert_eq!(c.touching, c.height_mm <= TOUCH_HEIGHT_MM);
        }
        if tr.contacts.iter().any(|c| c.touching) {
            touching += 1;
        } else if tr
            .contacts
            .iter()
            .any(|c| (10.0..=40.0).contains(&c.height_mm))
        {
            hovering += 1;
        } else if tr.contacts.is_empty() {
            none += 1;
        }
    }
    assert!(
        touching > 200 && hovering > 200 && none > 20,
        "{touching} {hovering} {none}"
    );

    let h = hover(&bench, 30.0, 3);
    assert!(h.len() >= 900);
    for i in 0..h.len() {
        assert!(h
            .truth(i)
            .contacts
            .iter()
            .all(|c| !c.touching && c.height_mm >= 9.99));
    }

    for (n, m) in [(2, multi2(&bench, 5)), (3, multi3(&wall, 5))] {
        let most = (0..m.len())
            .map(|i| m.truth(i).contacts.iter().filter(|c| c.touching).count())
            .max();
        assert_eq!(most, Some(n), "{}", m.name);
    }

    let f = fig4(&wall, 2);
    let mut overlapping = 0;
    for i in 0..f.len() {
        let tr = f.truth(i);
        let down: Vec<_> = tr.contacts.iter().filter(|c| c.touching).collect();
        if let [a, b] = down.as_slice() {
            let (Some(pa), Some(pb)) = (a.image, b.image) else {
                continue;
            };
            let half = |c: &ContactTruth| 8.0 * wall.intrinsics.fx / c.depth_mm;
            if (pa.0 - pb.0).abs() < half(a) + half(b) && (a.depth_mm - b.depth_mm).abs() > 250.0 {
                overlapping += 1;
            }
        }
    }
    assert!(
        overlapping > 100,
        "only {overlapping} frames of two overlapping fingers"
    );

    let d = demo(&bench, 1);
    assert_eq!(d.len(), 150);
    let most = (0..d.len())
        .map(|i| d.truth(i).contacts.iter().filter(|c| c.touching).count())
        .max();
    assert_eq!(most, Some(3));
}

#[test]
fn wall_workspace_is_in_view() {
    let rig = Rig::wall();
    assert!(rig.workspace.len() >= 4);
    for p in &rig.workspace {
        let (c, _) = rig
            .project_world([p[0], p[1], 0.0])
            .unwrap_or((f32::NAN, f32::NAN));
        assert!(
            (14.0..626.0).contains(&c),
            "workspace vertex {p:?} at column {c}"
        );
        let z = rig.camera_depth([p[0], p[1], 0.0]);
        assert!(
            z >= rig.depth_range_mm.0 && z <= rig.depth_range_mm.1,
            "vertex {p:?} at depth {z}"
        );
    }
}

/// Crossings of a two-sensor array pass through the overlap, and each
/// sensor sees the same hands with noise of its own.
#[test]
fn crossings_touch_through_an_overlap() {
    let array = SensorArray::two();
    let scenario = crossings(&array, 3, 1);
    let mut in_both = 0;
    for i in 0..scenario.len() {
        for c in scenario.truth(i).contacts.iter().filter(|c| c.touching) {
            let both = array
                .sensors
                .iter()
                .all(|r| r.workspace_contains(c.x_mm, c.y_mm));
            in_both += usize::from(both);
        }
    }
    assert!(in_both > 0);
    let seen = scenario.seen_by(&array.sensors[1], 1);
    assert_eq!(seen.scene(40), scenario.scene(40), "the same hands");
    assert_ne!(seen.seed, scenario.seed, "noise of its own");
}
