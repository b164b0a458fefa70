//! A scene of over a million triangles (procedural, made at load time) renders with every
//! method; the statistics report the BVH build time and the memory.

mod common;

use common::{scene_at, scene_dir, Run};
use wisp::options::Method;
use wisp::render::RenderOutput;
use wisp::scene::load_scene;

/// The scene `name` at `size x size`, and one pass of each rendering method on it; every
/// image has a finite, positive mean and no sample was dropped.
fn render_every_method(name: &str, size: u32, min_triangles: usize) -> Vec<(Method, RenderOutput)> {
    let scene = scene_at(name, size);
    assert!(
        scene.triangle_count() > min_triangles,
        "{name}: {} triangles",
        scene.triangle_count()
    );
    [Method::Pt, Method::Vpl, Method::WisStep, Method::WisPath]
        .into_iter()
        .map(|method| {
            let out = Run::new(method, 1, 64).render(&scene);
            let mean = out.image.mean();
            assert!(
                mean.iter().all(|m| m.is_finite() && *m > 0.0),
                "{name} {}: {mean:?}",
                method.name()
            );
            assert_eq!(out.stats.nonfinite_samples, 0);
            (method, out)
        })
        .collect()
}

#[test]
fn a_million_triangles_render_with_every_method() {
    for (method, out) in render_every_method("cornell-sphere-1m", 16, 1_000_000) {
        assert!(out.stats.phases["build"] > 0.0);
        assert!(
            out.stats.peak_memory_bytes.is_some_and(|b| b > 50 << 20),
            "1.3M triangles take memory"
        );
        println!(
            "{}: build {:.3} s, peak memory {} MiB",
            method.name(),
            out.stats.phases["build"],
            out.stats.peak_memory_bytes.unwrap_or(0) >> 20
        );
    }
}

#[test]
fn the_bunny_renders_with_every_method() {
    render_every_method("cornell-bunny", 24, 27_000);
}

#[test]
fn procedural_shapes_are_validated() {
    let dir = tempfile::tempdir().unwrap();
    let src = scene_dir("cornell-sphere-1m").join("scene.toml");
    let text = std::fs::read_to_string(src).unwrap().replace(
        "mesh = \"../cornell-empty/cornell-empty.obj\"",
        &format!(
            "mesh = \"{}\"",
            scene_dir("cornell-empty")
                .join("cornell-empty.obj")
                .display()
        ),
    );
    for (from, to, needle) in [
        ("subdivisions = 8", "subdivisions = 12", "exceed"),
        (
            "material = \"white\"",
            "material = \"chrome\"",
            "no material 'chrome'",
        ),
        ("radius = 150.0", "radius = -1.0", "positive"),
    ] {
        std::fs::write(dir.path().join("scene.toml"), text.replace(from, to)).unwrap();
        let err = format!("{:#}", load_scene(dir.path()).unwrap_err());
        assert!(err.contains("scene.toml") && err.contains(needle), "{err}");
    }
}
