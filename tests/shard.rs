//! Sharded rendering: merging N shards is bit-identical to one render of the same passes.

mod common;

use std::path::{Path, PathBuf};
use wisp::options::{Method, Shard};
use wisp::render::shard::{merge, write_partial, Provenance};
use wisp::render::{render, RenderConfig};

#[test]
fn merged_shards_equal_a_single_render() {
    let mut scene = common::scene("cornell-box");
    scene.camera = scene.camera.with_resolution(48, 40).unwrap();
    for method in [Method::WisStep, Method::Pt] {
        let config = |shard| RenderConfig {
            method,
            passes: 7,
            light_paths: 128,
            seed: 21,
            shard,
            ..RenderConfig::default()
        };
        let single = render(&scene, &config(None)).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut parts = Vec::new();
        for index in 0..3 {
            let shard = Shard { index, count: 3 };
            let out = render(&scene, &config(Some(shard))).unwrap();
            let path = dir.path().join(format!("part{index}.exr"));
            let provenance = Provenance::of(&scene, &config(Some(shard)), shard, out.stats.passes);
            write_partial(&out.accumulator, &provenance, &path).unwrap();
            parts.push(path);
        }
        let (merged, missing) = merge(&parts, false).unwrap();
        assert_eq!(missing, None);
        assert_eq!(merged.passes(), 7);
        assert!(
            merged.image().pixels == single.image.pixels,
            "{}: merged image differs",
            method.name()
        );
        let (a, b) = merged.halves();
        let (c, d) = single.accumulator.halves();
        assert!(a.pixels == c.pixels && b.pixels == d.pixels);
    }
}

#[test]
fn shard_specs_are_checked() {
    assert_eq!("1/4".parse::<Shard>(), Ok(Shard { index: 1, count: 4 }));
    assert!("4/4".parse::<Shard>().is_err());
    assert!("1/0".parse::<Shard>().is_err());
    assert!("x".parse::<Shard>().is_err());
}

#[test]
fn a_foreign_exr_is_not_a_partial_render() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plain.exr");
    wisp::film::Image::new(4, 4).write_exr(&path).unwrap();
    let err = format!("{:#}", merge(&[&path], false).unwrap_err());
    assert!(err.contains("no provenance"), "{err}");
}

/// Renders shard `index/count` of a 4-pass `method` render of `scene` (16 x 12) with `seed`
/// into `dir`, and returns the partial file's path.
fn shard_file(
    dir: &Path,
    scene: &wisp::scene::Scene,
    method: Method,
    seed: u64,
    (index, count): (u32, u32),
) -> PathBuf {
    let shard = Shard { index, count };
    let config = RenderConfig {
        method,
        passes: 4,
        light_paths: 64,
        seed,
        shard: Some(shard),
        ..RenderConfig::default()
    };
    let out = render(scene, &config).unwrap();
    let path = dir.join(format!(
        "{}-{}-{seed}-{index}-of-{count}.exr",
        scene.name,
        method.name()
    ));
    let provenance = Provenance::of(scene, &config, shard, out.stats.passes);
    write_partial(&out.accumulator, &provenance, &path).unwrap();
    path
}

#[test]
fn merge_refuses_what_is_not_one_render() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = common::scene("cornell-box");
    scene.camera = scene.camera.with_resolution(16, 12).unwrap();
    let d = dir.path();
    let p0 = shard_file(d, &scene, Method::Vpl, 1, (0, 2));
    let p1 = shard_file(d, &scene, Method::Vpl, 1, (1, 2));
    let merged = |paths: &[&PathBuf], allow| merge(paths, allow).map_err(|e| format!("{e:#}"));
    assert!(merged(&[&p0, &p1], false).is_ok());

    // The case: one shard twice and a shard of another method.
    let w1 = shard_file(d, &scene, Method::WisStep, 1, (1, 2));
    assert!(merged(&[&p0, &p0, &w1], false).is_err());
    let err = merged(&[&p0, &w1], false).unwrap_err();
    assert!(
        err.contains("settings") && err.contains("wis-step"),
        "{err}"
    );
    let err = merged(&[&p0, &p0, &p1], false).unwrap_err();
    assert!(err.contains("both hold pass 0"), "{err}");
    let name = p0.display().to_string();
    assert!(err.matches(&name).count() == 2, "names both files: {err}");

    // Another seed, another scene, another resolution.
    let s1 = shard_file(d, &scene, Method::Vpl, 2, (1, 2));
    assert!(merged(&[&p0, &s1], false).unwrap_err().contains("seed"));
    let mut other = common::scene("cornell-closed");
    other.camera = other.camera.with_resolution(16, 12).unwrap();
    let o1 = shard_file(d, &other, Method::Vpl, 1, (1, 2));
    assert!(merged(&[&p0, &o1], false).unwrap_err().contains("scene"));
    let mut small = scene.clone();
    small.camera = small.camera.with_resolution(8, 6).unwrap();
    let r1 = shard_file(d, &small, Method::Vpl, 1, (1, 2));
    let err = merged(&[&p0, &r1], false).unwrap_err();
    assert!(err.contains("resolution") || err.contains("scene"), "{err}");
    // A shard of a 3-way split does not complete a 2-way one.
    let t1 = shard_file(d, &scene, Method::Vpl, 1, (1, 3));
    assert!(merged(&[&p0, &t1], false).unwrap_err().contains("sharding"));

    // An incomplete set says what is missing, and merges only when allowed.
    let err = merged(&[&p1], false).unwrap_err();
    assert!(
        err.contains("shards 0/2") && err.contains("passes 0, 2"),
        "{err}"
    );
    assert!(err.contains("--allow-partial"), "{err}");
    let (acc, missing) = merge(&[&p1], true).unwrap();
    assert_eq!(acc.passes(), 2);
    assert!(missing.unwrap().contains("passes 0, 2"));
}
