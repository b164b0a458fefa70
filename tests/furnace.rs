//! White furnaces (docs/design.md section 9): a closed cube whose every face emits `Le = 1` and has
//! Lambert albedo `a`, so every pixel equals `Le / (1 - a)`. Roulette continues with `q = a`,
//! so the 0.999 furnace has paths of 1000 bounces on average: it fails if the path cap
//! truncates them (the old cap of 1024 lost 36% of its light).
//!
//! Budgets are stated per test. A furnace is homogeneous, so a few pixels measure the mean as
//! well as many would: the budget goes into light paths and passes, not pixels. The noise of
//! every estimate comes from the spread of its independent passes, and each test asserts that
//! this noise is small enough for the tolerance to mean something.

mod common;

use common::{mean_and_standard_error as mean_and_error, scene_at, Run};
use wisp::options::{Method, Normalize, VplOptions};
use wisp::render::RenderOutput;

struct Budget {
    size: u32,
    passes: u32,
    light_paths: u32,
}

fn run(dir: &str, method: Method, normalize: Normalize, budget: &Budget) -> RenderOutput {
    let vpl = VplOptions {
        normalize,
        ..VplOptions::default()
    };
    Run::new(method, budget.passes, budget.light_paths)
        .seed(2026)
        .vpl(vpl)
        .render(&scene_at(dir, budget.size))
}

/// Checks `out` against `Le / (1 - a)` (channel 0: the furnace is grey).
///
/// The raw image mean must be within four standard errors (from the spread of the passes) plus
/// 0.2% for the ratio estimators' O(1/N) bias. The tolerance is checked on the count-conditioned
/// estimate: each VPL carries the same power in a furnace (`q = a` makes every throughput
/// factor 1) and every bounce lands with the same distribution (uniform, by the furnace
/// property), so the VPL part's expectation given the pass's VPL count `K` is proportional to
/// `K`, and `E[K] = N_L / (1 - a)` exactly. Scaling each pass's VPL part by `E[K] / K` removes the
/// noise of the path lengths (a geometric number of VPLs per light path, relative spread ~1)
/// and keeps every error the methods could make in their weights and densities. It would also
/// make up for paths cut short (fewer VPLs, scaled up), so truncation is left to the raw mean
/// and the cap counter: with the old cap of 1024 the 0.999 furnace fails both (38 and 246
/// standard errors for `vpl` and `pt`, measured). The
/// conditioned standard error must be below a quarter of the tolerance, so a bias of the
/// tolerance's size would be four standard errors and could not hide in the noise.
fn check(label: &str, out: &RenderOutput, albedo: f64, light_paths: u32, tolerance: f64) {
    let expected = 1.0 / (1.0 - albedo);
    let passes = &out.stats.pass_means;
    let raw: Vec<f64> = passes.iter().map(|m| m.total()[0]).collect();
    let conditioned: Vec<f64> = passes
        .iter()
        .map(|m| {
            let scale = if m.vpls > 0 {
                light_paths as f64 / (1.0 - albedo) / m.vpls as f64
            } else {
                1.0
            };
            m.plain[0] + m.weighted[0] * scale
        })
        .collect();
    let (_, se_raw) = mean_and_error(&raw);
    let (mean, se) = mean_and_error(&conditioned);
    let image_mean = out.stats.image_mean[0];
    let rel = (mean - expected) / expected;
    println!(
        "{label}: image {image_mean:.4} ({:+.3}%, standard error {:.3}%), conditioned {mean:.4} \
         ({:+.3}%, standard error {:.3}%), expected {expected}, {:.1} s",
        100.0 * (image_mean - expected) / expected,
        100.0 * se_raw / expected,
        100.0 * rel,
        100.0 * se / expected,
        out.stats.phases.get("render").copied().unwrap_or(0.0)
    );
    assert!(
        (image_mean - expected).abs() < 4.0 * se_raw + 0.002 * expected,
        "{label}: image mean {image_mean} is {:.1} standard errors from {expected}",
        (image_mean - expected).abs() / se_raw
    );
    assert!(
        se < 0.25 * tolerance * expected,
        "{label}: the budget is too small: standard error {se} against a tolerance of {}",
        tolerance * expected
    );
    assert!(
        rel.abs() < tolerance && (mean - expected).abs() < 4.0 * se + 0.002 * expected,
        "{label}: {mean} is {:.3}% ({:.1} standard errors) from {expected}",
        100.0 * rel,
        (mean - expected).abs() / se
    );
    assert!(out.image.pixels.iter().all(|p| p.is_finite()));
    assert_eq!(out.stats.nonfinite_samples, 0, "{label}");
    assert_eq!(out.stats.depth_cap_hits, 0, "{label}: paths were truncated");
}

#[test]
fn vpl_and_single_step_weighting_give_le_over_one_minus_a() {
    let budget = Budget {
        size: 8,
        passes: 64,
        light_paths: 1024,
    };
    for (dir, albedo) in [("furnace", 0.5), ("furnace-0.9", 0.9)] {
        for method in [Method::Vpl, Method::WisStep] {
            let out = run(dir, method, Normalize::None, &budget);
            let label = format!("{dir} {}", method.name());
            check(&label, &out, albedo, budget.light_paths, 0.01);
        }
    }
}

#[test]
fn the_path_tracer_does_not_truncate_the_0999_furnace() {
    let budget = Budget {
        size: 4,
        passes: 4000,
        light_paths: 0,
    };
    let out = run("stiff/furnace-0.999", Method::Pt, Normalize::None, &budget);
    check("furnace-0.999 pt", &out, 0.999, 0, 0.02);
}

#[test]
fn vpl_methods_do_not_truncate_the_0999_furnace() {
    // The unclamped sum's variance is infinite at the cube's edges (`G` grows as 1/d^2 where two
    // faces meet): with 2 x 2 pixels a single short connection moved a pass's mean by 13%, and
    // the conditioned standard error estimated from the passes came out at 0.59%, 0.62% and
    // 1.38% for three draws at 16 to 64 passes; with 8 x 8 pixels, 0.52% at 16. So the tolerance
    // is 3% (standard error below 0.75%): the truncation this test is for cost 36% (the old cap
    // of 1024 bounces).
    let budget = Budget {
        size: 8,
        passes: 16,
        light_paths: 64,
    };
    for method in [Method::Vpl, Method::WisStep] {
        let out = run("stiff/furnace-0.999", method, Normalize::None, &budget);
        let label = format!("furnace-0.999 {}", method.name());
        check(&label, &out, 0.999, budget.light_paths, 0.03);
    }
}

/// The count-conditioned mean of the VPL part and its standard error (see [`check`]).
fn vpl_part(out: &RenderOutput, albedo: f64, light_paths: u32) -> (f64, f64) {
    let values: Vec<f64> = out
        .stats
        .pass_means
        .iter()
        .map(|m| m.weighted[0] * light_paths as f64 / (1.0 - albedo) / m.vpls as f64)
        .collect();
    mean_and_error(&values)
}

/// Full-path weighting misses the mass of gathering walks whose light connection lands on the
/// face of their last vertex (coplanar: no shooting path makes it, docs/design.md 6.2a), so
/// `E[D2] = m < 1` and the VPL part is too bright by `1/m`. The test predicts that bias from the
/// measured mean of `D2` and checks it, then checks that `--normalize object` removes most of it.
#[test]
fn full_path_weighting_misses_the_mass_its_denominator_predicts() {
    let albedo = 0.9;
    let budget = Budget {
        size: 8,
        passes: 64,
        light_paths: 1024,
    };
    // The VPL part of the truth: L - Le - L_direct = Le a^2 / (1 - a).
    let truth = albedo * albedo / (1.0 - albedo);
    let raw = run("furnace-0.9", Method::WisPath, Normalize::None, &budget);
    let m = raw.stats.mean_density.expect("wis-path reports its mean D");
    let (part, se) = vpl_part(&raw, albedo, budget.light_paths);
    let predicted = truth / m;
    let normalized = run("furnace-0.9", Method::WisPath, Normalize::Object, &budget);
    let (fixed, se_fixed) = vpl_part(&normalized, albedo, budget.light_paths);
    println!(
        "wis-path: E[D2] = {m:.4}; VPL part {part:.4} +- {se:.4}, predicted {predicted:.4}, \
         truth {truth:.4}; with --normalize object {fixed:.4} +- {se_fixed:.4}"
    );
    assert!(m < 0.95, "E[D2] = {m}: the furnace should miss mass");
    // The prediction holds to four standard errors plus 1% (m is itself an estimate).
    assert!(
        (part - predicted).abs() < 4.0 * se + 0.01 * predicted,
        "VPL part {part} against the predicted {predicted}"
    );
    let bias = part - truth;
    let remaining = fixed - truth;
    assert!(
        remaining.abs() < 0.25 * bias.abs() + 4.0 * se_fixed,
        "--normalize object leaves {remaining} of a bias of {bias}"
    );
}
