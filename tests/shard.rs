//! Sharded rendering: merging N shards is bit-identical to one render of the same passes.

mod common;

use wisp::options::{Method, Shard};
use wisp::render::shard::{merge, write_partial};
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
            write_partial(&out.accumulator, &path).unwrap();
            parts.push(path);
        }
        let merged = merge(&parts).unwrap();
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
    let err = format!("{:#}", merge(&[&path]).unwrap_err());
    assert!(err.contains("not a wisp partial render"), "{err}");
}
