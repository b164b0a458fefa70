//! Stiff cases of DESIGN.md section 9 (part of them): linearity in the emission, invariance
//! under scaling of the geometry, and a scene without emitters.

use std::path::Path;
use wisp::metrics::errors;
use wisp::render::{render, Method, RenderConfig, RenderOutput};
use wisp::scene::{load_scene, Scene};

const METHODS: [Method; 4] = [Method::Pt, Method::Vpl, Method::WisStep, Method::WisPath];

fn cornell(size: u32) -> Scene {
    let mut scene =
        load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box")).unwrap();
    scene.camera = scene.camera.with_resolution(size, size).unwrap();
    scene
}

fn run(scene: &Scene, method: Method, seed: u64) -> RenderOutput {
    let config = RenderConfig {
        method,
        passes: 2,
        light_paths: 128,
        seed,
        ..RenderConfig::default()
    };
    render(scene, &config).unwrap()
}

#[test]
fn images_are_linear_in_the_emission() {
    let base = cornell(24);
    for method in METHODS {
        let reference = run(&base, method, 4);
        for k in [1e-10f32, 1e10] {
            let mut scaled = base.clone();
            for m in &mut scaled.materials {
                m.emission *= k;
            }
            let out = run(&scaled, method, 4);
            let mut worst = 0.0f32;
            for (a, b) in out.image.pixels.iter().zip(&reference.image.pixels) {
                for c in 0..3 {
                    if b[c] > 0.0 {
                        worst = worst.max((a[c] / k - b[c]).abs() / b[c]);
                    } else {
                        assert_eq!(a[c], 0.0);
                    }
                }
            }
            assert!(
                worst < 1e-5,
                "{} with Le x {k}: relative difference {worst}",
                method.name()
            );
        }
    }
}

#[test]
fn scaled_geometry_renders_the_same_image() {
    let base = cornell(32);
    for method in METHODS {
        let a = run(&base, method, 6);
        let other_seed = run(&base, method, 7);
        let noise = errors(&other_seed.image, &a.image).relmse;
        for k in [1e-3f32, 1e4] {
            let mut scaled = base.clone();
            for p in &mut scaled.positions {
                *p *= k;
            }
            scaled.bounds_min *= k;
            scaled.bounds_max *= k;
            for area in &mut scaled.areas {
                *area *= k * k;
            }
            let c = &base.camera;
            scaled.camera = wisp::scene::Camera::new(
                c.position * k,
                (c.position + c.forward) * k,
                c.up,
                c.fov_degrees,
                c.width,
                c.height,
            )
            .unwrap();
            let b = run(&scaled, method, 6);
            let diff = errors(&b.image, &a.image).relmse;
            println!(
                "{} at scale {k}: relMSE {diff:.2e} against unscaled, {noise:.2e} between seeds",
                method.name()
            );
            // The same seed makes the same random decisions: only rounding differs, so the
            // images agree far better than two seeds do (no acne, no leaks at any scale).
            // Measured: 1e-10 to 1e-8; a single path that changed its way would add ~1e-4.
            assert!(
                diff < 1e-4 && diff < 1e-3 * noise,
                "{} at scale {k}: relMSE {diff} against the unscaled render, {noise} between seeds",
                method.name()
            );
        }
    }
}

#[test]
fn a_scene_without_emitters_is_black_with_a_warning() {
    let mut scene = cornell(16);
    for m in &mut scene.materials {
        m.emission = glam::Vec3::ZERO;
    }
    assert!(!scene.has_emitters());
    for method in METHODS {
        let out = run(&scene, method, 1);
        assert!(
            out.image.pixels.iter().all(|p| *p == glam::Vec3::ZERO),
            "{}",
            method.name()
        );
        assert!(
            out.stats.warnings.iter().any(|w| w.contains("no emitters")),
            "{}: {:?}",
            method.name(),
            out.stats.warnings
        );
    }
}
