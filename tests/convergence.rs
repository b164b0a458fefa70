//! Error against time: per-pass records, the half-buffer estimate, and the reference checks.

mod common;

use common::{reference_image, scene_at, scene_dir};
use wisp::options::{Method, Normalize, VplOptions};
use wisp::render::{render, render_observed, RenderConfig};
use wisp::report::compare::{compare, CompareConfig, Row};
use wisp::report::convergence::Recorder;

/// Least-squares slope of `ln y` against `ln x`.
fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|&(x, y)| (x.ln(), y.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

#[test]
fn path_tracer_relmse_falls_as_one_over_time() {
    let scene = scene_at("cornell-box", 64);
    let reference = reference_image("cornell-box", 64);
    let config = RenderConfig {
        method: Method::Pt,
        passes: 160,
        seed: 2,
        ..RenderConfig::default()
    };
    let mut recorder = Recorder::new(Some(&reference));
    render_observed(&scene, &config, &mut recorder).unwrap();
    let curve = &recorder.records;
    assert_eq!(curve.len(), 160);
    // A decade of passes, 16 to 160; time is proportional to passes at a fixed cost per pass
    // (wall-clock seconds on a shared machine are too noisy for a slope).
    let points: Vec<(f64, f64)> = curve[15..]
        .iter()
        .map(|r| (r.passes as f64, r.reference.unwrap().relmse))
        .collect();
    let slope = log_log_slope(&points);
    assert!((-1.2..=-0.8).contains(&slope), "log-log slope {slope}");
    // The half-buffer estimate agrees with the true relMSE for an unbiased method (factor 2).
    let last = curve.last().unwrap();
    let ratio = last.relmse_estimate / last.reference.unwrap().relmse;
    assert!(
        (0.5..2.0).contains(&ratio),
        "estimate / true relMSE = {ratio}"
    );
    // Records are in order of passes and time.
    assert!(curve
        .windows(2)
        .all(|w| w[0].passes < w[1].passes && w[0].seconds <= w[1].seconds));
}

#[test]
fn target_error_stops_the_render() {
    let scene = scene_at("cornell-box", 32);
    let config = RenderConfig {
        method: Method::Pt,
        passes: 10_000,
        target_error: Some(0.02),
        ..RenderConfig::default()
    };
    let mut recorder = Recorder::new(None);
    let out = render_observed(&scene, &config, &mut recorder).unwrap();
    let curve = &recorder.records;
    let last = curve.last().unwrap();
    assert!(last.relmse_estimate < 0.02);
    assert!(out.stats.passes < 10_000);
    assert!(curve[curve.len() - 2].relmse_estimate >= 0.02);
    // Without an observer the loop stops at the same pass.
    assert_eq!(
        render(&scene, &config).unwrap().stats.passes,
        out.stats.passes
    );
}

#[test]
fn cli_writes_the_convergence_files_and_refuses_a_foreign_reference() {
    let dir = tempfile::tempdir().unwrap();
    let wisp = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_wisp"))
            .args(args)
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let box_ref = scene_dir("cornell-box")
        .join("reference.exr")
        .display()
        .to_string();
    let out = wisp(&[
        "render",
        "--method",
        "pt",
        "--passes",
        "3",
        "--reference",
        &box_ref,
        "-o",
        "a.exr",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["a.convergence.png", "a.convergence.svg"] {
        assert!(
            std::fs::metadata(dir.path().join(f)).unwrap().len() > 0,
            "{f}"
        );
    }
    // The final image's HDR-FLIP: printed, in the report, and its map beside the image, the
    // same as the library computes from the files (EXR round trips are exact).
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("HDR-FLIP"), "{stdout}");
    let map = image::open(dir.path().join("a.flip.png")).unwrap();
    assert_eq!((map.width(), map.height()), (256, 256));
    let flip = wisp::report::flip::hdr_flip(
        &wisp::film::Image::read_exr(std::path::Path::new(&box_ref)).unwrap(),
        &wisp::film::Image::read_exr(&dir.path().join("a.exr")).unwrap(),
        wisp::report::flip::DEFAULT_PPD,
    )
    .unwrap();
    let csv = std::fs::read_to_string(dir.path().join("a.convergence.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("a.report.json")).unwrap())
            .unwrap();
    assert_eq!(report["curve"].as_array().unwrap().len(), 3);
    assert_eq!(report["flip"]["mean"].as_f64().unwrap(), flip.mean);
    assert_eq!(
        report["flip"]["exposures"]["count"].as_u64().unwrap(),
        flip.exposures.unwrap().count as u64
    );
    // Three passes of the path tracer are visibly noisy, but nowhere near the maximum.
    assert!(flip.mean > 0.01 && flip.mean < 0.9, "{}", flip.mean);
    assert!(report["curve"][2]["reference"]["relmse"].as_f64().unwrap() > 0.0);
    // The closed box's reference has the same resolution but another camera: refused.
    let closed = scene_dir("cornell-closed")
        .join("reference.exr")
        .display()
        .to_string();
    let out = wisp(&[
        "render",
        "--passes",
        "1",
        "--reference",
        &closed,
        "-o",
        "b.exr",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("another camera"));
    assert!(!dir.path().join("b.exr").exists());
}

#[test]
fn compare_writes_plot_images_and_a_summary_that_tells_bias_apart() {
    let scene = scene_at("cornell-box", 32);
    let reference = reference_image("cornell-box", 32);
    let dir = tempfile::tempdir().unwrap();
    let config = CompareConfig {
        methods: vec![Method::Pt.into(), Method::WisPath.into()],
        base: RenderConfig {
            light_paths: 128,
            vpl: VplOptions {
                normalize: Normalize::None,
                ..Default::default()
            },
            ..RenderConfig::default()
        },
        seconds: 0.5,
        seeds: 3,
        target: None,
    };
    let summary = compare(&scene, &reference, &config, dir.path()).unwrap();
    for f in [
        "convergence.png",
        "convergence.svg",
        "images.png",
        "summary.md",
        "summary.json",
        "flip-pt.png",
        "flip-wis-path.png",
    ] {
        assert!(
            std::fs::metadata(dir.path().join(f)).unwrap().len() > 0,
            "{f}"
        );
    }
    let (pt, wis) = (&summary.rows[0], &summary.rows[1]);
    assert!(summary.rows.iter().all(|r| r.flip > 0.0 && r.flip < 1.0));
    let md = std::fs::read_to_string(dir.path().join("summary.md")).unwrap();
    assert!(md.contains("HDR-FLIP"), "{md}");
    // The page inlines the three images, two error maps, two FLIP maps and the plot, and
    // carries a button and a table row per picture and method.
    let page = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    assert_eq!(page.matches("data:image/png;base64,").count(), 8);
    assert_eq!(page.matches("class=\"pick\"").count(), 3);
    assert_eq!(page.matches("<tr>").count(), 3);
    // Unbiased: averaging seeds removes most of the error. Biased (unnormalised full-path WIS
    // on an open scene, +37%): it does not.
    let share = |r: &Row| r.bias_estimate.unwrap() / r.relmse_of_mean;
    assert!(share(pt) < 0.3, "pt bias share {}", share(pt));
    assert!(share(wis) > 0.5, "wis-path bias share {}", share(wis));
}

/// Per seed 1 to 4, the half-buffer relMSE estimate of a render with `config` over its true
/// relMSE against `reference`.
fn estimate_over_truth(
    scene: &wisp::scene::Scene,
    reference: &wisp::film::Image,
    config: &RenderConfig,
) -> Vec<f64> {
    (1..=4)
        .map(|seed| {
            let out = render(
                scene,
                &RenderConfig {
                    seed,
                    ..config.clone()
                },
            )
            .unwrap();
            let truth = wisp::report::metrics::errors(&out.image, reference).relmse;
            out.accumulator.relmse_estimate() / truth
        })
        .collect()
}

/// The half-buffer estimate (the relMSE predicted from the difference of the even and odd
/// passes) against the true relMSE, for the unbiased methods over several seeds: the
/// allocation, `--target-error` and the reports rely on it.
#[test]
fn the_half_buffer_estimate_matches_the_true_error_of_unbiased_methods() {
    let scene = scene_at("cornell-box", 64);
    let reference = reference_image("cornell-box", 64);
    let configs = [
        RenderConfig {
            method: Method::Pt,
            passes: 16,
            samples: 4,
            ..RenderConfig::default()
        },
        RenderConfig {
            method: Method::Pt,
            passes: 16,
            auto_allocate: true,
            sampler: wisp::options::Sampler::Independent,
            ..RenderConfig::default()
        },
    ];
    for config in configs {
        let what = format!("{} {:?}", config.method.name(), config.sampler);
        let ratios = estimate_over_truth(&scene, &reference, &config);
        let log_mean = ratios.iter().map(|r| r.ln()).sum::<f64>() / ratios.len() as f64;
        println!(
            "{what}: estimate / true relMSE {ratios:.3?}, geometric mean {:.3}",
            log_mean.exp()
        );
        assert!((0.8..1.25).contains(&log_mean.exp()), "{what}: {ratios:?}");
        assert!(
            ratios.iter().all(|r| (0.6..1.6).contains(r)),
            "{what}: {ratios:?}"
        );
    }
    // The unclamped VPL sum's corner spikes make the estimate low: it divides each pixel's
    // half difference by the pixel's own value squared, which a spike inflates, where the
    // true relMSE divides by the reference's. Documented (docs/performance.md; measured here 0.24 to 1.06
    // of the truth), and never an overestimate.
    let unclamped = VplOptions {
        clamp: None,
        ..VplOptions::default()
    };
    for (light_paths, oversample) in [(1024, 1), (256, 4)] {
        let vpl = RenderConfig {
            method: Method::Vpl,
            passes: 16,
            light_paths,
            samples: 4,
            vpl: VplOptions {
                oversample,
                ..unclamped.clone()
            },
            ..RenderConfig::default()
        };
        let ratios = estimate_over_truth(&scene, &reference, &vpl);
        println!("vpl unclamped, oversample {oversample}: estimate / true relMSE {ratios:.3?}");
        assert!(
            ratios.iter().all(|&r| (0.1..1.6).contains(&r)),
            "{ratios:?}"
        );
        assert!(
            ratios.iter().any(|&r| r < 0.8),
            "spikes no longer lower the estimate: {ratios:?}"
        );
    }
}
