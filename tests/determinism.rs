//! Renders are bit-identical for any thread count; different seeds give different noise.

use std::path::Path;
use wisp::render::{render, Method, RenderConfig};
use wisp::scene::load_scene;

fn config(threads: usize, seed: u64) -> RenderConfig {
    RenderConfig {
        method: Method::Pt,
        passes: 2,
        seed,
        threads,
        ..RenderConfig::default()
    }
}

#[test]
fn one_two_and_four_threads_are_bit_identical() {
    let scene =
        load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box")).unwrap();
    let a = render(&scene, &config(1, 7)).unwrap();
    let b = render(&scene, &config(2, 7)).unwrap();
    let c = render(&scene, &config(4, 7)).unwrap();
    assert!(a.image.pixels == b.image.pixels, "1 and 2 threads differ");
    assert!(a.image.pixels == c.image.pixels, "1 and 4 threads differ");
    assert_eq!(a.stats.rays, b.stats.rays);
    let other = render(&scene, &config(2, 8)).unwrap();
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
