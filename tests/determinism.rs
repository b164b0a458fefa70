//! Renders are bit-identical for any thread count and any tile order; different seeds give
//! independent noise.

mod common;

use common::scene_at;
use wisp::film::Image;
use wisp::options::{GatherMode, GatherModel, Method, Normalize, TileOrder, VplOptions};
use wisp::render::tiles::tiles;
use wisp::render::{render, RenderConfig};
use wisp::scene::Scene;

fn config(method: Method, threads: usize, seed: u64) -> RenderConfig {
    RenderConfig {
        method,
        passes: 2,
        light_paths: 64,
        seed,
        threads,
        ..RenderConfig::default()
    }
}

fn cornell(size: u32) -> Scene {
    scene_at("cornell-box", size)
}

#[test]
fn one_two_and_four_threads_are_bit_identical() {
    let scene = cornell(256);
    let a = render(&scene, &config(Method::Pt, 1, 7)).unwrap();
    let b = render(&scene, &config(Method::Pt, 2, 7)).unwrap();
    let c = render(&scene, &config(Method::Pt, 4, 7)).unwrap();
    assert!(a.image.pixels == b.image.pixels, "1 and 2 threads differ");
    assert!(a.image.pixels == c.image.pixels, "1 and 4 threads differ");
    assert_eq!(a.stats.rays, b.stats.rays);
    let other = render(&scene, &config(Method::Pt, 2, 8)).unwrap();
    let differing = a
        .image
        .pixels
        .iter()
        .zip(&other.image.pixels)
        .filter(|(x, y)| x != y)
        .count();
    assert!(
        differing > a.image.pixels.len() / 2,
        "seeds 7 and 8 agree on too many pixels"
    );
}

#[test]
fn every_method_is_bit_identical_for_one_two_and_four_threads() {
    let scene = cornell(48);
    let interleaved = |threads| RenderConfig {
        samples: 4,
        ..config(Method::WisStep, threads, 3)
    };
    let a = render(&scene, &interleaved(1)).unwrap();
    let b = render(&scene, &interleaved(2)).unwrap();
    assert!(a.image.pixels == b.image.pixels, "4 samples per pass");
    // Every method, and the options that add per-pass work of their own (resampling, the
    // missing-mass normalisations, the gather models, the clamp, the automatic allocation, the
    // spike remedies).
    let with = |method, vpl: VplOptions| RenderConfig {
        vpl,
        ..config(method, 1, 3)
    };
    let d = VplOptions::default;
    let configs = [
        config(Method::Pt, 1, 3),
        RenderConfig {
            auto_allocate: true,
            passes: 5,
            ..config(Method::Pt, 1, 3)
        },
        config(Method::Vpl, 1, 3),
        with(
            Method::Vpl,
            VplOptions {
                clamp: Some(0.01),
                ..d()
            },
        ),
        with(
            Method::Vpl,
            VplOptions {
                oversample: 8,
                ..d()
            },
        ),
        config(Method::WisStep, 1, 3),
        with(
            Method::WisStep,
            VplOptions {
                normalize: Normalize::Object,
                ..d()
            },
        ),
        with(
            Method::WisStep,
            VplOptions {
                normalize: Normalize::None,
                boundary_probes: 0,
                ..d()
            },
        ),
        config(Method::WisPath, 1, 3),
        with(
            Method::WisPath,
            VplOptions {
                gather_model: GatherModel::ContinueOccluded,
                normalize: Normalize::Object,
                ..d()
            },
        ),
        with(
            Method::WisPath,
            VplOptions {
                gather_model: GatherModel::NoRr,
                ..d()
            },
        ),
        // The spike remedies: compensation's recursion and roulette's draws come from the
        // pixel's stream, the hybrid's split from the pass.
        with(
            Method::Vpl,
            VplOptions {
                glimit: Some(30.0),
                compensate: true,
                shadow_roulette: Some(0.5),
                ..d()
            },
        ),
        config(Method::Vsl, 1, 3),
        config(Method::WisHybrid, 1, 3),
        // The light tree: built in parallel, drawn from the pixel's stream.
        with(
            Method::Vpl,
            VplOptions {
                gather: GatherMode::Tree,
                glimit: Some(30.0),
                compensate: true,
                ..d()
            },
        ),
        with(
            Method::WisStep,
            VplOptions {
                gather: GatherMode::Tree,
                ..d()
            },
        ),
        config(Method::Ao, 1, 3),
        config(Method::Normals, 1, 3),
    ];
    for c in configs {
        let what = format!("{} {:?}", c.method.name(), c.vpl);
        let a = render(&scene, &c).unwrap();
        for threads in [2, 4] {
            let b = render(
                &scene,
                &RenderConfig {
                    threads,
                    ..c.clone()
                },
            )
            .unwrap();
            assert!(
                a.image.pixels == b.image.pixels,
                "{what}: 1 and {threads} threads differ"
            );
            assert_eq!(a.stats.rays, b.stats.rays, "{what}");
        }
    }
}

#[test]
fn every_tile_order_gives_the_same_image() {
    // 72 x 40 pixels: partial tiles at the right and bottom edges.
    let mut scene = cornell(8);
    scene.camera = scene.camera.with_resolution(72, 40).unwrap();
    for method in [Method::Pt, Method::Vpl, Method::WisStep, Method::WisPath] {
        let base = render(&scene, &config(method, 3, 5)).unwrap();
        for order in [TileOrder::CenterOut, TileOrder::Shuffled] {
            let out = render(
                &scene,
                &RenderConfig {
                    tile_order: order,
                    ..config(method, 3, 5)
                },
            )
            .unwrap();
            assert!(
                out.image.pixels == base.image.pixels,
                "{} with tiles {order:?} differs from scanline order",
                method.name()
            );
        }
    }
}

#[test]
fn tile_orders_are_permutations() {
    let (w, h) = (72, 40);
    let scanline: Vec<(u32, u32)> = (0..h / 16 + 1)
        .flat_map(|ty| (0..w / 16 + 1).map(move |tx| (tx * 16, ty * 16)))
        .collect();
    assert_eq!(tiles(TileOrder::Scanline, w, h, 3), scanline);
    for order in [TileOrder::CenterOut, TileOrder::Shuffled] {
        let mut tiles = tiles(order, w, h, 3);
        assert_ne!(tiles, scanline, "{order:?} left the order unchanged");
        tiles.sort_by_key(|&(x, y)| (y, x));
        assert_eq!(tiles, scanline, "{order:?} is not a permutation");
    }
}

/// Ranks of `v` (0-based, ties averaged).
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        for &k in &order[i..=j] {
            r[k] = (i + j) as f64 / 2.0;
        }
        i = j + 1;
    }
    r
}

/// Spearman rank correlation of the noise of `a` and `b` (channel 0): of `a - a0` and `b - b0`,
/// where `a0` and `b0` are renders of the same settings as `a` and `b` with unrelated seeds.
/// Differences of two independent renders are symmetric about zero in every pixel, so
/// independent noise gives 0 +- 1/sqrt(pixels); errors against a reference do not, since
/// pixels whose samples are skewed (mostly dark, a few bright) err below the mean in every
/// render alike (their rank correlation measured 0.01 to 0.15 between unrelated seeds). Ranks,
/// because path-traced noise is heavy-tailed: one firefly would dominate a Pearson correlation.
fn noise_correlation(a: &Image, a0: &Image, b: &Image, b0: &Image) -> f64 {
    let (ea, eb): (Vec<f64>, Vec<f64>) = a
        .pixels
        .iter()
        .zip(&a0.pixels)
        .zip(b.pixels.iter().zip(&b0.pixels))
        .map(|((p, p0), (q, q0))| ((p.x - p0.x) as f64, (q.x - q0.x) as f64))
        .filter(|&(x, y)| x != 0.0 || y != 0.0)
        .unzip();
    let (ra, rb) = (ranks(&ea), ranks(&eb));
    let n = ra.len() as f64;
    let m = (n - 1.0) / 2.0;
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - m) * (y - m)).sum();
    let va: f64 = ra.iter().map(|x| (x - m).powi(2)).sum();
    let vb: f64 = rb.iter().map(|y| (y - m).powi(2)).sum();
    cov / (va * vb).sqrt()
}

#[test]
fn different_seeds_give_independent_noise() {
    // Independent noise has a rank correlation of 0 +- 1/sqrt(pixels) = 0.03 over 32 x 32
    // pixels (see `noise_correlation`). Seeds whose streams overlapped (seed s's pass 1 equal to
    // seed s+1's pass 0, say) would share half their samples: 0.25.
    let size = 32;
    let scene = cornell(size);
    let run = |seed| render(&scene, &config(Method::Pt, 0, seed)).unwrap().image;
    // Seeds unrelated to every seed tested, for the other halves of the differences.
    let unrelated = |k: u64| run(0x5eed_0000_0000 + k);
    let bound = 4.0 / (size as f64);
    for (k, (s1, s2)) in [(1, 2), (0, 1 << 32), (7, 7 + (1 << 20))]
        .into_iter()
        .enumerate()
    {
        let k = 2 * k as u64;
        let rho = noise_correlation(&run(s1), &unrelated(k), &run(s2), &unrelated(k + 1));
        println!("seeds {s1} and {s2}: noise correlation {rho:.4}");
        assert!(
            rho.abs() < bound,
            "seeds {s1} and {s2}: noise correlates by {rho}"
        );
    }
    // The check itself sees shared samples: one pass against two, the first in common, gives
    // cov(p, (p + q)/2) / sqrt(var(p - p0) var((p + q)/2 - (p0 + q0)/2)) = 1/sqrt(8) = 0.35.
    let one_pass = |seed| {
        let config = RenderConfig {
            passes: 1,
            ..config(Method::Pt, 0, seed)
        };
        render(&scene, &config).unwrap().image
    };
    let rho = noise_correlation(
        &one_pass(1),
        &one_pass(0x5eed_1000_0000),
        &run(1),
        &unrelated(99),
    );
    println!("a shared pass: noise correlation {rho:.4}");
    assert!(rho > 0.25, "a shared pass shows as {rho}");
}

/// Bitterli's public scenes (textures, microfacet lobes, masks, an environment map, shading
/// normals, `max_depth`) render finite and bit-identical for one and two threads, and a
/// second seed changes them.
#[test]
fn the_bitterli_scenes_are_finite_and_bit_identical_for_any_thread_count() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes");
    for file in [
        "bitterli-cornell-box/scene.xml",
        "bitterli-veach-bidir/scene.xml",
        "bitterli-veach-ajar/scene.xml",
        "bitterli-living-room/scene_v3.xml",
    ] {
        let mut scene =
            wisp::scene::load_scene(&dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e:#}"));
        scene.camera = scene.camera.with_resolution(48, 32).unwrap();
        let a = render(&scene, &config(Method::Pt, 1, 7)).unwrap();
        let b = render(&scene, &config(Method::Pt, 2, 7)).unwrap();
        assert!(
            a.image.pixels == b.image.pixels,
            "{file}: 1 and 2 threads differ"
        );
        assert!(
            a.image.pixels.iter().all(|p| p.is_finite()),
            "{file}: a non-finite pixel"
        );
        assert_eq!(a.stats.nonfinite_samples, 0, "{file}");
        assert!(
            a.image.pixels.iter().any(|p| p.max_element() > 0.0),
            "{file}: black"
        );
        let c = render(&scene, &config(Method::Pt, 2, 8)).unwrap();
        assert!(
            a.image.pixels != c.image.pixels,
            "{file}: the seed changes nothing"
        );
    }
}
