//! Stiff cases of docs/design.md section 9: every method finite on every scene (the stiff scenes of
//! `scenes/stiff/` included), linearity in the emission, invariance under scaling of the
//! geometry, a scene without emitters, and one check per stiff scene of what it must give.
//! The furnaces are in `tests/furnace.rs`; VPLs 1e-6 from receivers at a crease in
//! `tests/weights.rs`.

mod common;

use common::{scene_at, Run};
use wisp::options::{GatherModel, Method, Normalize, VplOptions};
use wisp::render::{render, RenderConfig, RenderOutput};
use wisp::report::metrics::errors;
use wisp::scene::{load_scene, Scene};

const METHODS: [Method; 4] = [Method::Pt, Method::Vpl, Method::WisStep, Method::WisPath];

fn stiff(name: &str, size: u32) -> Scene {
    scene_at(&format!("stiff/{name}"), size)
}

/// Every method and every option that changes the arithmetic.
fn every_configuration() -> Vec<(String, Method, VplOptions)> {
    let base = VplOptions::default();
    let mut out = vec![
        ("pt".to_string(), Method::Pt, base.clone()),
        ("ao".into(), Method::Ao, base.clone()),
        ("normals".into(), Method::Normals, base.clone()),
        ("vpl".into(), Method::Vpl, base.clone()),
        (
            "vpl --clamp 0.01".into(),
            Method::Vpl,
            VplOptions {
                clamp: Some(0.01),
                ..base.clone()
            },
        ),
    ];
    for normalize in [Normalize::None, Normalize::Escape, Normalize::Object] {
        out.push((
            format!("wis-step --normalize {normalize:?}"),
            Method::WisStep,
            VplOptions {
                normalize,
                ..base.clone()
            },
        ));
    }
    // The peers' spike remedies (docs/design.md section 12). A small bound makes the
    // compensation reach far and recurse often, the hardest case for its depth cap.
    out.push((
        "vpl --glimit 10 --compensate --shadow-roulette 0.5".into(),
        Method::Vpl,
        VplOptions {
            glimit: Some(10.0),
            compensate: true,
            shadow_roulette: Some(0.5),
            ..base.clone()
        },
    ));
    out.push(("vsl".into(), Method::Vsl, base.clone()));
    out.push(("wis-hybrid".into(), Method::WisHybrid, base.clone()));
    out.push((
        "wis-hybrid --oversample 4 --shadow-roulette 0.5".into(),
        Method::WisHybrid,
        VplOptions {
            oversample: 4,
            shadow_roulette: Some(0.5),
            ..base.clone()
        },
    ));
    out.push((
        "wis-step --boundary-probes 0".into(),
        Method::WisStep,
        VplOptions {
            boundary_probes: 0,
            ..base.clone()
        },
    ));
    for model in [
        GatherModel::RrConnect,
        GatherModel::ContinueOccluded,
        GatherModel::NoRr,
    ] {
        for normalize in [Normalize::Escape, Normalize::Object] {
            out.push((
                format!("wis-path --gather-model {model:?} --normalize {normalize:?}"),
                Method::WisPath,
                VplOptions {
                    gather_model: model,
                    normalize,
                    ..base.clone()
                },
            ));
        }
    }
    out
}

fn cornell(size: u32) -> Scene {
    scene_at("cornell-box", size)
}

fn run(scene: &Scene, method: Method, seed: u64) -> RenderOutput {
    Run::new(method, 2, 128).seed(seed).render(scene)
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

#[test]
fn every_method_is_finite_on_every_scene() {
    let configurations = every_configuration();
    let mut renders = 0;
    let dirs = common::shipped_scenes(true);
    for dir in &dirs {
        let mut scene = load_scene(dir).unwrap();
        scene.camera = scene.camera.with_resolution(8, 8).unwrap();
        for (label, method, vpl) in &configurations {
            let config = RenderConfig {
                method: *method,
                passes: 1,
                light_paths: 32,
                seed: 3,
                vpl: vpl.clone(),
                ..RenderConfig::default()
            };
            let out = render(&scene, &config).unwrap();
            let what = format!("{} with {label}", dir.display());
            assert!(
                out.image
                    .pixels
                    .iter()
                    .all(|p| p.is_finite() && p.min_element() >= 0.0),
                "{what}: a pixel is negative or not finite"
            );
            let s = &out.stats;
            assert_eq!(s.nonfinite_samples, 0, "{what}: non-finite samples");
            // Guards that would mean lost precision, not a legitimate edge case.
            assert_eq!(s.guards.nonfinite_weight, 0, "{what}: {:?}", s.guards);
            assert_eq!(s.guards.nonfinite_ratio, 0, "{what}: {:?}", s.guards);
            // D = 0 under VPL light happens only where the method cannot weight the light at
            // all, and the render says so: no-rr walks never reach a point light.
            let unweightable = vpl.gather_model == GatherModel::NoRr
                && *method == Method::WisPath
                && !scene.point_lights.is_empty();
            if unweightable {
                assert!(s.warnings.iter().any(|w| w.contains("no-rr")), "{what}");
            } else {
                assert_eq!(s.guards.zero_denominator, 0, "{what}: {:?}", s.guards);
            }
            if s.guards.total() > 0 {
                println!("{what}: guards {:?}", s.guards);
            }
            renders += 1;
        }
    }
    assert_eq!(renders, dirs.len() * configurations.len());
}

#[test]
fn a_light_facing_away_from_everything_gives_a_black_image() {
    let scene = stiff("light-away", 16);
    for method in METHODS {
        let out = run(&scene, method, 2);
        assert!(
            out.image.pixels.iter().all(|p| *p == glam::Vec3::ZERO),
            "{}",
            method.name()
        );
        if method.uses_vpls() {
            assert_eq!(out.stats.vpls_per_pass, 0.0, "{}", method.name());
            assert!(
                out.stats
                    .warnings
                    .iter()
                    .any(|w| w.contains("VPLs per pass")),
                "{:?}",
                out.stats.warnings
            );
        }
    }
}

#[test]
fn albedo_zero_reflects_nothing() {
    // Every pixel that does not see the light is exactly 0; the light's pixels are the same
    // for every method (the same camera jitter, emission only).
    let scene = stiff("black", 32);
    let images: Vec<_> = METHODS.iter().map(|&m| run(&scene, m, 5).image).collect();
    let lit = images[0]
        .pixels
        .iter()
        .filter(|p| **p != glam::Vec3::ZERO)
        .count();
    assert!(
        lit > 0 && lit < images[0].pixels.len() / 10,
        "{lit} pixels see the light"
    );
    for (method, image) in METHODS.iter().zip(&images) {
        assert!(
            image.pixels == images[0].pixels,
            "{} differs from pt on a scene that reflects nothing",
            method.name()
        );
    }
    // A black furnace: emission only, exactly Le in every pixel.
    let furnace = stiff("furnace-black", 8);
    for method in METHODS {
        let out = run(&furnace, method, 5);
        assert!(
            out.image.pixels.iter().all(|p| *p == glam::Vec3::ONE),
            "{}: a black furnace must be exactly Le",
            method.name()
        );
    }
}

#[test]
fn degenerate_triangles_are_dropped_counted_and_change_nothing() {
    let scene = stiff("degenerate", 32);
    assert_eq!(
        (
            scene.skipped.degenerate,
            scene.skipped.sliver,
            scene.skipped.duplicate
        ),
        (3, 2, 4)
    );
    let mut clean = common::scene("cornell-empty");
    clean.camera = scene.camera.clone();
    assert_eq!(scene.triangle_count(), clean.triangle_count());
    for method in METHODS {
        let a = run(&scene, method, 9);
        let b = run(&clean, method, 9);
        assert!(
            a.image.pixels == b.image.pixels,
            "{}: dropped triangles changed the image",
            method.name()
        );
        assert_eq!(a.stats.skipped_sliver_triangles, 2);
        assert_eq!(a.stats.skipped_duplicate_triangles, 4);
        // The image does not depend on them: a note at load time, not a warning.
        assert!(
            !a.stats.warnings.iter().any(|w| w.contains("sliver")),
            "{:?}",
            a.stats.warnings
        );
    }
    for what in ["3 zero-area", "2 sliver", "4 duplicate"] {
        assert!(
            scene.notes.iter().any(|n| n.contains(what)),
            "{what}: {:?}",
            scene.notes
        );
    }
}

#[test]
fn grazing_cameras_show_no_acne() {
    // 0.01 mm above the floor, looking along it: the floor is lit directly everywhere, so a
    // floor pixel that is exactly black would be a shadow ray stopped by its own surface.
    let scene = stiff("grazing", 32);
    for method in METHODS {
        let out = run(&scene, method, 4);
        let w = out.image.width as usize;
        let floor_rows = out.image.pixels.len() / w / 2 + 2;
        let black = out.image.pixels[floor_rows * w..]
            .iter()
            .filter(|p| p.max_element() == 0.0)
            .count();
        assert_eq!(black, 0, "{}: {black} black floor pixels", method.name());
    }
    // Exactly in the plane of the floor, and looking straight down onto it from 1e-4 mm.
    use glam::Vec3;
    for (position, look_at, up) in [
        (
            Vec3::new(278.0, 0.0, 20.0),
            Vec3::new(278.0, 0.0, 559.2),
            Vec3::Y,
        ),
        (
            Vec3::new(278.0, 1e-4, 280.0),
            Vec3::new(278.0, 0.0, 280.0),
            Vec3::Z,
        ),
    ] {
        let mut s = scene.clone();
        s.camera = wisp::scene::Camera::new(position, look_at, up, 60.0, 16, 16).unwrap();
        for method in METHODS {
            let out = run(&s, method, 4);
            assert!(out.image.pixels.iter().all(|p| p.is_finite()));
            assert_eq!(out.stats.nonfinite_samples, 0);
        }
    }
}

/// The mean of the rows below the middle (floor and blocks, away from the light).
fn lower_half_mean(image: &wisp::film::Image) -> [f64; 3] {
    let w = image.width as usize;
    let rows = &image.pixels[image.pixels.len() / w / 2 * w..];
    let mut sum = [0.0f64; 3];
    for p in rows {
        for c in 0..3 {
            sum[c] += p[c] as f64;
        }
    }
    sum.map(|x| x / rows.len() as f64)
}

#[test]
fn a_tiny_light_of_the_same_power_lights_the_room_alike() {
    // 1e-6 of the box's area, Le ~ 1.6e5: the floor and blocks receive (almost) what the full
    // light gives them; only penumbrae differ. `pt` is compared with the Cornell box's
    // reference, `wis-step` with itself on the Cornell box (its missing-mass bias is the
    // box's, not the light's).
    let size = 32;
    let reference = common::reference_image("cornell-box", size);
    let cornell = scene_at("cornell-box", size);
    let scene = stiff("tiny-light", size);
    for method in [Method::Pt, Method::WisStep] {
        let config = RenderConfig {
            method,
            passes: 64,
            light_paths: 256,
            seed: 12,
            ..RenderConfig::default()
        };
        let expected = match method {
            Method::Pt => lower_half_mean(&reference),
            _ => lower_half_mean(&render(&cornell, &config).unwrap().image),
        };
        let got = lower_half_mean(&render(&scene, &config).unwrap().image);
        for c in 0..3 {
            let rel = (got[c] - expected[c]) / expected[c];
            println!("{} channel {c}: {:+.2}%", method.name(), 100.0 * rel);
            assert!(
                rel.abs() < 0.03,
                "{} channel {c}: lower half {} against {}",
                method.name(),
                got[c],
                expected[c]
            );
        }
    }
}

#[test]
fn material_guards_count_what_they_drop() {
    use glam::{Vec2, Vec3};
    use wisp::material::{Lambert, Material, Phong};
    use wisp::stats::Guards;
    let mut guards = Guards::default();
    let phong = |exponent| {
        Material::Phong(Phong {
            kd: Vec3::splat(0.1),
            ks: Vec3::splat(0.85),
            exponent,
        })
    };
    // A direction that is not finite (what a degenerate frame upstream would hand over) gives
    // no sample, and the guard says so; a Lambert sample does not depend on `wo` at all, and a
    // non-finite normal gives none.
    assert!(phong(1e6)
        .sample(Vec3::Z, Vec3::NAN, Vec2::new(0.3, 0.6), 0.9, &mut guards)
        .is_none());
    assert_eq!(guards.zero_pdf, 1, "{guards:?}");
    let lambert = Material::Lambert(Lambert {
        kd: Vec3::splat(0.5),
    });
    assert!(lambert
        .sample(Vec3::NAN, Vec3::Z, Vec2::new(0.3, 0.6), 0.2, &mut guards)
        .is_none());
    // Exponents from 1 to beyond 1e6, grazing to normal incidence, random numbers at their
    // extremes: every sample is finite, or dropped and counted.
    let largest_below_one = 1.0 - f32::EPSILON / 2.0;
    let mut samples = 0;
    for exponent in [1.0, 50.0, 1e4, 1e6, 1e12, 1e30] {
        for cos_o in [1.0f32, 0.5, 1e-3, 1e-7, 0.0] {
            let wo = Vec3::new((1.0 - cos_o * cos_o).sqrt(), 0.0, cos_o);
            for ux in [0.0, 0.5, largest_below_one] {
                for uy in [0.0, 0.25, largest_below_one] {
                    for u_lobe in [0.0, 0.3, largest_below_one] {
                        let m = phong(exponent);
                        if let Some(s) =
                            m.sample(Vec3::Z, wo, Vec2::new(ux, uy), u_lobe, &mut guards)
                        {
                            assert!(s.wi.is_finite() && s.weight.is_finite() && s.pdf > 0.0);
                            let (f, pdf) = (m.eval(Vec3::Z, s.wi, wo), m.pdf(Vec3::Z, s.wi, wo));
                            assert!(f.is_finite() && pdf.is_finite(), "n {exponent}: {f} {pdf}");
                            samples += 1;
                        }
                    }
                }
            }
        }
    }
    println!("{samples} finite samples, guards {guards:?}");
    assert!(samples > 500);
}

/// The warning that light misses the scene compares the VPLs with the light paths the passes
/// actually shot: where the automatic allocation shoots far fewer than `light_paths`, a lit
/// scene does not set it off (it did on the Cornell box at 16 x 16), while `light-away` still
/// does.
#[test]
fn the_missed_light_warning_counts_the_light_paths_shot() {
    let has_warning = |out: &RenderOutput| {
        out.stats
            .warnings
            .iter()
            .any(|w| w.contains("VPLs per pass"))
    };
    let config = RenderConfig {
        auto_allocate: true,
        ..Run::new(Method::Vpl, 4, 16384).config()
    };
    let lit = render(&cornell(16), &config).unwrap();
    assert!(
        lit.stats.vpls_per_pass < 0.1 * 16384.0,
        "the allocation shot {} VPLs per pass: the case is not exercised",
        lit.stats.vpls_per_pass
    );
    assert!(!has_warning(&lit), "{:?}", lit.stats.warnings);
    let away = render(&stiff("light-away", 16), &config).unwrap();
    assert!(has_warning(&away), "{:?}", away.stats.warnings);
}
