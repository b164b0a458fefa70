//! The reference path tracer against analytic answers and an independent renderer, and the
//! path classes of docs/design.md section 4 against the path tracer.

mod common;

use common::scene;
use wisp::film::Image;
use wisp::options::{LightSelection, Method};
use wisp::render::{render, render_with, RenderConfig, RenderOutput};
use wisp::scene::Scene;
use wisp::transport::classes::{ClassEstimator, PathClass};
use wisp::transport::estimator::Stateless;

fn pt(scene: &Scene, passes: u32, seed: u64) -> RenderOutput {
    let config = RenderConfig {
        method: Method::Pt,
        passes,
        seed,
        ..RenderConfig::default()
    };
    render(scene, &config).unwrap()
}

/// Image mean and its standard error per channel, from the render's two halves.
fn mean_and_error(out: &RenderOutput) -> ([f64; 3], [f64; 3]) {
    let se = out.accumulator.noise().unwrap().mean_standard_error;
    (out.image.mean(), se)
}

fn check_furnace(name: &str, albedo: f64) {
    let s = scene(name);
    let out = pt(&s, 64, 11);
    let expected = 1.0 / (1.0 - albedo);
    let (mean, se) = mean_and_error(&out);
    for c in 0..3 {
        let rel = (mean[c] - expected).abs() / expected;
        assert!(
            rel < 0.01,
            "{name}: channel {c} mean {} vs {expected}",
            mean[c]
        );
        assert!(
            (mean[c] - expected).abs() < 5.0 * se[c] + 1e-4 * expected,
            "{name}: channel {c} mean {} is {} standard errors from {expected}",
            mean[c],
            (mean[c] - expected).abs() / se[c]
        );
    }
    // Every pixel: within 1% plus six per-pixel standard errors, pooled over the image (the
    // furnace is homogeneous, so every pixel has the same variance).
    let (a, b) = out.accumulator.halves();
    let pooled_var = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(pa, pb)| ((*pa - *pb).length_squared() / 3.0) as f64 / 4.0)
        .sum::<f64>()
        / a.pixels.len() as f64;
    let bound = 0.01 * expected + 6.0 * pooled_var.sqrt();
    for (i, p) in out.image.pixels.iter().enumerate() {
        for c in 0..3 {
            let err = (p[c] as f64 - expected).abs();
            assert!(
                err < bound,
                "{name}: pixel {i} channel {c} = {} (bound {bound})",
                p[c]
            );
        }
    }
    assert_eq!(out.stats.nonfinite_samples, 0);
}

#[test]
fn furnace_half_albedo_gives_le_over_one_minus_a() {
    check_furnace("furnace", 0.5);
}

#[test]
fn furnace_albedo_point_nine_gives_le_over_one_minus_a() {
    check_furnace("furnace-0.9", 0.9);
}

#[test]
fn cornell_box_matches_mitsuba() {
    // Mitsuba 3's path tracer on exactly this scene, camera and resolution (error < 0.01%).
    const MITSUBA: [f64; 3] = [0.21253, 0.14861, 0.06149];
    let out = pt(&scene("cornell-box"), 64, 5);
    let (mean, se) = mean_and_error(&out);
    for c in 0..3 {
        let rel = (mean[c] - MITSUBA[c]).abs() / MITSUBA[c];
        assert!(
            rel < 0.005,
            "channel {c}: {} vs Mitsuba {}",
            mean[c],
            MITSUBA[c]
        );
        // The test is meaningful only if our own noise is well below the tolerance.
        assert!(
            se[c] / MITSUBA[c] < 0.0015,
            "channel {c}: standard error {}",
            se[c]
        );
    }
}

/// `sum (a - b)^2 / sum (var_a + var_b)` over pixels and channels: about 1 when two renders
/// agree within their noise.
fn difference_in_noise_units(x: &RenderOutput, y: &RenderOutput) -> f64 {
    let noise = |o: &RenderOutput| -> Vec<f64> {
        let (a, b) = o.accumulator.halves();
        a.pixels
            .iter()
            .zip(&b.pixels)
            .flat_map(|(p, q)| (0..3).map(move |c| ((p[c] - q[c]) as f64).powi(2) / 4.0))
            .collect()
    };
    let (vx, vy) = (noise(x), noise(y));
    let mut diff = 0.0;
    let mut var = 0.0;
    for (i, (p, q)) in x.image.pixels.iter().zip(&y.image.pixels).enumerate() {
        for c in 0..3 {
            diff += ((p[c] - q[c]) as f64).powi(2);
            var += vx[3 * i + c] + vy[3 * i + c];
        }
    }
    diff / var
}

/// The largest z-score over channels of the difference of two image means.
fn mean_z(x: &RenderOutput, y: &RenderOutput) -> f64 {
    let (mx, sx) = mean_and_error(x);
    let (my, sy) = mean_and_error(y);
    (0..3)
        .map(|c| (mx[c] - my[c]).abs() / (sx[c] * sx[c] + sy[c] * sy[c]).sqrt())
        .fold(0.0, f64::max)
}

#[test]
fn two_seeds_agree_within_their_noise() {
    let s = scene("cornell-box");
    let (a, b) = (pt(&s, 16, 100), pt(&s, 16, 200));
    let ratio = difference_in_noise_units(&a, &b);
    assert!(
        (0.85..1.15).contains(&ratio),
        "difference is {ratio} times the noise"
    );
    let z = mean_z(&a, &b);
    assert!(z < 5.0, "image means are {z} sigma apart");
    // A render that is wrong by 2% everywhere is told apart.
    let mut biased = pt(&s, 16, 200);
    for p in &mut biased.image.pixels {
        *p *= 1.02;
    }
    assert!(mean_z(&a, &biased) > 5.0, "a 2% bias goes unnoticed");
}

fn class_render(scene: &Scene, only: Option<PathClass>, passes: u32, seed: u64) -> RenderOutput {
    let config = RenderConfig {
        method: Method::Pt,
        passes,
        seed,
        ..RenderConfig::default()
    };
    render_with(scene, &config, &Stateless(ClassEstimator { only })).unwrap()
}

#[test]
fn path_classes_sum_to_the_path_tracer_on_the_caustic_scene() {
    let s = scene("cornell-caustic");
    let passes = 16;
    let classes = [
        PathClass::Emission,
        PathClass::Direct,
        PathClass::Indirect,
        PathClass::Caustic,
    ];
    // Each class rendered on its own (with the same seed, so they come from the same paths).
    let mut sum = Image::new(s.camera.width, s.camera.height);
    for class in classes {
        let out = class_render(&s, Some(class), passes, 3);
        let m = out.image.mean();
        assert!(
            m.iter().all(|&v| v > 0.0),
            "{class:?} contributes nothing: {m:?}"
        );
        for (p, q) in sum.pixels.iter_mut().zip(&out.image.pixels) {
            *p += *q;
        }
    }
    let all = class_render(&s, None, passes, 3);
    for (p, q) in sum.pixels.iter().zip(&all.image.pixels) {
        assert!((*p - *q).abs().max_element() <= 1e-4 * q.max_element().max(1.0));
    }
    // The sum agrees with the path tracer (independent seed) within the two noises.
    let reference = pt(&s, passes, 4);
    let ratio = difference_in_noise_units(&all, &reference);
    assert!(
        (0.8..1.25).contains(&ratio),
        "classes differ from pt by {ratio} noise units"
    );
    let z = mean_z(&all, &reference);
    assert!(
        z < 5.0,
        "image means of the classes and pt are {z} sigma apart"
    );
}

/// Next-event estimation through the light tree over the emitters (docs/design.md section 13)
/// renders the same image as picking them by power, within the noise, on the 1,000-light
/// ceiling: the tree's probabilities and the MIS weights of emission found by BSDF sampling
/// agree. The unit tests of `scene::emitter_tree` check the probabilities themselves exactly;
/// this one checks how the renderer uses them (area densities, MIS weights, the oriented
/// normal): pick probabilities 10% off for the far clusters' draws (most draws here) moved the
/// means 7 standard errors when planted.
#[test]
fn light_tree_and_power_selection_agree() {
    let s = common::scene_at("cornell-many-lights", 64);
    let run = |selection, seed| {
        let config = RenderConfig {
            method: Method::Pt,
            passes: 96,
            seed,
            light_selection: selection,
            ..RenderConfig::default()
        };
        render(&s, &config).unwrap()
    };
    let power = run(LightSelection::Power, 5);
    let tree = run(LightSelection::Tree, 6);
    let uses_tree = |o: &RenderOutput| o.stats.plan.as_ref().unwrap().emitter_tree;
    assert!(uses_tree(&tree) && !uses_tree(&power));
    let z = mean_z(&power, &tree);
    assert!(z < 4.0, "image means are {z} sigma apart");
    let ratio = difference_in_noise_units(&power, &tree);
    assert!(
        (0.8..1.2).contains(&ratio),
        "difference is {ratio} times the noise"
    );
}
