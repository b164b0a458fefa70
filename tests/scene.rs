//! The scene loader on the shipped scenes, and its errors on bad input.

mod common;

use glam::Vec3;
use std::path::{Path, PathBuf};
use wisp::scene::{builtin_cornell_box, load_scene};

fn scenes_dir() -> PathBuf {
    common::scenes_root()
}

fn emissive_triangles(scene: &wisp::scene::Scene) -> Vec<usize> {
    (0..scene.triangle_count())
        .filter(|&t| scene.materials[scene.tri_material[t] as usize].is_emitter())
        .collect()
}

#[test]
fn cornell_box_counts_and_light_normal() {
    let scene = load_scene(&scenes_dir().join("cornell-box")).unwrap();
    // 5 walls + light + 2 blocks of 5 faces, two triangles per quad.
    assert_eq!(scene.triangle_count(), 2 * (5 + 1 + 10));
    let lights = emissive_triangles(&scene);
    assert_eq!(lights.len(), 2);
    for t in lights {
        assert!((scene.normals[t] - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-6);
    }
    assert_eq!(scene.camera.width, 256);
    assert_eq!(scene.skipped.degenerate, 0);
}

#[test]
fn cornell_empty_has_no_blocks() {
    let scene = load_scene(&scenes_dir().join("cornell-empty/scene.toml")).unwrap();
    assert_eq!(scene.triangle_count(), 2 * 6);
    assert_eq!(emissive_triangles(&scene).len(), 2);
}

#[test]
fn builtin_box_equals_the_shipped_one() {
    let builtin = builtin_cornell_box().unwrap();
    let disk = load_scene(&scenes_dir().join("cornell-box")).unwrap();
    assert_eq!(builtin.positions, disk.positions);
    assert_eq!(builtin.indices, disk.indices);
    assert_eq!(builtin.materials, disk.materials);
    assert_eq!(builtin.camera, disk.camera);
}

#[test]
fn every_shipped_scene_loads() {
    for dir in common::shipped_scenes(true) {
        let scene = load_scene(&dir).unwrap_or_else(|e| panic!("{}: {e:#}", dir.display()));
        assert!(scene.has_emitters(), "{} has no emitter", dir.display());
    }
}

/// A scene directory with the Cornell box's files, some of them replaced.
struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        for f in ["scene.toml", "cornell-box.obj", "cornell-box.mtl"] {
            std::fs::copy(scenes_dir().join("cornell-box").join(f), dir.path().join(f)).unwrap();
        }
        Fixture { dir }
    }

    fn path(&self, f: &str) -> PathBuf {
        self.dir.path().join(f)
    }

    fn edit(&self, f: &str, edit: impl FnOnce(String) -> String) -> &Self {
        let text = std::fs::read_to_string(self.path(f)).unwrap();
        std::fs::write(self.path(f), edit(text)).unwrap();
        self
    }

    fn error(&self) -> String {
        format!("{:#}", load_scene(self.dir.path()).unwrap_err())
    }
}

#[test]
fn missing_scene_is_named() {
    let err = format!(
        "{:#}",
        load_scene(Path::new("/nonexistent/scene")).unwrap_err()
    );
    assert!(err.contains("/nonexistent/scene"), "{err}");
}

#[test]
fn missing_obj_is_named() {
    let f = Fixture::new();
    std::fs::remove_file(f.path("cornell-box.obj")).unwrap();
    let err = f.error();
    assert!(
        err.contains("cornell-box.obj") && err.contains("cannot read"),
        "{err}"
    );
}

#[test]
fn missing_mtl_is_named() {
    let f = Fixture::new();
    std::fs::remove_file(f.path("cornell-box.mtl")).unwrap();
    let err = f.error();
    assert!(err.contains("cornell-box.mtl"), "{err}");
}

#[test]
fn malformed_toml_names_file_and_line() {
    let f = Fixture::new();
    f.edit("scene.toml", |t| t.replace("fov = 39.3077", "fov = = 39"));
    let err = f.error();
    assert!(err.contains("scene.toml") && err.contains("line"), "{err}");
}

/// Impossible `[render]` settings are load errors naming the file and the key. (The shipped
/// Cornell box's table sets `glimit = 30.0` and `compensate = true`.)
#[test]
fn impossible_render_settings_are_named() {
    for (from, to, key) in [
        ("glimit = 30.0", "glimit = -1.0", "render.glimit"),
        ("glimit = 30.0", "glimit = 0.0", "render.compensate"),
        (
            "compensate = true",
            "compensate = true\ncompensation_rays = 0",
            "render.compensation_rays",
        ),
        (
            "compensate = true",
            "compensate = true\noversample = 0",
            "render.oversample",
        ),
        (
            "compensate = true",
            "compensate = true\nclamp = -0.5",
            "render.clamp",
        ),
    ] {
        let f = Fixture::new();
        f.edit("scene.toml", |t| {
            assert!(t.contains(from), "the shipped table lacks {from}");
            t.replace(from, to)
        });
        let err = f.error();
        assert!(
            err.contains("scene.toml") && err.contains(key),
            "{key}: {err}"
        );
    }
}

#[test]
fn unknown_toml_key_is_rejected() {
    let f = Fixture::new();
    f.edit("scene.toml", |t| {
        t.replace("fov = 39.3077", "fov = 39.3077\nzoom = 2")
    });
    let err = f.error();
    assert!(err.contains("scene.toml") && err.contains("zoom"), "{err}");
}

#[test]
fn unknown_material_key_names_file_and_line() {
    let f = Fixture::new();
    f.edit("cornell-box.mtl", |t| {
        t.replacen("illum 1", "illum 1\nPr 0.5", 1)
    });
    let err = f.error();
    assert!(
        err.contains("cornell-box.mtl:4") && err.contains("'Pr'"),
        "{err}"
    );
}

#[test]
fn nan_vertex_names_file_and_line() {
    let f = Fixture::new();
    f.edit("cornell-box.obj", |t| {
        t.replacen("v 552.8 0.0 0.0", "v nan 0.0 0.0", 1)
    });
    let err = f.error();
    assert!(
        err.contains("cornell-box.obj:5") && err.contains("non-finite"),
        "{err}"
    );
}

#[test]
fn infinite_camera_is_rejected() {
    let f = Fixture::new();
    f.edit("scene.toml", |t| {
        t.replace(
            "position = [278.0, 273.0, -800.0]",
            "position = [278.0, inf, -800.0]",
        )
    });
    let err = f.error();
    assert!(
        err.contains("scene.toml") && err.contains("non-finite"),
        "{err}"
    );
}

#[test]
fn albedo_above_one_is_rejected() {
    let f = Fixture::new();
    f.edit("cornell-box.mtl", |t| {
        t.replacen("Kd 0.725 0.71 0.68", "Kd 1.2 0.71 0.68", 1)
    });
    let err = f.error();
    assert!(
        err.contains("cornell-box.mtl:1") && err.contains("'white'") && err.contains("Kd"),
        "{err}"
    );
}

#[test]
fn negative_albedo_is_rejected() {
    let f = Fixture::new();
    f.edit("cornell-box.mtl", |t| {
        t.replacen("Kd 0.725 0.71 0.68", "Kd -0.1 0.71 0.68", 1)
    });
    assert!(f.error().contains("Kd"));
}

#[test]
fn truncated_obj_is_rejected() {
    let f = Fixture::new();
    f.edit("cornell-box.obj", |t| {
        let cut = t.rfind("\nf ").unwrap();
        format!("{}\nf 1 2", &t[..cut])
    });
    let err = f.error();
    assert!(
        err.contains("cornell-box.obj") && err.contains("face"),
        "{err}"
    );
}

#[test]
fn gigantic_resolution_is_refused() {
    let f = Fixture::new();
    f.edit("scene.toml", |t| {
        t.replace("width = 256", "width = 1000000")
    });
    let err = f.error();
    assert!(err.contains("exceeds"), "{err}");
}

#[test]
fn zero_area_triangles_are_skipped_and_counted() {
    let f = Fixture::new();
    f.edit("cornell-box.obj", |t| {
        format!("{t}\nv 1 1 1\nv 2 2 2\nv 3 3 3\nf -1 -2 -3\n")
    });
    let scene = load_scene(f.dir.path()).unwrap();
    assert_eq!(scene.skipped.degenerate, 1);
    assert_eq!(scene.triangle_count(), 32);
}

#[test]
fn zero_resolution_is_refused() {
    let f = Fixture::new();
    f.edit("scene.toml", |t| t.replace("height = 256", "height = 0"));
    let err = f.error();
    assert!(
        err.contains("scene.toml") && err.contains("resolution"),
        "{err}"
    );
}

#[test]
fn phong_exponents_above_1e6_are_refused() {
    let f = Fixture::new();
    f.edit("cornell-box.mtl", |t| {
        t.replacen(
            "Kd 0.725 0.71 0.68\nillum 1",
            "Kd 0.3 0.3 0.3\nKs 0.5 0.5 0.5\nNs 2e6\nillum 2",
            1,
        )
    });
    let err = f.error();
    assert!(
        err.contains("cornell-box.mtl") && err.contains("Ns"),
        "{err}"
    );
}

#[test]
fn scenes_beyond_the_f32_range_and_subnormal_triangles_are_handled() {
    // Coordinates near f32::MAX on both sides: the extent itself overflows.
    let f = Fixture::new();
    f.edit("cornell-box.obj", |t| {
        format!("{t}\nv 3e38 0 0\nv -3e38 0 0\nv 0 3e38 0\nf -1 -2 -3\n")
    });
    let err = f.error();
    assert!(err.contains("overflows"), "{err}");
    // A triangle of area 1e-40 (subnormal): dropped as degenerate, not kept with 1/area = inf.
    let f = Fixture::new();
    f.edit("cornell-box.obj", |t| {
        format!("{t}\nv 1 1 1\nv 1 1 1\nv 0 0 0\nv 1e-20 0 0\nv 0 1e-20 0\nf -1 -2 -3\n")
    });
    let scene = load_scene(f.dir.path()).unwrap();
    assert_eq!(scene.skipped.degenerate, 1);
    assert!(scene.areas.iter().all(|a| (1.0 / a).is_finite()));
}

#[test]
fn truncated_and_malformed_files_name_the_file_and_line() {
    // (file, edit, what the message must contain besides the file name)
    type Edit = fn(String) -> String;
    let cases: [(&str, Edit, &str); 5] = [
        // scene.toml cut inside the camera table: `width` is missing.
        (
            "scene.toml",
            |t| t[..t.find("width").unwrap()].to_string(),
            "width",
        ),
        // The MTL cut in the middle of a Kd line.
        (
            "cornell-box.mtl",
            |t| t[..t.find("Kd").unwrap() + 6].to_string(),
            ":2",
        ),
        (
            "cornell-box.mtl",
            |t| t.replacen("Kd 0.725", "Kd zero", 1),
            ":2",
        ),
        (
            "cornell-box.obj",
            |t| t.replacen("\nv ", "\nv 1.0 2.0 x\nv ", 1),
            ":5:",
        ),
        ("scene.toml", |t| t.replace("[camera]", "[camera"), "line"),
    ];
    for (file, edit, needle) in cases {
        let f = Fixture::new();
        f.edit(file, edit);
        let err = f.error();
        assert!(
            err.contains(file) && err.contains(needle),
            "{file}: expected '{needle}' in: {err}"
        );
    }
}
