//! The Embree wrapper against hand-computed hits.
#![cfg(feature = "embree")]

use glam::Vec3;
use wisp::accel::embree::Device;
use wisp::accel::{Accel, Ray};

/// One triangle in the plane z = 1: (0,0,1), (1,0,1), (0,1,1); a second one at z = 3.
fn two_triangles() -> wisp::accel::embree::CommittedScene {
    let device = Device::new("threads=1").unwrap();
    let mut scene = device.new_scene().unwrap();
    let positions = [
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::new(0.0, 1.0, 1.0),
    ];
    scene.add_triangle_mesh(&positions, &[[0, 1, 2]]).unwrap();
    let far: Vec<Vec3> = positions
        .iter()
        .map(|p| *p + Vec3::new(0.0, 0.0, 2.0))
        .collect();
    scene.add_triangle_mesh(&far, &[[0, 1, 2]]).unwrap();
    scene.commit().unwrap()
}

#[test]
fn closest_hit_distance_barycentrics_and_id() {
    let scene = two_triangles();
    let hit = scene
        .intersect(&Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z, f32::INFINITY))
        .expect("the ray hits the near triangle");
    assert!((hit.t - 1.0).abs() < 1e-6);
    assert_eq!(hit.prim, 0);
    // (0.25, 0.5) = (1-u-v) v0 + u v1 + v v2 with v1 = (1,0), v2 = (0,1).
    assert!((hit.u - 0.25).abs() < 1e-6 && (hit.v - 0.5).abs() < 1e-6);

    // With the near triangle excluded by tnear, the far one (global index 1) is found.
    let mut ray = Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z * 2.0, f32::INFINITY);
    ray.tnear = 0.75;
    let hit = scene.intersect(&ray).unwrap();
    assert_eq!(hit.prim, 1);
    assert!(
        (hit.t - 1.5).abs() < 1e-6,
        "t is in units of the unnormalised direction"
    );
}

#[test]
fn geometric_normal_follows_the_winding() {
    let scene = two_triangles();
    let h = scene
        .closest_hit(&Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z, f32::INFINITY))
        .unwrap();
    // (v1 - v0) x (v2 - v0) = (1,0,0) x (0,1,0) = +z, whichever side the ray comes from.
    assert!((h.ng - Vec3::Z).length() < 1e-6, "{}", h.ng);
    let back = scene
        .closest_hit(&Ray::new(
            Vec3::new(0.25, 0.5, 2.0),
            -Vec3::Z,
            f32::INFINITY,
        ))
        .unwrap();
    assert!((back.ng - Vec3::Z).length() < 1e-6);
}

#[test]
fn misses() {
    let scene = two_triangles();
    assert!(scene
        .intersect(&Ray::new(Vec3::new(0.8, 0.8, 0.0), Vec3::Z, f32::INFINITY))
        .is_none());
    assert!(scene
        .intersect(&Ray::new(Vec3::new(0.2, 0.2, 0.0), -Vec3::Z, f32::INFINITY))
        .is_none());
    assert!(scene
        .intersect(&Ray::new(Vec3::new(0.2, 0.2, 0.0), Vec3::Z, 0.5))
        .is_none());
}

#[test]
fn occlusion_true_and_false() {
    let scene = two_triangles();
    let o = Vec3::new(0.2, 0.2, 0.0);
    assert!(scene.occluded(&Ray::new(o, Vec3::Z, 2.0)));
    assert!(!scene.occluded(&Ray::new(o, Vec3::Z, 0.9)));
    assert!(!scene.occluded(&Ray::new(Vec3::new(0.9, 0.9, 0.0), Vec3::Z, 10.0)));
}

#[test]
fn batches_agree_ray_for_ray_with_single_calls() {
    let scene = two_triangles();
    let mut rng = wisp::sampling::Rng::new(1, 0, 0, wisp::sampling::Purpose::Test);
    let origin = Vec3::new(0.3, 0.3, -1.0);
    let rays: Vec<Ray> = (0..1000)
        .map(|_| {
            let target = Vec3::new(rng.uniform() * 1.4 - 0.2, rng.uniform() * 1.4 - 0.2, 0.0)
                + Vec3::Z * (rng.uniform() * 4.0);
            Ray::new(origin, target - origin, 1.0)
        })
        .collect();
    let single: Vec<bool> = rays.iter().map(|r| scene.occluded(r)).collect();
    assert!(single.iter().any(|&b| b) && single.iter().any(|&b| !b));

    let mut stream = rays.clone();
    scene.occluded_batch(&mut stream);
    let streamed: Vec<bool> = stream.iter().map(Ray::is_occluded).collect();
    assert_eq!(streamed, single);

    let hits: Vec<_> = rays.iter().map(|r| scene.intersect(r)).collect();
    let mut packed_hits = vec![None; rays.len()];
    for (chunk, out) in rays.chunks(16).zip(packed_hits.chunks_mut(16)) {
        scene.intersect16(chunk, out);
    }
    assert_eq!(packed_hits, hits);

    let mut packets = rays.clone();
    for chunk in packets.chunks_mut(16) {
        scene.occluded16(chunk);
    }
    let packed: Vec<bool> = packets.iter().map(Ray::is_occluded).collect();
    assert_eq!(packed, single);
    scene.check().unwrap();
}

#[test]
fn bad_geometry_is_an_error_not_a_crash() {
    let device = Device::new("threads=1").unwrap();
    let mut scene = device.new_scene().unwrap();
    let err = scene
        .add_triangle_mesh(&[Vec3::ZERO, Vec3::X, Vec3::Y], &[[0, 1, 7]])
        .unwrap_err();
    assert!(err.to_string().contains("out of range"), "{err}");
}

#[test]
fn bad_device_config_reports_an_embree_error() {
    let err = Device::new("threads=one")
        .err()
        .expect("Embree rejects a malformed config");
    assert!(err.to_string().contains("Embree"), "{err}");
}

#[test]
fn committed_scene_is_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<wisp::accel::embree::CommittedScene>();
}
