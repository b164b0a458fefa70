//! Mitsuba 3 XML scenes and PLY meshes: what the reader makes of them (against numbers worked
//! out here from Mitsuba's definitions), `wisp export --mitsuba` read back bit for bit, and
//! bad input (a message naming the file and line, a non-zero exit, no output).

mod common;

use common::wisp;
use glam::{DVec3, Vec3};
use std::path::{Path, PathBuf};
use std::process::Output;
use wisp::material::{Lambert, Material, Microfacet, MicrofacetKind, RoughDielectric};
use wisp::scene::{load_scene, load_scene_with, Scene};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The triangles of the object named `name`.
fn object_vertices(scene: &Scene, name: &str) -> Vec<Vec3> {
    let object = scene
        .objects
        .iter()
        .position(|o| o == name)
        .unwrap_or_else(|| panic!("no object {name} in {:?}", scene.objects))
        as u32;
    (0..scene.triangle_count())
        .filter(|&t| scene.tri_object[t] == object)
        .flat_map(|t| scene.triangle(t as u32))
        .collect()
}

fn object_normals(scene: &Scene, name: &str) -> Vec<Vec3> {
    let object = scene.objects.iter().position(|o| o == name).unwrap() as u32;
    (0..scene.triangle_count())
        .filter(|&t| scene.tri_object[t] == object)
        .map(|t| scene.normals[t])
        .collect()
}

fn hand() -> Scene {
    load_scene(&root().join("scenes/mitsuba-hand/scene.xml")).unwrap()
}

#[test]
fn the_hand_written_scene_reads_as_mitsuba_defines_it() {
    let s = hand();
    // Camera: lookat as given; a 52 degree fov along x of a 160 x 120 film is vertically
    // 2 atan(tan 26 * 120 / 160).
    let c = &s.camera;
    assert_eq!((c.width, c.height), (160, 120));
    assert_eq!(c.position, Vec3::new(0.0, 1.0, 3.6));
    let fov_y = (2.0 * (26f64.to_radians().tan() * 0.75).atan()).to_degrees();
    assert!(
        (c.fov_degrees as f64 - fov_y).abs() < 1e-4,
        "{}",
        c.fov_degrees
    );
    // Mitsuba's look_at puts +x of the world on the image's right here (looking down -z).
    assert!(c.right.x > 0.999, "{:?}", c.right);

    // Rectangles turned inwards: rotate x -90 makes +z the floor's +y.
    for (name, n) in [
        ("floor", Vec3::Y),
        ("ceiling", -Vec3::Y),
        ("back", Vec3::Z),
        ("left", Vec3::X),
        ("right", -Vec3::X),
        ("light", -Vec3::Y),
    ] {
        for m in object_normals(&s, name) {
            assert!((m - n).length() < 1e-6, "{name}: {m} instead of {n}");
        }
    }
    // The light: scale (0.25, 0.2) of [-1, 1]^2 is 0.5 m x 0.4 m, then at y = 1.99.
    let light = object_vertices(&s, "light");
    let (lo, hi) = light.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(a, b), &v| (a.min(v), b.max(v)),
    );
    assert!((hi - lo - Vec3::new(0.5, 0.0, 0.4)).abs().max_element() < 1e-6);
    assert!((lo.y - 1.99).abs() < 1e-6);
    let emitters: Vec<_> = s.materials.iter().filter(|m| m.is_emitter()).collect();
    assert_eq!(emitters.len(), 1);
    assert_eq!(emitters[0].emission, Vec3::new(17.0, 12.0, 4.0));
    assert_eq!(
        emitters[0].bsdf,
        Material::Lambert(Lambert {
            kd: Vec3::splat(0.78)
        })
    );
    // `ref`s: the left wall is the red BSDF, a float reflectance is grey.
    let left = s.tri_material[(0..s.triangle_count())
        .find(|&t| s.tri_object[t] == s.objects.iter().position(|o| o == "left").unwrap() as u32)
        .unwrap()];
    assert_eq!(
        s.materials[left as usize].bsdf,
        Material::Lambert(Lambert {
            kd: Vec3::new(0.63, 0.07, 0.05)
        })
    );

    // The PLY block: scale, then rotate about y by $block_angle (-25), then translate, applied
    // in that order (each operation left-multiplies).
    let block = s
        .objects
        .iter()
        .find(|o| o.starts_with("ply-line"))
        .unwrap()
        .clone();
    let got = object_vertices(&s, &block);
    assert_eq!(got.len(), 36);
    let (sin, cos) = (-25f64).to_radians().sin_cos();
    let place = |p: DVec3| {
        let q = p * DVec3::new(0.5, 1.1, 0.5);
        DVec3::new(q.x * cos + q.z * sin, q.y, -q.x * sin + q.z * cos) + DVec3::new(0.42, 0.0, 0.05)
    };
    let corner = place(DVec3::new(0.5, 1.0, 0.5)).as_vec3();
    assert!(
        got.iter().any(|v| (*v - corner).length() < 1e-6),
        "{corner} not among the block's vertices"
    );
    // Wound outwards: every face normal points away from the block's centre.
    let centre = place(DVec3::new(0.0, 0.5, 0.0)).as_vec3();
    let object = s.objects.iter().position(|o| *o == block).unwrap() as u32;
    for t in (0..s.triangle_count()).filter(|&t| s.tri_object[t] == object) {
        let [a, b, c] = s.triangle(t as u32);
        assert!(s.normals[t].dot((a + b + c) / 3.0 - centre) > 0.0);
    }

    // The sphere: tessellated, outward, its area that of the sphere of radius 0.36.
    let sphere = s
        .objects
        .iter()
        .position(|o| o.starts_with("sphere"))
        .unwrap() as u32;
    let centre = Vec3::new(-0.42, 0.36, -0.15);
    let mut area = 0.0f64;
    for t in (0..s.triangle_count()).filter(|&t| s.tri_object[t] == sphere) {
        let [a, b, c] = s.triangle(t as u32);
        assert!(s.normals[t].dot((a + b + c) / 3.0 - centre) > 0.0);
        for v in [a, b, c] {
            let r = (v - centre).length();
            assert!((r / 0.36 - 1.0).abs() < 2e-3, "vertex at radius {r}");
        }
        area += s.areas[t] as f64;
    }
    let exact = 4.0 * std::f64::consts::PI * 0.36 * 0.36;
    assert!(
        (area / exact - 1.0).abs() < 1e-5,
        "area {area} against {exact}"
    );
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A scene around one shape and one BSDF, with a camera of the given `sensor` body.
fn scene_xml(sensor: &str, body: &str) -> String {
    format!(
        "<scene version=\"3.0.0\">\n<sensor type=\"perspective\">\n{sensor}\n\
         <film type=\"hdrfilm\"><integer name=\"width\" value=\"64\"/><integer name=\"height\" value=\"32\"/></film>\n\
         </sensor>\n{body}\n</scene>\n"
    )
}

const CAMERA: &str = "<float name=\"fov\" value=\"40\"/><transform name=\"to_world\"><lookat origin=\"0, 0, 5\" target=\"0, 0, 0\" up=\"0, 1, 0\"/></transform>";
const QUAD: &str = "<shape type=\"rectangle\"><bsdf type=\"diffuse\"/></shape>";

fn load_text(text: &str) -> anyhow::Result<Scene> {
    let dir = tempfile::tempdir().unwrap();
    load_scene(&write(dir.path(), "s.xml", text))
}

#[test]
fn fov_axes_convert_to_the_vertical_fov() {
    // 64 x 32: aspect 2. tan(v/2) = tan(f/2) * k with k = 1/2 (x), 1 (y), 1/sqrt(5)
    // (diagonal), and smaller = y, larger = x for a wide film.
    let half = 30f64.to_radians().tan();
    for (axis, k) in [
        ("x", 0.5),
        ("y", 1.0),
        ("diagonal", 1.0 / 5f64.sqrt()),
        ("smaller", 1.0),
        ("larger", 0.5),
    ] {
        let sensor = format!(
            "<float name=\"fov\" value=\"60\"/><string name=\"fov_axis\" value=\"{axis}\"/>"
        );
        let s = load_text(&scene_xml(&sensor, QUAD)).unwrap();
        let want = (2.0 * (half * k).atan()).to_degrees();
        assert!(
            (s.camera.fov_degrees as f64 - want).abs() < 1e-4,
            "{axis}: {} instead of {want}",
            s.camera.fov_degrees
        );
        // Without to_world the camera sits at the origin looking down +z, +x on the left.
        assert_eq!(s.camera.forward, Vec3::Z);
        assert_eq!(s.camera.right, -Vec3::X);
    }
}

#[test]
fn a_matrix_camera_equals_its_lookat() {
    // Mitsuba's look_at(origin (1,2,3), target (1,2,-1), up y) is the matrix with columns
    // left = -x... here: dir = -z, left = up x dir = -x, up = y.
    let m = "<float name=\"fov\" value=\"40\"/><transform name=\"to_world\"><matrix value=\"-1 0 0 1  0 1 0 2  0 0 -1 3  0 0 0 1\"/></transform>";
    let l = "<float name=\"fov\" value=\"40\"/><transform name=\"to_world\"><lookat origin=\"1, 2, 3\" target=\"1, 2, -1\" up=\"0, 1, 0\"/></transform>";
    let a = load_text(&scene_xml(m, QUAD)).unwrap().camera;
    let b = load_text(&scene_xml(l, QUAD)).unwrap().camera;
    assert_eq!(a.position, b.position);
    for (u, v) in [(a.forward, b.forward), (a.right, b.right), (a.up, b.up)] {
        assert!((u - v).length() < 1e-7, "{u} against {v}");
    }
    // A scaled camera matrix is refused, naming the transform's line.
    let scaled = "<float name=\"fov\" value=\"40\"/><transform name=\"to_world\"><scale value=\"2\"/></transform>";
    let e = format!("{:#}", load_text(&scene_xml(scaled, QUAD)).unwrap_err());
    assert!(e.contains("s.xml:3:") && e.contains("bad to_world"), "{e}");
}

#[test]
fn cubes_and_flipped_shapes_face_the_way_mitsuba_says() {
    let body = "<shape type=\"cube\" id=\"c\"><transform name=\"to_world\"><scale value=\"2\"/></transform></shape>\
                <shape type=\"rectangle\" id=\"r\"><boolean name=\"flip_normals\" value=\"true\"/></shape>\
                <shape type=\"rectangle\" id=\"m\"><transform name=\"to_world\"><scale x=\"-1\"/><translate z=\"-3\"/></transform></shape>";
    let s = load_text(&scene_xml(CAMERA, body)).unwrap();
    let cube = object_vertices(&s, "c");
    assert_eq!(cube.len(), 36);
    assert!(cube.iter().all(|v| v.abs().max_element() == 2.0));
    let object = s.objects.iter().position(|o| o == "c").unwrap() as u32;
    for t in (0..s.triangle_count()).filter(|&t| s.tri_object[t] == object) {
        let [a, b, c] = s.triangle(t as u32);
        assert!(s.normals[t].dot(a + b + c) > 0.0, "inward cube face");
    }
    assert!(object_normals(&s, "r").iter().all(|n| *n == -Vec3::Z));
    // A mirroring to_world keeps an analytic shape's normal (transformed as a normal).
    assert!(object_normals(&s, "m").iter().all(|n| *n == Vec3::Z));
    // The default BSDF is Mitsuba's: diffuse 0.5.
    assert_eq!(
        s.materials[0].bsdf,
        Material::Lambert(Lambert {
            kd: Vec3::splat(0.5)
        })
    );
}

#[test]
fn meshes_without_normals_get_mitsubas_smooth_normals() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        root().join("scenes/mitsuba-hand/block.ply"),
        dir.path().join("block.ply"),
    )
    .unwrap();
    let shape = |face: &str| {
        scene_xml(
            CAMERA,
            &format!(
                "<shape type=\"ply\"><string name=\"filename\" value=\"block.ply\"/>{face}</shape>"
            ),
        )
    };
    // A box of shared corners: each corner's normal is the angle-weighted mean of its three
    // faces, atan(sqrt 2) = 54.7356 degrees off each of them, as Mitsuba computes it.
    let path = write(dir.path(), "smooth.xml", &shape(""));
    let (s, warnings) = load_scene_with(&path, false).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(s.vertex_normals.len(), s.positions.len());
    for (k, t) in s.indices.iter().enumerate() {
        for &i in t {
            let angle = s.normals[k]
                .dot(s.vertex_normals[i as usize])
                .acos()
                .to_degrees();
            assert!(
                (angle - 54.7356).abs() < 1e-2,
                "triangle {k}: {angle} degrees"
            );
        }
    }
    let flat = write(
        dir.path(),
        "flat.xml",
        &shape("<boolean name=\"face_normals\" value=\"true\"/>"),
    );
    let (f, warnings) = load_scene_with(&flat, false).unwrap();
    assert!(warnings.is_empty() && f.vertex_normals.is_empty());
}

/// The surface point of triangle `prim` at barycentrics `(u, v)`.
fn point(s: &Scene, prim: u32, u: f32, v: f32) -> wisp::scene::SurfacePoint {
    s.surface(&wisp::accel::Hit { t: 1.0, prim, u, v })
}

#[test]
fn obj_uvs_are_flipped_and_textures_looked_up_at_them() {
    let dir = tempfile::tempdir().unwrap();
    // A 2 x 1 picture: left texel red, right texel blue (sRGB 255 decodes to 1).
    image::RgbImage::from_raw(2, 1, vec![255, 0, 0, 0, 0, 255])
        .unwrap()
        .save(dir.path().join("t.png"))
        .unwrap();
    // One triangle whose corners carry vt; v = 0.25 in the file is 0.75 in Mitsuba's uv.
    write(
        dir.path(),
        "tri.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.1 0.25\nvt 0.9 0.25\nvt 0.1 0.75\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\nf 1/1/1 2/2/2 3/3/3\n",
    );
    let body = "<shape type=\"obj\"><string name=\"filename\" value=\"tri.obj\"/>\
        <bsdf type=\"diffuse\"><texture type=\"bitmap\" name=\"reflectance\">\
        <string name=\"filename\" value=\"t.png\"/><string name=\"filter_type\" value=\"nearest\"/>\
        </texture></bsdf></shape>";
    let path = write(dir.path(), "s.xml", &scene_xml(CAMERA, body));
    let (s, warnings) = load_scene_with(&path, false).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(s.uvs.len(), 3);
    assert!((s.uvs[0] - glam::Vec2::new(0.1, 0.75)).abs().max_element() < 1e-6);
    // Near corner 0 (u = 0.1: the left texel) and near corner 1 (u = 0.9: the right one),
    // seen from the front.
    let front = Vec3::Z;
    let reflectance = |sp: &wisp::scene::SurfacePoint| match &*s.bsdf(sp, front) {
        Material::Lambert(l) => l.kd,
        other => panic!("{other:?}"),
    };
    let red = reflectance(&point(&s, 0, 0.01, 0.01));
    let blue = reflectance(&point(&s, 0, 0.98, 0.01));
    assert!((red - Vec3::X).abs().max_element() < 1e-3, "{red}");
    assert!((blue - Vec3::Z).abs().max_element() < 1e-3, "{blue}");
    // The lobe's own constant is the texture's mean.
    assert!(
        (s.materials[0].bsdf.albedo(Vec3::Z, Vec3::Z) - Vec3::new(0.5, 0.0, 0.5))
            .abs()
            .max_element()
            < 1e-3
    );
}

#[test]
fn one_sided_bsdfs_are_black_from_behind_unless_twosided() {
    let body = "<shape type=\"rectangle\" id=\"one\"><bsdf type=\"diffuse\"/></shape>\
        <shape type=\"rectangle\" id=\"two\"><transform name=\"to_world\"><translate z=\"-1\"/></transform>\
        <bsdf type=\"twosided\"><bsdf type=\"diffuse\"/></bsdf></shape>\
        <shape type=\"rectangle\" id=\"none\"><transform name=\"to_world\"><translate z=\"-2\"/></transform></shape>";
    let s = load_text(&scene_xml(CAMERA, body)).unwrap();
    let prim = |name: &str| {
        let o = s.objects.iter().position(|n| n == name).unwrap() as u32;
        s.tri_object.iter().position(|&t| t == o).unwrap() as u32
    };
    for (name, back_black) in [("one", true), ("two", false), ("none", true)] {
        let sp = point(&s, prim(name), 0.3, 0.3);
        assert!(
            matches!(&*s.bsdf(&sp, Vec3::Z), Material::Lambert(_)),
            "{name}"
        );
        let back = s.bsdf(&sp, -Vec3::Z);
        assert_eq!(
            matches!(&*back, Material::Absorber(_)),
            back_black,
            "{name}: {back:?}"
        );
    }
}

#[test]
fn max_depth_and_hide_emitters_end_paths_as_mitsuba_does() {
    let dir = tempfile::tempdir().unwrap();
    // A light facing the camera at the back, a lit floor in front of it.
    let body = |integrator: &str| {
        format!(
            "<integrator type=\"path\">{integrator}</integrator>\
             <shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"0.5\"/><translate z=\"-1\"/></transform>\
             <emitter type=\"area\"><rgb name=\"radiance\" value=\"2\"/></emitter></shape>\
             <shape type=\"rectangle\"><transform name=\"to_world\"><rotate x=\"1\" angle=\"-90\"/><scale value=\"3\"/><translate y=\"-0.6\"/></transform>\
             <bsdf type=\"diffuse\"/></shape>"
        )
    };
    let image = |name: &str, integrator: &str| {
        let path = write(dir.path(), name, &scene_xml(CAMERA, &body(integrator)));
        render(
            dir.path(),
            &path.display().to_string(),
            &format!("{name}.exr"),
            &["--method", "pt", "--passes", "4"],
        )
    };
    let max_radiance = |img: &[Vec3]| img.iter().map(|p| p.max_element()).fold(0.0f32, f32::max);
    let lit = |img: &[Vec3]| {
        img.iter()
            .filter(|p| p.max_element() > 0.0 && p.max_element() < 1.5)
            .count()
    };
    // max_depth 1: the light only (radiance 2, a box-filtered edge in between), no floor.
    let one = image("one.xml", "<integer name=\"max_depth\" value=\"1\"/>");
    assert!((max_radiance(&one) - 2.0).abs() < 1e-5);
    let floor = |img: &[Vec3]| img[35 * 40..].iter().map(|p| p.max_element()).sum::<f32>();
    assert_eq!(floor(&one), 0.0, "max_depth 1 lit the floor");
    let two = image("two.xml", "<integer name=\"max_depth\" value=\"2\"/>");
    assert!(
        lit(&two) > lit(&one) + 100,
        "direct light on the floor: {} {}",
        lit(&two),
        lit(&one)
    );
    assert!(floor(&two) > 0.0);
    // hide_emitters: the light is black where seen directly, the floor still lit.
    let hidden = image(
        "hidden.xml",
        "<boolean name=\"hide_emitters\" value=\"true\"/>",
    );
    assert!(max_radiance(&hidden) < 1.0, "{}", max_radiance(&hidden));
    assert!(lit(&hidden) > 100);
}

#[test]
fn a_constant_environment_lights_a_diffuse_sphere_to_its_albedo() {
    // A convex object under uniform radiance L reflects rho L: no interreflection, every
    // direction of the upper hemisphere sees the sky. Checks the environment's next-event
    // estimation, its pdf and the MIS weights of escaping BSDF samples together.
    let dir = tempfile::tempdir().unwrap();
    let body = "<emitter type=\"constant\"><rgb name=\"radiance\" value=\"1.5\"/></emitter>\
        <shape type=\"sphere\"><float name=\"radius\" value=\"1\"/><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.4\"/></bsdf></shape>";
    let path = write(dir.path(), "env.xml", &scene_xml(CAMERA, body));
    let img = render(
        dir.path(),
        &path.display().to_string(),
        "env.exr",
        &["--method", "pt", "--passes", "16"],
    );
    // The central 10 x 10 pixels see the sphere; the corners the sky.
    let centre: Vec<f32> = (15..25)
        .flat_map(|y| (15..25).map(move |x| (x, y)))
        .map(|(x, y)| img[y * 40 + x].x)
        .collect();
    let n = centre.len() as f32;
    let mean = centre.iter().sum::<f32>() / n;
    let var = centre.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / (n - 1.0);
    let se = (var / n).sqrt();
    assert!(
        (mean - 0.6).abs() < 5.0 * se + 1e-4,
        "{mean} ± {se}, expected 0.4 x 1.5"
    );
    assert!((img[0].x - 1.5).abs() < 1e-5, "background {}", img[0].x);
}

#[test]
fn approximations_are_refused_or_substituted_with_a_warning() {
    let body = "<shape type=\"rectangle\"><bsdf type=\"principled\"><float name=\"alpha\" value=\"0.2\"/></bsdf></shape>";
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "p.xml", &scene_xml(CAMERA, body));
    let e = format!("{:#}", load_scene(&path).unwrap_err());
    assert!(
        e.contains("p.xml:6: <bsdf type=\"principled\">") && e.contains("--approximate"),
        "{e}"
    );
    let (s, w) = load_scene_with(&path, true).unwrap();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("diffuse 0.5"), "{w:?}");
    assert_eq!(
        s.materials[0].bsdf,
        Material::Lambert(Lambert {
            kd: Vec3::splat(0.5)
        })
    );
}

#[test]
fn the_bitterli_scenes_read_without_approximation() {
    let scenes = root().join("../shared/scenes");
    let files = [
        "bitterli-cornell-box/scene.xml",
        "bitterli-cornell-box/scene_v0.6.xml",
        "bitterli-veach-bidir/scene.xml",
        "bitterli-veach-ajar/scene.xml",
        "bitterli-living-room/scene.xml",
        "bitterli-living-room/scene_v3.xml",
    ];
    for f in files {
        let path = scenes.join(f);
        assert!(
            path.exists(),
            "{}: missing (the public test scenes, ../shared/scenes)",
            path.display()
        );
        let (s, warnings) = load_scene_with(&path, false).unwrap_or_else(|e| panic!("{f}: {e:#}"));
        assert!(warnings.is_empty(), "{f}: {warnings:?}");
        assert!(s.has_emitters(), "{f}");
        let textured = s.materials.iter().any(|m| !m.textures.is_empty());
        assert_eq!(textured, f.contains("ajar") || f.contains("living"), "{f}");
        assert_eq!(s.environment.is_some(), f.contains("living"), "{f}");
        assert!(s.paths.max_depth.is_some(), "{f}");
    }
}

#[test]
fn defaults_substitute_and_a_missing_default_is_named() {
    let body = "<default name=\"r\" value=\"0.25\"/><shape type=\"rectangle\"><bsdf type=\"diffuse\"><float name=\"reflectance\" value=\"$r\"/></bsdf></shape>";
    let s = load_text(&scene_xml(CAMERA, body)).unwrap();
    assert_eq!(
        s.materials[0].bsdf,
        Material::Lambert(Lambert {
            kd: Vec3::splat(0.25)
        })
    );
    let e = format!(
        "{:#}",
        load_text(&scene_xml(CAMERA, &body.replace("$r", "$q"))).unwrap_err()
    );
    assert!(
        e.contains("s.xml:6:") && e.contains("$q has no <default>"),
        "{e}"
    );
}

#[test]
fn point_emitters_and_dielectrics_and_mirrors() {
    let body = "<emitter type=\"point\"><point name=\"position\" value=\"1, 2, 3\"/><rgb name=\"intensity\" value=\"5, 6, 7\"/></emitter>\
        <shape type=\"rectangle\" id=\"g\"><bsdf type=\"dielectric\"><string name=\"int_ior\" value=\"water\"/><float name=\"ext_ior\" value=\"1\"/></bsdf></shape>\
        <shape type=\"rectangle\" id=\"m\"><transform name=\"to_world\"><translate z=\"-1\"/></transform><bsdf type=\"twosided\"><bsdf type=\"conductor\"><rgb name=\"specular_reflectance\" value=\"0.9\"/></bsdf></bsdf></shape>";
    let s = load_text(&scene_xml(CAMERA, body)).unwrap();
    assert_eq!(s.point_lights.len(), 1);
    assert_eq!(s.point_lights[0].position, [1.0, 2.0, 3.0]);
    assert_eq!(s.point_lights[0].intensity, [5.0, 6.0, 7.0]);
    assert!(s
        .materials
        .iter()
        .any(|m| m.bsdf == Material::Dielectric(wisp::material::Dielectric { ior: 1.333 })));
    assert!(s.materials.iter().any(|m| m.bsdf
        == Material::Mirror(wisp::material::Mirror {
            ks: Vec3::splat(0.9)
        })));
    // A named conductor is Mitsuba's complex Fresnel reflectance, not a mirror.
    let gold = "<shape type=\"rectangle\"><bsdf type=\"conductor\"><string name=\"material\" value=\"Au\"/></bsdf></shape>";
    let s = load_text(&scene_xml(CAMERA, gold)).unwrap();
    let (eta, k) = wisp::material::conductor_preset("Au").unwrap();
    assert!(
        matches!(&s.materials[0].bsdf, Material::Conductor(c) if c.eta == eta && c.k == k && !s.materials[0].twosided)
    );
}

/// Renders `scene` with `args` into `out` and returns the pixels.
fn render(dir: &Path, scene: &str, out: &str, args: &[&str]) -> Vec<Vec3> {
    let mut all = vec![
        "render",
        scene,
        "-o",
        out,
        "--quiet",
        "--resolution",
        "40x40",
    ];
    all.extend_from_slice(args);
    ok(&wisp(dir, &all));
    wisp::film::Image::read_exr(&dir.join(out)).unwrap().pixels
}

#[test]
fn export_then_import_renders_the_same_image_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for name in ["cornell-box", "cornell-glossy", "cornell-closed-point"] {
        let original = root().join("scenes").join(name).display().to_string();
        let stdout = ok(&wisp(d, &["export", &original, "--mitsuba", name]));
        assert!(stdout.contains("scene.xml"), "{stdout}");
        let xml = d.join(name).join("scene.xml").display().to_string();
        // The scene's own [render] defaults (cornell-box: the compensated VPL sum) travel with
        // the export; pt as well, and a second seed, which must change the image.
        for (k, args) in [
            &["--passes", "2", "--light-paths", "300", "--seed", "5"][..],
            &["--method", "pt", "--passes", "3", "--seed", "5"][..],
        ]
        .iter()
        .enumerate()
        {
            let a = render(d, &original, &format!("{name}-a{k}.exr"), args);
            let b = render(d, &xml, &format!("{name}-b{k}.exr"), args);
            assert!(a.iter().any(|p| p.max_element() > 0.0), "{name}: black");
            assert!(
                a.iter()
                    .zip(&b)
                    .all(|(p, q)| p.to_array().map(f32::to_bits) == q.to_array().map(f32::to_bits)),
                "{name} {args:?}: the imported export renders differently"
            );
            let mut other = args.to_vec();
            *other.last_mut().unwrap() = "6";
            let c = render(d, &xml, &format!("{name}-c{k}.exr"), &other);
            assert!(a != c, "{name}: the seed does not change the image");
        }
        // The scene itself: geometry, materials, lights and camera equal.
        let s = load_scene(Path::new(&original)).unwrap();
        let t = load_scene(Path::new(&xml)).unwrap();
        assert_eq!(s.camera, t.camera);
        assert_eq!(s.point_lights, t.point_lights);
        assert_eq!(s.defaults, t.defaults);
        assert_eq!(s.triangle_count(), t.triangle_count());
        for i in 0..s.triangle_count() as u32 {
            assert_eq!(s.triangle(i), t.triangle(i));
            let (m, n) = (
                &s.materials[s.tri_material[i as usize] as usize],
                &t.materials[t.tri_material[i as usize] as usize],
            );
            assert_eq!((&m.bsdf, m.emission), (&n.bsdf, n.emission));
        }
    }
}

/// Runs `args` in a fresh directory holding `files`; it must fail naming `needles`, leaving no
/// file beside the inputs.
fn assert_refused(files: &[(&str, &[u8])], args: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in files {
        std::fs::write(dir.path().join(name), bytes).unwrap();
    }
    let out = wisp(dir.path(), args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    for n in needles {
        assert!(stderr.contains(n), "{args:?}: expected '{n}' in: {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    let mut left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !files.iter().any(|(f, _)| f == n))
        .collect();
    left.sort();
    assert!(left.is_empty(), "{args:?} left {left:?}");
}

const PLY: &str = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
    property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
    0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";

#[test]
fn bad_scenes_fail_naming_file_and_line_and_write_nothing() {
    let mesh = "<shape type=\"ply\"><string name=\"filename\" value=\"m.ply\"/><boolean name=\"face_normals\" value=\"true\"/></shape>";
    let cases: Vec<(String, String, Vec<&str>)> = vec![
        // Unknown plugin.
        (
            scene_xml(CAMERA, "<shape type=\"rectangle\"><bsdf type=\"principled\"/></shape>"),
            PLY.into(),
            vec!["s.xml:6: <bsdf type=\"principled\">", "not supported"],
        ),
        (
            scene_xml(CAMERA, "<shape type=\"disk\"/>"),
            PLY.into(),
            vec!["s.xml:6: <shape type=\"disk\">"],
        ),
        // Missing ref.
        (
            scene_xml(CAMERA, "<shape type=\"rectangle\">\n<ref id=\"nothing\"/></shape>"),
            PLY.into(),
            vec!["s.xml:7: <ref>", "'nothing'"],
        ),
        // Bad to_world: singular, and not a number.
        (
            scene_xml(CAMERA, "<shape type=\"rectangle\"><transform name=\"to_world\"><scale x=\"0\"/></transform></shape>"),
            PLY.into(),
            vec!["s.xml:6: <transform name=\"to_world\">", "singular"],
        ),
        (
            scene_xml(CAMERA, "<shape type=\"rectangle\"><transform name=\"to_world\"><translate x=\"one\"/></transform></shape>"),
            PLY.into(),
            vec!["s.xml:6: <translate>", "'one'"],
        ),
        // A PLY face index out of range, and a truncated PLY.
        (
            scene_xml(CAMERA, mesh),
            PLY.replace("3 0 1 2", "3 0 1 3"),
            vec!["m.ply:13:", "out of range", "s.xml:6: <shape type=\"ply\">"],
        ),
        (
            scene_xml(CAMERA, mesh),
            PLY[..PLY.len() - 4].into(),
            vec!["m.ply:13:", "ends before"],
        ),
        // Malformed XML.
        (
            scene_xml(CAMERA, "<shape type=\"rectangle\">"),
            PLY.into(),
            vec!["s.xml: malformed XML", "7:"],
        ),
        // A version that is neither Mitsuba 0.5/0.6 (upgraded) nor 2/3.
        (
            scene_xml(CAMERA, QUAD).replace("3.0.0", "1.0.0"),
            PLY.into(),
            vec!["s.xml:1: <scene>", "1.0.0"],
        ),
    ];
    for (xml, ply, needles) in &cases {
        let files: [(&str, &[u8]); 2] = [("s.xml", xml.as_bytes()), ("m.ply", ply.as_bytes())];
        assert_refused(
            &files,
            &["render", "s.xml", "--passes", "1", "--quiet"],
            needles,
        );
        assert_refused(&files, &["export", "s.xml", "--mitsuba", "out"], needles);
    }
    // The same files with the good PLY load, so the refusals above are the edits' doing.
    assert!(load_text(&scene_xml(CAMERA, QUAD)).is_ok());
}

#[test]
fn approximate_renders_with_a_warning_on_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let body = "<shape type=\"rectangle\"><bsdf type=\"principled\"/></shape>\
                <emitter type=\"point\"><point name=\"position\" value=\"0, 0, 2\"/></emitter>";
    write(dir.path(), "p.xml", &scene_xml(CAMERA, body));
    let args = ["render", "p.xml", "--passes", "1", "--quiet", "-o", "p.exr"];
    let refused = wisp(dir.path(), &args);
    assert!(!refused.status.success());
    assert!(!dir.path().join("p.exr").exists());
    let mut approximate = args.to_vec();
    approximate.push("--approximate");
    let out = wisp(dir.path(), &approximate);
    ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(
            "warning: p.xml:6: <bsdf type=\"principled\">: BSDF 'principled' is not supported; substituted a diffuse 0.5"
        ),
        "{stderr}"
    );
    let img = wisp::film::Image::read_exr(&dir.path().join("p.exr")).unwrap();
    assert!(img.pixels.iter().any(|p| p.max_element() > 0.0));
}

/// The lobe of the one material of a scene around a rectangle with the given BSDF body.
fn rough_dielectric_of(bsdf: &str, version: &str) -> anyhow::Result<RoughDielectric> {
    let text = scene_xml(
        CAMERA,
        &format!("<shape type=\"rectangle\"><bsdf type=\"roughdielectric\">{bsdf}</bsdf></shape>"),
    )
    .replace("version=\"3.0.0\"", &format!("version=\"{version}\""));
    let s = load_text(&text)?;
    match &s.materials[0].bsdf {
        Material::RoughDielectric(d) => Ok(d.clone()),
        other => panic!("{other:?}"),
    }
}

#[test]
fn roughdielectric_reads_with_mitsuba_defaults_presets_and_factors() {
    // Mitsuba's defaults: Beckmann, alpha 0.1, bk7 in air.
    let d = rough_dielectric_of("", "3.0.0").unwrap();
    assert_eq!(
        d.distribution,
        Microfacet::isotropic(MicrofacetKind::Beckmann, 0.1)
    );
    assert!(
        (d.eta - (1.5046 / 1.000277) as f32).abs() < 1e-6,
        "{}",
        d.eta
    );
    assert_eq!(d.specular_reflectance, Vec3::ONE);
    assert_eq!(d.specular_transmittance, Vec3::ONE);
    let d = rough_dielectric_of(
        "<string name=\"distribution\" value=\"ggx\"/><float name=\"alpha\" value=\"0.25\"/>\
         <string name=\"int_ior\" value=\"water\"/><float name=\"ext_ior\" value=\"1.5\"/>\
         <rgb name=\"specular_reflectance\" value=\"0.5, 0.6, 0.7\"/>\
         <float name=\"specular_transmittance\" value=\"0.25\"/>\
         <boolean name=\"sample_visible\" value=\"true\"/>",
        "3.0.0",
    )
    .unwrap();
    assert_eq!(
        d.distribution,
        Microfacet::isotropic(MicrofacetKind::Ggx, 0.25)
    );
    assert!((d.eta - (1.333 / 1.5) as f32).abs() < 1e-6, "{}", d.eta);
    assert_eq!(d.specular_reflectance, Vec3::new(0.5, 0.6, 0.7));
    assert_eq!(d.specular_transmittance, Vec3::splat(0.25));
    // Equal alpha_u and alpha_v are isotropic.
    let d = rough_dielectric_of(
        "<float name=\"alpha_u\" value=\"0.3\"/><float name=\"alpha_v\" value=\"0.3\"/>",
        "3.0.0",
    )
    .unwrap();
    assert_eq!(d.distribution.alpha_u, 0.3);
    // Glass lets light through from both sides: no absorber behind it.
    let s = load_text(&scene_xml(
        CAMERA,
        "<shape type=\"rectangle\"><bsdf type=\"roughdielectric\"/></shape>",
    ))
    .unwrap();
    assert!(s.materials[0].bsdf.is_transmissive() && !s.materials[0].bsdf.is_dirac());
    assert!(!s.materials[0].bsdf.is_vpl_ready());
}

#[test]
fn roughdielectric_reads_mitsuba_0_6_names() {
    let d = rough_dielectric_of(
        "<string name=\"distribution\" value=\"ggx\"/>\
         <float name=\"alphaU\" value=\"0.2\"/><float name=\"alphaV\" value=\"0.2\"/>\
         <float name=\"intIOR\" value=\"1.7\"/><float name=\"extIOR\" value=\"1.1\"/>\
         <boolean name=\"sampleVisible\" value=\"true\"/>\
         <rgb name=\"specularReflectance\" value=\"0.5, 0.5, 0.5\"/>\
         <rgb name=\"specularTransmittance\" value=\"0.8, 0.8, 0.8\"/>",
        "0.6.0",
    )
    .unwrap();
    assert_eq!(
        d.distribution,
        Microfacet::isotropic(MicrofacetKind::Ggx, 0.2)
    );
    assert!((d.eta - (1.7f64 / 1.1) as f32).abs() < 1e-6, "{}", d.eta);
    assert_eq!(d.specular_reflectance, Vec3::splat(0.5));
    assert_eq!(d.specular_transmittance, Vec3::splat(0.8));
}

#[test]
fn roughdielectric_refuses_what_it_cannot_render() {
    for (bsdf, needle) in [
        (
            "<float name=\"alpha_u\" value=\"0.1\"/><float name=\"alpha_v\" value=\"0.3\"/>",
            "anisotropic roughness",
        ),
        (
            "<texture type=\"bitmap\" name=\"alpha\"><string name=\"filename\" value=\"a.png\"/></texture>",
            "'alpha' must be a float, not <texture>",
        ),
        (
            "<float name=\"int_ior\" value=\"1.2\"/><float name=\"ext_ior\" value=\"1.2\"/>",
            "index-matched",
        ),
        (
            "<string name=\"distribution\" value=\"phong\"/>",
            "distribution 'phong'",
        ),
        (
            "<rgb name=\"specular_transmittance\" value=\"1.2, 1, 1\"/>",
            "specular_transmittance",
        ),
    ] {
        let e = format!("{:#}", rough_dielectric_of(bsdf, "3.0.0").unwrap_err());
        assert!(e.contains("s.xml:") && e.contains(needle), "{bsdf}: {e}");
    }
}

#[test]
fn roughdielectric_survives_export() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let original = root().join("scenes/mitsuba-hand/rough-glass.xml");
    ok(&wisp(
        d,
        &[
            "export",
            &original.display().to_string(),
            "--mitsuba",
            "out",
        ],
    ));
    let lobes = |s: &Scene| -> Vec<RoughDielectric> {
        s.materials
            .iter()
            .filter_map(|m| match &m.bsdf {
                Material::RoughDielectric(r) => Some(r.clone()),
                _ => None,
            })
            .collect()
    };
    let a = lobes(&load_scene(&original).unwrap());
    let b = lobes(&load_scene(&d.join("out/scene.xml")).unwrap());
    assert_eq!(a.len(), 3, "{a:?}");
    assert_eq!(a, b);
}
