//! The WIS weights of docs/design.md section 6 against hand-computed cases, and the boundedness of
//! single-step weighting (section 6.1).

mod common;

use glam::Vec3;
use std::f32::consts::PI;
use wisp::material::Material;
use wisp::options::{GatherModel, LightSelection};
use wisp::scene::{load_scene, Lights, Scene};
use wisp::transport::estimator::compensation;
use wisp::transport::estimator::gather::{gather, gather_with, GatherOptions, Scratch};
use wisp::transport::estimator::vpl::{clamp_distance2, Unweighted};
use wisp::transport::estimator::vsl::{inverse_square, Spherical};
use wisp::transport::estimator::wis_hybrid::HybridStep;
use wisp::transport::estimator::wis_path::FullPath;
use wisp::transport::estimator::wis_step::SingleStep;
use wisp::transport::estimator::Weighting;
use wisp::transport::receiver::Receiver;
use wisp::transport::vpl_set::{VplFields, VplSet};
use wisp::transport::Context;

/// Single-step weighting; its kNN settings matter only when it prepares a VPL set.
const STEP: SingleStep = SingleStep {
    knn: 16,
    boundary_probes: 0,
};
const PATH: FullPath = FullPath {
    model: GatherModel::RrConnect,
};
const PLAIN: Unweighted = Unweighted {
    clamp2: 0.0,
    bound: f32::INFINITY,
};

/// A scene with one far-away triangle (nothing occludes near the origin) and two Lambert
/// materials: 0 with albedo 0.5 (the receiver), 1 with albedo 0.8 (the VPLs).
fn open_scene() -> (tempfile::TempDir, Scene) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("scene.toml"),
        "mesh = \"s.obj\"\n[camera]\nposition = [0.0, 0.0, -5.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 1.0, 0.0]\nfov = 40.0\nwidth = 4\nheight = 4\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("s.mtl"),
        "newmtl receiver\nKd 0.5 0.5 0.5\nnewmtl vpl\nKd 0.8 0.8 0.8\nnewmtl light\nKd 0 0 0\nKe 1 1 1\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("s.obj"),
        "mtllib s.mtl\nusemtl receiver\nv 100 100 100\nv 101 100 100\nv 100 101 100\nf 1 2 3\nusemtl vpl\nv 200 100 100\nv 201 100 100\nv 200 101 100\nf 4 5 6\nusemtl light\nv 300 100 100\nv 301 100 100\nv 300 101 100\nf 7 8 9\n",
    )
    .unwrap();
    let scene = load_scene(dir.path()).unwrap();
    (dir, scene)
}

/// What a [`Context`] borrows: the scene's Embree BVH and its lights.
struct Built {
    accel: Box<dyn wisp::accel::Accel>,
    lights: Lights,
}

impl Built {
    fn new(scene: &Scene) -> Built {
        Built {
            accel: wisp::accel::build(wisp::accel::BackendKind::default(), &scene.soup(), 1)
                .unwrap(),
            lights: Lights::new(scene, LightSelection::Auto),
        }
    }

    fn context<'a>(&'a self, scene: &'a Scene) -> Context<'a> {
        Context {
            scene,
            accel: self.accel.as_ref(),
            lights: &self.lights,
        }
    }
}

/// The crease scene's white Lambert material: its index and BSDF.
fn white(scene: &Scene) -> (usize, Material) {
    let i = scene
        .materials
        .iter()
        .position(|m| m.name == "white")
        .unwrap();
    (i, scene.materials[i].bsdf.clone())
}

fn vpl_set(
    positions: &[Vec3],
    normals: &[Vec3],
    powers: &[Vec3],
    areas: &[f32],
    ratios: &[f64],
) -> VplSet {
    let mut set = VplSet::new(
        7,
        VplFields {
            w_in: false,
            ratio: true,
            area: true,
            ..VplFields::default()
        },
    );
    set.position = positions.to_vec();
    set.normal = normals.to_vec();
    set.target = positions
        .iter()
        .zip(normals)
        .map(|(&p, &n)| wisp::geometry::offset_ray_origin(p, n, n))
        .collect();
    set.power = powers.to_vec();
    set.material = vec![1; positions.len()];
    set.bounce = vec![2; positions.len()];
    set.area = areas.to_vec();
    set.ratio = ratios.to_vec();
    set
}

#[test]
fn two_vpls_by_hand() {
    let (_dir, scene) = open_scene();
    let built = Built::new(&scene);
    let ctx = built.context(&scene);
    // x at the origin facing +z; a right above it, b at (1, 0, 1); both facing x.
    let (phi_a, phi_b) = (Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.5, 0.5, 0.5));
    let (area_a, area_b) = (0.3f32, 0.7f32);
    let (rho_a, rho_b) = (2.0f64, 5.0f64);
    let set = vpl_set(
        &[Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0)],
        &[-Vec3::Z, -Vec3::Z],
        &[phi_a, phi_b],
        &[area_a, area_b],
        &[rho_a, rho_b],
    );
    let bsdf = scene.materials[0].bsdf.clone();
    let x = Receiver::new(Vec3::ZERO, Vec3::Z, Vec3::Z, Vec3::Z, &bsdf);
    let mut scratch = Scratch::default();
    let mut counters = wisp::stats::Counters::default();

    // a: d2 = 1, both cosines 1, G = 1. b: d2 = 2, both cosines 1/sqrt2, G = 1/4.
    let f = |kd: f32| kd / PI;
    let expected_sum = f(0.5) * f(0.8) * (phi_a * 1.0 + phi_b * 0.25);
    // D1 terms: pdf_x J A/k with pdf_x = cos_x/pi and J = cos_y/d2: a: 1/pi, b: 1/(4 pi).
    let expected_d1 = (1.0 / PI * area_a + 1.0 / (4.0 * PI) * area_b) as f64;
    // D2 terms: t_k * rho / N_L with t_k = pdf_x J: a: 1/pi, b: 1/(4 pi); N_L = 7.
    let expected_d2 = (rho_a / std::f64::consts::PI + rho_b / (4.0 * std::f64::consts::PI)) / 7.0;

    let step = gather(
        &ctx,
        &set,
        0..set.len(),
        &x,
        &STEP,
        &mut scratch,
        &mut counters,
    );
    assert!(
        (step.sum - expected_sum).abs().max_element() < 1e-6,
        "{} vs {expected_sum}",
        step.sum
    );
    assert!(
        (step.density - expected_d1).abs() < 1e-6 * expected_d1,
        "{} vs {expected_d1}",
        step.density
    );
    assert_eq!(step.rays, 2);
    let path = gather(
        &ctx,
        &set,
        0..set.len(),
        &x,
        &PATH,
        &mut scratch,
        &mut counters,
    );
    assert!(
        (path.density - expected_d2).abs() < 1e-6 * expected_d2,
        "{} vs {expected_d2}",
        path.density
    );
    assert_eq!(path.sum, step.sum);

    // Clamping at 1.5: a's d2 = 1 becomes 2.25, b's d2 = 2 becomes 2.25 (G uses cosines too).
    let clamped = gather(
        &ctx,
        &set,
        0..set.len(),
        &x,
        &Unweighted {
            clamp2: 2.25,
            bound: f32::INFINITY,
        },
        &mut scratch,
        &mut counters,
    );
    let expected_clamped = f(0.5) * f(0.8) * (phi_a / 2.25 + phi_b * 0.5 / 2.25);
    assert!((clamped.sum - expected_clamped).abs().max_element() < 1e-6);

    // pbrt's bound b = 0.5 on G: a's G = 1 becomes 0.5, b's 1/4 stays.
    let bounded = gather(
        &ctx,
        &set,
        0..set.len(),
        &x,
        &Unweighted {
            clamp2: 0.0,
            bound: 0.5,
        },
        &mut scratch,
        &mut counters,
    );
    let expected_bounded = f(0.5) * f(0.8) * (phi_a * 0.5 + phi_b * 0.25);
    assert!((bounded.sum - expected_bounded).abs().max_element() < 1e-6);

    // The hybrid split at b = 0.5: the bounded parts min(G, b) are plain, the excess (a's
    // G - b = 0.5; none of b's) is weighted, over wis-step's denominator.
    let hybrid = HybridStep {
        step: STEP,
        bound0: 0.5,
    };
    let options = GatherOptions {
        split: hybrid.split(0),
        roulette: None,
    };
    let split = gather_with(
        &ctx,
        &set,
        0..set.len(),
        &x,
        &hybrid,
        options,
        &mut scratch,
        &mut counters,
    );
    let expected_singular = f(0.5) * f(0.8) * phi_a * 0.5;
    assert!((split.plain - expected_bounded).abs().max_element() < 1e-6);
    assert!((split.sum - expected_singular).abs().max_element() < 1e-6);
    assert!((split.plain + split.sum - expected_sum).abs().max_element() < 1e-6);
    assert!((split.density - expected_d1).abs() < 1e-6 * expected_d1);
    // The bound grows as the square root of the passes: at pass 3 it is 1 and a is plain.
    assert_eq!(hybrid.split(3), Some(1.0));

    // Spherical lights of radius^2 0.5 (stored in `area`): a at d^2 = 1 gets
    // 2 / (1 + sqrt(1/2)) instead of 1/d^2 = 1; b at d^2 = 2 gets 2 / (2 (1 + sqrt(3/4))).
    let mut spheres = set.clone();
    spheres.area = vec![0.5, 0.5];
    let vsl = gather(
        &ctx,
        &spheres,
        0..spheres.len(),
        &x,
        &Spherical { knn: 16 },
        &mut scratch,
        &mut counters,
    );
    let (ga, gb) = (
        2.0 / (1.0 + 0.5f32.sqrt()),
        0.5 * 2.0 / (2.0 * (1.0 + 0.75f32.sqrt())),
    );
    let expected_vsl = f(0.5) * f(0.8) * (phi_a * ga + phi_b * gb);
    assert!(
        (vsl.sum - expected_vsl).abs().max_element() < 1e-5,
        "{}",
        vsl.sum
    );

    // A VPL behind x, or facing away from it, is culled before any ray.
    let culled = vpl_set(
        &[Vec3::new(0.0, 0.0, -1.0), Vec3::new(0.0, 0.0, 1.0)],
        &[Vec3::Z, Vec3::Z],
        &[phi_a, phi_a],
        &[1.0, 1.0],
        &[1.0, 1.0],
    );
    let g = gather(
        &ctx,
        &culled,
        0..culled.len(),
        &x,
        &STEP,
        &mut scratch,
        &mut counters,
    );
    assert_eq!((g.rays, g.sum, g.density), (0, Vec3::ZERO, 0.0));
}

#[test]
fn single_step_weighting_is_bounded_however_close_the_vpls() {
    let (_dir, scene) = open_scene();
    let built = Built::new(&scene);
    let ctx = built.context(&scene);
    let bsdf = scene.materials[0].bsdf.clone();
    let Material::Lambert(receiver) = &bsdf else {
        unreachable!()
    };
    let x = Receiver::new(
        Vec3::new(0.25, -0.5, 0.125),
        Vec3::Z,
        Vec3::Z,
        Vec3::new(0.3, 0.1, 1.0).normalize(),
        &bsdf,
    );
    let mut rng = wisp::sampling::Rng::new(9, 0, 0, wisp::sampling::Purpose::Test);
    let mut scratch = Scratch::default();
    let mut counters = wisp::stats::Counters::default();
    for trial in 0..200 {
        let n = 2 + trial % 40;
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        let mut powers = Vec::new();
        let mut areas = Vec::new();
        for k in 0..n {
            // Distances from 1e-6 to 10, directions above x, VPLs facing x.
            let dist = 10f32.powf(-6.0 + 7.0 * rng.uniform());
            let w = wisp::sampling::cosine_hemisphere(rng.uniform2());
            let y = x.p + w * dist;
            let facing = (-w + 0.5 * wisp::sampling::uniform_sphere(rng.uniform2())).normalize();
            let normal = if facing.dot(-w) > 0.05 { facing } else { -w };
            positions.push(y);
            normals.push(normal);
            powers.push(
                Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 10f32.powi(k as i32 % 5),
            );
            areas.push(10f32.powf(-3.0 + 4.0 * rng.uniform()));
        }
        let set = vpl_set(&positions, &normals, &powers, &areas, &vec![1.0; n]);
        let g = gather(
            &ctx,
            &set,
            0..set.len(),
            &x,
            &STEP,
            &mut scratch,
            &mut counters,
        );
        assert!(g.density > 0.0);
        let estimate = g.sum / g.density as f32;
        // c_y / (g1 A_y / k) = Kd_x * f_y Phi_y k / A_y: the estimate is a convex combination.
        let local: Vec<Vec3> = (0..n)
            .map(|i| receiver.kd * (0.8 / PI) * powers[i] / areas[i])
            .collect();
        for c in 0..3 {
            let lo = local.iter().map(|v| v[c]).fold(f32::INFINITY, f32::min);
            let hi = local.iter().map(|v| v[c]).fold(0.0, f32::max);
            assert!(
                estimate[c] >= lo * (1.0 - 1e-4) && estimate[c] <= hi * (1.0 + 1e-4),
                "trial {trial} channel {c}: {} outside [{lo}, {hi}]",
                estimate[c]
            );
        }
    }
}

/// The crease of `scenes/stiff/crease` (floor `y = 0` facing +y, wall `z = 0` facing +z, both
/// Lambert 0.8): a receiver on the wall and one VPL on the floor, each `delta / sqrt 2` from
/// the crease line, so `|x - y| = delta` and both cosines are `1/sqrt 2`. From `delta = 1e-6` to
/// `0.1` the shadow ray must not be stopped by either plane, the unweighted contribution must
/// follow `1/delta^2` (and the clamped one its clamped formula), and both WIS estimates must
/// not depend on `delta` at all: `c_y / D` is distance-free (docs/design.md 6.1).
#[test]
fn vpls_a_micron_from_the_receiver_across_a_crease() {
    let mut scene = common::scene("stiff/crease");
    // Rotated off the axes, so that points on the planes are not exactly representable and an
    // origin without its offset lies on either side of its own surface.
    let rotation = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, 0.7, 0.2);
    for p in &mut scene.positions {
        *p = rotation * *p;
    }
    for n in &mut scene.normals {
        *n = rotation * *n;
    }
    scene.bounds_min = scene.positions.iter().fold(Vec3::MAX, |a, &p| a.min(p));
    scene.bounds_max = scene.positions.iter().fold(Vec3::MIN, |a, &p| a.max(p));
    let scene = scene;
    let built = Built::new(&scene);
    let ctx = built.context(&scene);
    let (white, bsdf) = white(&scene);
    let Material::Lambert(lambert) = &bsdf else {
        unreachable!()
    };
    let kd = lambert.kd.x;
    let f = kd / PI;
    let diag = (scene.bounds_max - scene.bounds_min).length();
    let clamp = 0.01f32;
    let clamp2 = clamp_distance2(Some(clamp), diag);
    let (phi, area_over_k, ratio, light_paths) = (Vec3::new(1.0, 2.0, 0.5), 1e-3f32, 0.25, 7);
    let mut scratch = Scratch::default();
    let mut counters = wisp::stats::Counters::default();
    let mut step_estimates = Vec::new();
    let mut path_estimates = Vec::new();
    for e in 0..=5 {
        let delta = 10f32.powi(-6 + e);
        let h = delta / 2f32.sqrt();
        let x = Receiver::new(
            rotation * Vec3::new(0.1, h, 0.0),
            rotation * Vec3::Z,
            rotation * Vec3::Z,
            rotation * Vec3::new(0.0, 0.3, 1.0).normalize(),
            &bsdf,
        );
        let n_y = rotation * Vec3::Y;
        let mut set = vpl_set(
            &[rotation * Vec3::new(0.1, 0.0, h)],
            &[n_y],
            &[phi],
            &[area_over_k],
            &[ratio],
        );
        set.material = vec![white as u32];
        set.light_paths = light_paths;
        let run = |weighting: &dyn Weighting, scratch: &mut Scratch, counters: &mut _| {
            gather(&ctx, &set, 0..set.len(), &x, weighting, scratch, counters)
        };
        let plain = run(&PLAIN, &mut scratch, &mut counters);
        // The geometry as the f32 points give it (rotation rounds them by ~1e-8, which is 1%
        // of delta = 1e-6).
        let d = set.position[0] - x.p;
        let dist2 = d.length_squared();
        let w = d / dist2.sqrt();
        let cosines = x.n.dot(w) * -n_y.dot(w);
        assert_eq!(plain.rays, 1, "delta {delta}: culled");
        let expected = f * f * phi * cosines / dist2;
        assert!(
            ((plain.sum - expected) / expected).abs().max_element() < 1e-4,
            "delta {delta}: unweighted {} against 1/d^2's {expected} (occluded by the crease?)",
            plain.sum
        );
        let clamped = run(
            &Unweighted {
                clamp2,
                bound: f32::INFINITY,
            },
            &mut scratch,
            &mut counters,
        );
        let expected_clamped = f * f * phi * cosines / dist2.max(clamp2);
        assert!(
            ((clamped.sum - expected_clamped) / expected_clamped)
                .abs()
                .max_element()
                < 1e-4,
            "delta {delta}: clamped {} against {expected_clamped}",
            clamped.sum
        );
        let step = run(&STEP, &mut scratch, &mut counters);
        step_estimates.push(step.sum / step.density as f32);
        let path = run(&PATH, &mut scratch, &mut counters);
        path_estimates.push(path.sum / path.density as f32);
    }
    // c_y / (pdf_x J A/k) = kd_x f_y Phi / (A/k), and c_y / (t_k r / N_L) = kd_x f_y Phi N_L / r.
    let step_expected = kd * f * phi / area_over_k;
    let path_expected = kd * f * phi * light_paths as f32 / ratio as f32;
    for (estimates, expected, name) in [
        (&step_estimates, step_expected, "wis-step"),
        (&path_estimates, path_expected, "wis-path"),
    ] {
        for (e, v) in estimates.iter().enumerate() {
            assert!(
                ((*v - expected) / expected).abs().max_element() < 1e-4,
                "{name} at delta 1e{}: {v} against the distance-free {expected}",
                e as i32 - 6
            );
        }
    }
}

/// `Omega / (pi r^2)` of a virtual spherical light: `1/d^2` far away (and for `r = 0`), at most
/// `2 / r^2` inside the sphere, continuous at its surface; outside it between `1/d^2` and
/// `2/d^2` (a sphere's solid angle is at least its projected disk's `pi r^2 / d^2`).
#[test]
fn spherical_lights_are_bounded_and_point_lights_far_away() {
    let r2 = 1e-4f32;
    assert_eq!(inverse_square(4.0, 0.0), 0.25);
    assert!((inverse_square(1e4, r2) * 1e4 - 1.0).abs() < 1e-6);
    assert_eq!(inverse_square(1e-12, r2), 2.0 / r2);
    assert!((inverse_square(r2 * (1.0 + 1e-6), r2) - 2.0 / r2).abs() < 1e-2 * 2.0 / r2);
    for k in 0..100 {
        let d2 = 10f32.powf(-8.0 + 0.1 * k as f32);
        let g = inverse_square(d2, r2);
        assert!(
            g.is_finite() && g <= 2.0 / r2 * (1.0 + 1e-6),
            "d^2 {d2}: {g}"
        );
        if d2 > r2 {
            assert!(g >= 1.0 / d2 * (1.0 - 1e-6), "d^2 {d2}: {g} below 1/d^2");
            assert!(g <= 2.0 / d2 * (1.0 + 1e-6), "d^2 {d2}: {g} above 2/d^2");
        }
    }
}

/// Shadow-ray roulette is unbiased: over many gathers of the same receiver, the mean of the
/// roulette's sums and denominators matches the full gather within their standard error, and
/// it leaves rays out.
#[test]
fn shadow_ray_roulette_keeps_the_mean() {
    let (_dir, scene) = open_scene();
    let built = Built::new(&scene);
    let ctx = built.context(&scene);
    let bsdf = scene.materials[0].bsdf.clone();
    let x = Receiver::new(Vec3::ZERO, Vec3::Z, Vec3::Z, Vec3::Z, &bsdf);
    let mut rng = wisp::sampling::Rng::new(5, 0, 0, wisp::sampling::Purpose::Test);
    // 64 VPLs whose powers span four decades, so that most fall below the threshold.
    let n = 64;
    let positions: Vec<Vec3> = (0..n)
        .map(|i| Vec3::new((i % 8) as f32 - 3.5, (i / 8) as f32 - 3.5, 2.0))
        .collect();
    let powers: Vec<Vec3> = (0..n)
        .map(|i| Vec3::splat(10f32.powi(-(i as i32 % 5))))
        .collect();
    let set = vpl_set(
        &positions,
        &vec![-Vec3::Z; n],
        &powers,
        &vec![0.1; n],
        &vec![1.0; n],
    );
    let mut scratch = Scratch::default();
    let mut counters = wisp::stats::Counters::default();
    let full = gather(&ctx, &set, 0..n, &x, &STEP, &mut scratch, &mut counters);
    let trials = 4000;
    let (mut sum, mut sum2, mut dens, mut rays) = (0.0f64, 0.0f64, 0.0f64, 0u64);
    for _ in 0..trials {
        let options = GatherOptions {
            split: None,
            roulette: Some((0.5, &mut rng)),
        };
        let g = gather_with(
            &ctx,
            &set,
            0..n,
            &x,
            &STEP,
            options,
            &mut scratch,
            &mut counters,
        );
        sum += g.sum.x as f64;
        sum2 += (g.sum.x as f64).powi(2);
        dens += g.density;
        rays += g.rays;
    }
    let mean = sum / trials as f64;
    let sd = ((sum2 / trials as f64 - mean * mean).max(0.0) / trials as f64).sqrt();
    let truth = full.sum.x as f64;
    assert!(
        (mean - truth).abs() < 4.5 * sd + 1e-9 * truth,
        "roulette mean {mean} against {truth} (standard error {sd})"
    );
    // Each denominator term is small against the whole: its mean is close to the full one.
    assert!((dens / trials as f64 - full.density).abs() < 0.05 * full.density);
    assert!(rays < trials as u64 * full.rays, "no ray was left out");
    assert!(counters.roulette_skipped > 0);
}

/// Kollig-Keller compensation samples, checked by hand on the crease: a receiver on the wall
/// near the floor. A Lambert BSDF sample weighs `Kd` (`f cos / pdf`), so every hit must carry
/// `Kd (1 - b/G)` with `G = cos_x cos_y / d^2` from the hit itself, lie within the bound's reach
/// `sqrt(cos_x / b)` and have `G > b`; with a bound at the scale of the distance to the floor
/// some samples must hit.
#[test]
fn compensation_samples_carry_the_clipped_share() {
    let scene = common::scene("stiff/crease");
    let built = Built::new(&scene);
    let ctx = built.context(&scene);
    let (_, bsdf) = white(&scene);
    let Material::Lambert(lambert) = &bsdf else {
        unreachable!()
    };
    let h = 0.01f32;
    let x = Receiver::new(
        Vec3::new(0.1, h, 0.0),
        Vec3::Z,
        Vec3::Z,
        Vec3::new(0.0, 0.3, 1.0).normalize(),
        &bsdf,
    );
    // A floor point at distance d = h / sin(elevation) has G = cos_x sin^3 / h^2: a bound of
    // 0.05 / h^2 is exceeded by the steep samples only.
    let bound = 0.05 / (h * h);
    let mut worker = wisp::transport::Worker::new(wisp::sampling::Rng::new(
        3,
        0,
        0,
        wisp::sampling::Purpose::Test,
    ));
    let mut hits = 0;
    for _ in 0..2000 {
        let Some(hit) = compensation::sample(&ctx, &x, bound, &mut worker) else {
            continue;
        };
        hits += 1;
        let d = hit.x.p - x.p;
        let w = d.normalize();
        let cos_x = x.n.dot(w);
        let g = cos_x * hit.x.n.dot(w).abs() / d.length_squared();
        assert!(g > bound, "G {g} not above the bound {bound}");
        assert!(
            d.length() <= (cos_x / bound).sqrt() * 1.001,
            "hit beyond the reach"
        );
        let expected = lambert.kd * (1.0 - bound / g);
        assert!(
            (hit.weight - expected).abs().max_element() < 1e-4 * lambert.kd.x,
            "{} against {expected}",
            hit.weight
        );
        assert!((hit.wo + w).length() < 1e-4);
    }
    assert!(hits > 20, "{hits} compensation hits of 2000 samples");
    assert_eq!(worker.counters.rays.compensation, 2000);
}

/// `vsl` at a glossy receiver: each connection draws one direction in the sphere's cone, so the
/// mean over many draws is the integral of `f_x cos_x f_y cos_y Phi / (pi r^2)` over the cone
/// (computed here by quadrature), not the integrand at the centre direction times `Omega`.
#[test]
fn spherical_lights_integrate_a_glossy_receiver_over_the_cone() {
    let (_dir, scene) = open_scene();
    let built = Built::new(&scene);
    let ctx = built.context(&scene);
    // N copies of one VPL above x (each copy's index gives it its own draw), radius^2 0.1 at
    // distance 1: a cone of half-angle 18.4 degrees.
    let n = 20000;
    let (y, r2, phi) = (Vec3::new(0.0, 0.0, 1.0), 0.1f32, Vec3::ONE);
    let set = vpl_set(
        &vec![y; n],
        &vec![-Vec3::Z; n],
        &vec![phi; n],
        &vec![r2; n],
        &vec![1.0; n],
    );
    let phong = Material::Phong(wisp::material::phong::Phong {
        kd: Vec3::ZERO,
        ks: Vec3::splat(0.5),
        exponent: 20.0,
    });
    let wo = Vec3::new(0.3, 0.0, 1.0).normalize();
    let x = Receiver::new(Vec3::ZERO, Vec3::Z, Vec3::Z, wo, &phong);
    let mut scratch = Scratch::default();
    let mut counters = wisp::stats::Counters::default();
    let sphere = Spherical { knn: 16 };
    let draws: Vec<f64> = (0..n)
        .map(|i| {
            let g = gather(
                &ctx,
                &set,
                i..i + 1,
                &x,
                &sphere,
                &mut scratch,
                &mut counters,
            );
            g.sum.x as f64
        })
        .collect();
    let (mean, se) = common::mean_and_standard_error(&draws);

    // Quadrature over the cone around +z: cos from cos_max to 1, phi around.
    let cos_max = (1.0 - r2 as f64).sqrt();
    let (steps_c, steps_p) = (400, 400);
    let mut integral = 0.0f64;
    for a in 0..steps_c {
        let cos = cos_max + (1.0 - cos_max) * (a as f64 + 0.5) / steps_c as f64;
        let sin = (1.0 - cos * cos).sqrt();
        for b in 0..steps_p {
            let p = std::f64::consts::TAU * (b as f64 + 0.5) / steps_p as f64;
            let w = Vec3::new((sin * p.cos()) as f32, (sin * p.sin()) as f32, cos as f32);
            let f_x = phong.eval(Vec3::Z, w, wo).x as f64;
            // f_y = 0.8 / pi; cos_y = cos for a VPL facing straight down.
            integral += f_x * cos * (0.8 / std::f64::consts::PI) * cos;
        }
    }
    let d_omega = (1.0 - cos_max) * std::f64::consts::TAU / (steps_c * steps_p) as f64;
    let expected = integral * d_omega * phi.x as f64 / (std::f64::consts::PI * r2 as f64);
    let centre = {
        let f_x = phong.eval(Vec3::Z, Vec3::Z, wo).x as f64;
        f_x * (0.8 / std::f64::consts::PI) * phi.x as f64 * inverse_square(1.0, r2) as f64
    };
    println!("cone mean {mean:.5e} (se {se:.1e}), quadrature {expected:.5e}, centre {centre:.5e}");
    assert!((mean - expected).abs() < 4.0 * se, "{mean} vs {expected}");
    // The highlight is off the centre direction: evaluating there alone would be far off.
    assert!((centre - expected).abs() > 10.0 * se);
}
