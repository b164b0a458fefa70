//! Gathering through the light tree (docs/design.md section 13): drawing `K` VPLs per camera
//! sample with their probabilities is unbiased for the full sum, so the unweighted sum
//! converges to the same image, and the ratio of the weighted methods keeps its meaning.

mod common;

use common::{assert_indirect_converges, luminance, over_passes, pt_indirect, scene_at, Run};
use wisp::options::{GatherMode, Method, VplOptions};

fn tree(options: VplOptions) -> VplOptions {
    VplOptions {
        gather: GatherMode::Tree,
        ..options
    }
}

/// With the same VPLs per pass (same seed), the tree's image mean equals the full sum's within
/// their noise, and both converge to the path-traced indirect light.
#[test]
fn the_tree_converges_to_the_full_sum() {
    let scene = scene_at("cornell-box", 16);
    let truth = pt_indirect(&scene, 4096);
    let plain = VplOptions {
        glimit: Some(30.0),
        compensate: true,
        ..VplOptions::default()
    };
    let full = Run::new(Method::Vpl, 48, 1024)
        .seed(7)
        .vpl(plain.clone())
        .render(&scene);
    let drawn = Run::new(Method::Vpl, 48, 1024)
        .seed(7)
        .vpl(tree(plain))
        .render(&scene);
    assert_eq!(
        drawn.stats.tree_passes, 48,
        "every pass draws through the tree"
    );
    assert_eq!(full.stats.tree_passes, 0);
    assert_indirect_converges("vpl, tree", &drawn, truth);
    let (a, b) = (
        over_passes(&full, |m| m.weighted),
        over_passes(&drawn, |m| m.weighted),
    );
    for c in 0..3 {
        let se = a.se[c].hypot(b.se[c]);
        let off = b.mean[c] - a.mean[c];
        println!(
            "channel {c}: tree {:.5} against the full sum {:.5} ({:+.2}%, se {:.2}%)",
            b.mean[c],
            a.mean[c],
            100.0 * off / a.mean[c],
            100.0 * se / a.mean[c]
        );
        assert!(
            off.abs() < 4.0 * se,
            "channel {c}: {:.1} se apart",
            off / se
        );
    }
    // The tree casts K = 32 rays per camera sample, the full sum one per VPL.
    assert!(drawn.stats.rays.shadow_vpl * 10 < full.stats.rays.shadow_vpl);
}

/// The weighted methods' numerator and denominator are drawn with the same `1 / q` weights:
/// `wis-step` through the tree stays within a few percent of itself with the full sum (its
/// documented bias is that of any ratio estimator with fewer terms, and shrinks with passes).
#[test]
fn weighting_through_the_tree_keeps_its_ratio() {
    let scene = scene_at("cornell-box", 16);
    let full = Run::new(Method::WisStep, 32, 1024).seed(3).render(&scene);
    let drawn = Run::new(Method::WisStep, 32, 1024)
        .seed(3)
        .vpl(tree(VplOptions::default()))
        .render(&scene);
    let (a, b) = (
        luminance(full.accumulator.indirect_image().mean()),
        luminance(drawn.accumulator.indirect_image().mean()),
    );
    let rel = b / a - 1.0;
    println!(
        "wis-step through the tree: {:+.2}% against the full sum",
        100.0 * rel
    );
    assert!(rel.abs() < 0.05, "{:+.2}%", 100.0 * rel);
}

/// `--gather auto` takes the tree only for a pass whose samples would gather more than 4096 K
/// VPLs each, and never with shadow-ray roulette.
#[test]
fn auto_takes_the_tree_only_for_large_passes() {
    let scene = scene_at("cornell-box", 8);
    let small = Run::new(Method::Vpl, 1, 32_768).render(&scene);
    assert_eq!(small.stats.tree_passes, 0);
    // 4096 x 32 = 131,072 VPLs per sample: about 70k light paths' worth on the Cornell box.
    let large = Run::new(Method::Vpl, 1, 98_304).render(&scene);
    assert_eq!(large.stats.tree_passes, 1);
    let thinned = Run::new(Method::Vpl, 1, 98_304)
        .vpl(VplOptions {
            shadow_roulette: Some(0.1),
            ..VplOptions::default()
        })
        .render(&scene);
    assert_eq!(thinned.stats.tree_passes, 0);
}
