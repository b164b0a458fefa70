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

/// Mitsuba gives a shape without a BSDF a diffuse of 0.5, and a black one if it emits: a
/// light reflects nothing unless its file says so.
#[test]
fn an_emitter_without_a_bsdf_is_black() {
    let body = "<shape type=\"rectangle\" id=\"plain\"/>\
                <shape type=\"rectangle\" id=\"light\"><transform name=\"to_world\"><translate z=\"-2\"/></transform>\
                <emitter type=\"area\"><rgb name=\"radiance\" value=\"2\"/></emitter></shape>";
    let s = load_text(&scene_xml(CAMERA, body)).unwrap();
    let kd = |name: &str| {
        let object = s.objects.iter().position(|o| o == name).unwrap() as u32;
        let t = (0..s.triangle_count())
            .find(|&t| s.tri_object[t] == object)
            .unwrap();
        match &s.materials[s.tri_material[t] as usize].bsdf {
            Material::Lambert(l) => l.kd,
            other => panic!("{name}: {other:?}"),
        }
    };
    assert_eq!(kd("plain"), Vec3::splat(0.5));
    assert_eq!(kd("light"), Vec3::ZERO);
}

/// An anisotropic lobe gets the surface's `dp_du` at each hit: on a rectangle turned by 30
/// degrees about its normal, the direction of its u axis.
#[test]
fn an_anisotropic_lobe_follows_the_surfaces_u_axis() {
    let body = "<shape type=\"rectangle\"><transform name=\"to_world\"><rotate z=\"1\" angle=\"30\"/></transform>\
                <bsdf type=\"roughconductor\"><float name=\"alpha_u\" value=\"0.05\"/>\
                <float name=\"alpha_v\" value=\"0.3\"/></bsdf></shape>";
    let s = load_text(&scene_xml(CAMERA, body)).unwrap();
    let (sin, cos) = 30f32.to_radians().sin_cos();
    for (prim, b1, b2) in [(0, 0.2, 0.3), (1, 0.6, 0.1)] {
        let mut sp = point(&s, prim, b1, b2);
        match &*s.bsdf(&mut sp, Vec3::Z) {
            Material::RoughConductor(c) => {
                let t = c.tangent.normalize();
                assert!((t - Vec3::new(cos, sin, 0.0)).length() < 1e-5, "{t}");
                assert_eq!(
                    (c.distribution.alpha_u, c.distribution.alpha_v),
                    (0.05, 0.3)
                );
            }
            other => panic!("{other:?}"),
        }
    }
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
    let reflectance = |mut sp: wisp::scene::SurfacePoint| match &*s.bsdf(&mut sp, front) {
        Material::Lambert(l) => l.kd,
        other => panic!("{other:?}"),
    };
    let red = reflectance(point(&s, 0, 0.01, 0.01));
    let blue = reflectance(point(&s, 0, 0.98, 0.01));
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
        let mut sp = point(&s, prim(name), 0.3, 0.3);
        assert!(
            matches!(&*s.bsdf(&mut sp, Vec3::Z), Material::Lambert(_)),
            "{name}"
        );
        let back = s.bsdf(&mut sp, -Vec3::Z);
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

/// Mean and standard error of the pixels' first channel.
fn mean_and_se(img: &[Vec3]) -> (f64, f64) {
    let values: Vec<f64> = img.iter().map(|p| p.x as f64).collect();
    common::mean_and_standard_error(&values)
}

/// A mask is alpha-tested in the traversal: its triangles are the soup's filtered ones, a hit
/// that counts meets the inner lobe alone, and the images are the mask's expectation: a black
/// mask of opacity 0.3 passes 0.7 of what lies behind it, to the camera and to shadow rays.
#[test]
fn masks_are_alpha_tested_and_pass_their_transparency() {
    let dir = tempfile::tempdir().unwrap();
    let black_mask = "<shape type=\"rectangle\" id=\"mask\"><transform name=\"to_world\"><scale value=\"3\"/></transform>\
        <bsdf type=\"mask\"><float name=\"opacity\" value=\"0.3\"/><bsdf type=\"twosided\"><bsdf type=\"diffuse\">\
        <rgb name=\"reflectance\" value=\"0\"/></bsdf></bsdf></bsdf></shape>";
    // A light behind the mask, filling the view.
    let backlight = "<shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"4\"/><translate z=\"-1\"/></transform>\
        <emitter type=\"area\"><rgb name=\"radiance\" value=\"1\"/></emitter></shape>";
    let text = scene_xml(CAMERA, &format!("{black_mask}{backlight}"));
    let s = load_text(&text).unwrap();
    let mask_object = s.objects.iter().position(|o| o == "mask").unwrap() as u32;
    let soup = s.soup();
    let filtered = soup
        .filtered
        .as_ref()
        .expect("the mask's triangles are filtered");
    let expected: Vec<u32> = (0..s.triangle_count() as u32)
        .filter(|&t| s.tri_object[t as usize] == mask_object)
        .collect();
    assert_eq!(filtered.prims, expected);
    let mut sp = point(&s, expected[0], 0.2, 0.2);
    assert!(
        matches!(&*s.bsdf(&mut sp, Vec3::Z), Material::Lambert(l) if l.kd == Vec3::ZERO),
        "a counted hit meets the inner lobe"
    );
    let path = write(dir.path(), "seen.xml", &text);
    let seen = render(
        dir.path(),
        &path.display().to_string(),
        "seen.exr",
        &["--method", "pt", "--passes", "8"],
    );
    let (mean, se) = mean_and_se(&seen);
    assert!(se > 0.0 && (mean - 0.7).abs() < 5.0 * se, "{mean} ± {se}");

    // A floor lit from above through the mask, which the camera also looks through: 0.7 of
    // the light reaches the floor and 0.7 of that the camera, against the same scene without
    // the mask.
    let lit = |mask: &str, name: &str| {
        let body = format!(
            "{mask}<shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"0.3\"/><rotate x=\"1\" angle=\"180\"/><translate z=\"1\"/></transform>\
             <emitter type=\"area\"><rgb name=\"radiance\" value=\"20\"/></emitter></shape>\
             <shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"4\"/><translate z=\"-1\"/></transform>\
             <bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.5\"/></bsdf></shape>"
        );
        let path = write(dir.path(), name, &scene_xml(CAMERA, &body));
        let img = render(
            dir.path(),
            &path.display().to_string(),
            &format!("{name}.exr"),
            &["--method", "pt", "--passes", "8"],
        );
        mean_and_se(&img)
    };
    let (masked, se_masked) = lit(black_mask, "masked.xml");
    let (plain, se_plain) = lit("", "plain.xml");
    let se = (se_masked.powi(2) + (0.49 * se_plain).powi(2)).sqrt();
    assert!(
        (masked - 0.49 * plain).abs() < 5.0 * se,
        "{masked} ± {se_masked} against 0.49 x ({plain} ± {se_plain})"
    );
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
    let scenes = common::shared_scenes();
    for f in common::BITTERLI_FILES {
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
            scene_xml(CAMERA, "<shape type=\"bsplinecurve\"/>"),
            PLY.into(),
            vec!["s.xml:6: <shape type=\"bsplinecurve\">"],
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

/// `bumpmap` and `normalmap` on a rectangle against Mitsuba 3.9.1 (values printed by
/// scripts/mitsuba-perturbation-reference.py from the same files): `eval` times the cosine about
/// the perturbed normal, and `pdf`, for two eye directions (one grazing, where the bump map's
/// normal is mirrored) and five light directions (one between the two tangent planes, one where
/// the shadowing term halves the normal map's response).
#[test]
fn bump_and_normal_maps_agree_with_mitsuba() {
    let dir = tempfile::tempdir().unwrap();
    image::RgbImage::from_raw(2, 1, vec![0, 0, 0, 51, 51, 51])
        .unwrap()
        .save(dir.path().join("h.png"))
        .unwrap();
    image::RgbImage::from_raw(1, 1, vec![204, 128, 229])
        .unwrap()
        .save(dir.path().join("n.png"))
        .unwrap();
    let eyes = [Vec3::Z, Vec3::new(0.95, 0.0, 0.1)];
    let lights = [
        Vec3::Z,
        Vec3::new(0.6, 0.0, 0.8),
        Vec3::new(-0.6, 0.0, 0.8),
        Vec3::new(0.0, 0.6, 0.8),
        Vec3::new(0.995, 0.0, 0.0999),
    ];
    // (eval, pdf) per eye, per light.
    let bump = [
        [
            (0.249703, 0.312129),
            (0.169679, 0.212247),
            (0.229565, 0.287158),
            (0.199622, 0.249703),
            (0.0, 0.0),
        ],
        [
            (0.249703, 0.312129),
            (0.229565, 0.287158),
            (0.169679, 0.212247),
            (0.199622, 0.249703),
            (0.067145, 0.093295),
        ],
    ];
    let normal = [
        (0.203356, 0.254194),
        (0.252152, 0.318307),
        (0.070031, 0.088405),
        (0.161687, 0.204107),
        (0.090097, 0.216021),
    ];
    let textures = [
        ("bumpmap", "<texture name=\"height\" type=\"bitmap\"><string name=\"filename\" value=\"h.png\"/><boolean name=\"raw\" value=\"true\"/></texture>"),
        ("normalmap", "<texture name=\"normalmap\" type=\"bitmap\"><string name=\"filename\" value=\"n.png\"/><boolean name=\"raw\" value=\"true\"/></texture>"),
    ];
    for (kind, texture) in textures {
        let body = format!(
            "<shape type=\"rectangle\"><bsdf type=\"{kind}\">{texture}\
             <bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.8\"/></bsdf></bsdf></shape>"
        );
        let path = write(
            dir.path(),
            &format!("{kind}.xml"),
            &scene_xml(CAMERA, &body),
        );
        let s = load_scene(&path).unwrap();
        assert!(s.vpl_unsupported().is_none());
        assert!(s.has_shading_normals() && s.beyond_own_model().is_some());
        for (e, eye) in eyes.iter().enumerate() {
            for (l, light) in lights.iter().enumerate() {
                let (eye, light) = (eye.normalize(), light.normalize());
                // (0.2, -0.2, 0) in the rectangle's first triangle: uv (0.6, 0.4).
                let mut sp = point(&s, 0, 0.2, 0.4);
                let bsdf = s.bsdf(&mut sp, eye);
                let got = (
                    bsdf.eval(sp.ns, light, eye).x * sp.ns.dot(light).abs(),
                    bsdf.pdf(sp.ns, light, eye),
                );
                let want = if kind == "bumpmap" {
                    bump[e][l]
                } else {
                    normal[l]
                };
                assert!(
                    (got.0 - want.0).abs() < 2e-5 && (got.1 - want.1).abs() < 2e-5,
                    "{kind}, eye {eye}, light {light}: {got:?} against Mitsuba's {want:?}"
                );
            }
        }
    }
}

/// The vertex indices of the object named `name`, each once, in first-use order.
fn object_vertex_ids(scene: &Scene, name: &str) -> Vec<usize> {
    let object = scene.objects.iter().position(|o| o == name).unwrap() as u32;
    let mut ids = Vec::new();
    for t in (0..scene.triangle_count()).filter(|&t| scene.tri_object[t] == object) {
        for i in scene.indices[t] {
            if !ids.contains(&(i as usize)) {
                ids.push(i as usize);
            }
        }
    }
    ids
}

/// A scene reading both shapes of tests/data/two-shapes.serialized (written by
/// scripts/serialized-test-data.py and read back there by Mitsuba 3), in Mitsuba 3 or 0.6
/// spelling.
fn serialized_scene(version: &str, index: &str, to_world: &str) -> String {
    let body = format!(
        "<shape type=\"serialized\" id=\"q\"><string name=\"filename\" value=\"m.serialized\"/>\
         <transform name=\"{to_world}\"><scale x=\"2\"/></transform></shape>\n\
         <shape type=\"serialized\" id=\"t\"><string name=\"filename\" value=\"m.serialized\"/>\
         <integer name=\"{index}\" value=\"1\"/></shape>"
    );
    scene_xml(CAMERA, &body).replace("3.0.0", version)
}

#[test]
fn serialized_meshes_read_as_mitsuba_3_reads_them() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        root().join("tests/data/two-shapes.serialized"),
        dir.path().join("m.serialized"),
    )
    .unwrap();
    for (version, index, to_world) in [
        ("3.0.0", "shape_index", "to_world"),
        ("0.6.0", "shapeIndex", "toWorld"),
    ] {
        let path = write(
            dir.path(),
            "s.xml",
            &serialized_scene(version, index, to_world),
        );
        let s = load_scene(&path).unwrap();
        // Shape 0, scaled by 2 in x: positions scaled, normals by the inverse transpose
        // (x halved, then normalised), texture coordinates as stored.
        let quad = object_vertex_ids(&s, "q");
        let want = [
            (Vec3::new(-2.0, -1.0, 0.5), Vec3::Z, (0.0, 0.0)),
            (
                Vec3::new(2.0, -1.0, 0.5),
                Vec3::new(0.0, 0.6, 0.8),
                (1.0, 0.0),
            ),
            (Vec3::new(2.0, 1.0, 0.5), Vec3::Z, (1.0, 1.0)),
            (
                Vec3::new(-2.0, 1.0, 0.5),
                Vec3::new(0.3, 0.0, 0.8).normalize(),
                (0.25, 0.75),
            ),
        ];
        assert_eq!(quad.len(), 4, "{version}");
        for (p, n, uv) in want {
            let i = *quad
                .iter()
                .find(|&&i| s.positions[i] == p)
                .unwrap_or_else(|| panic!("{version}: no vertex {p}"));
            assert!((s.vertex_normals[i] - n).length() < 1e-6, "{version}: {p}");
            assert_eq!(s.uvs[i], glam::Vec2::new(uv.0, uv.1), "{version}: {p}");
        }
        // Shape 1 (doubles, colours skipped): its vertices rounded to f32, one triangle.
        let tri = object_vertices(&s, "t");
        let want = [
            Vec3::new(0.1, 0.2, 0.3),
            Vec3::new(2.5, 0.125, -1.0),
            Vec3::new(0.0, 3.0, (1.0f64 / 3.0) as f32),
        ];
        assert_eq!(tri.len(), 3);
        assert!(want.iter().all(|w| tri.contains(w)), "{version}: {tri:?}");
    }
    // Errors name the scene's line and the file.
    let bad =
        serialized_scene("3.0.0", "shape_index", "to_world").replace("value=\"1\"", "value=\"2\"");
    let e = format!(
        "{:#}",
        load_scene(&write(dir.path(), "s.xml", &bad)).unwrap_err()
    );
    assert!(
        e.contains("s.xml:7: <shape type=\"serialized\">")
            && e.contains("m.serialized: shape_index 2 is out of range (the file has 2 shapes)"),
        "{e}"
    );
    let negative = bad.replace("value=\"2\"", "value=\"-1\"");
    let e = format!(
        "{:#}",
        load_scene(&write(dir.path(), "s.xml", &negative)).unwrap_err()
    );
    assert!(
        e.contains("s.xml:7: <integer name=\"shape_index\">") && e.contains("must be 0 or more"),
        "{e}"
    );
    std::fs::write(dir.path().join("m.serialized"), b"PK\x03\x04 not a mesh").unwrap();
    let e = format!("{:#}", load_scene(&dir.path().join("s.xml")).unwrap_err());
    assert!(
        e.contains("s.xml:6: <shape type=\"serialized\">")
            && e.contains("m.serialized: byte 0: format id 0x4B50"),
        "{e}"
    );
}

/// Total area of the object named `name`.
fn object_area(scene: &Scene, name: &str) -> f64 {
    let object = scene.objects.iter().position(|o| o == name).unwrap() as u32;
    (0..scene.triangle_count())
        .filter(|&t| scene.tri_object[t] == object)
        .map(|t| scene.areas[t] as f64)
        .sum()
}

#[test]
fn disks_are_mitsubas_unit_disk_with_its_area_uvs_and_power() {
    use std::f64::consts::{PI, TAU};
    let body = "<shape type=\"disk\" id=\"d\"><transform name=\"to_world\"><scale value=\"0.5\"/><translate z=\"1\"/></transform>\
                <emitter type=\"area\"><rgb name=\"radiance\" value=\"3\"/></emitter></shape>\
                <shape type=\"disk\" id=\"f\"><boolean name=\"flip_normals\" value=\"true\"/><transform name=\"to_world\"><translate z=\"-1\"/></transform></shape>";
    let s = load_text(&scene_xml(CAMERA, body)).unwrap();
    // The tessellation keeps the area (to f32 rounding of 128 triangle areas).
    assert!(
        (object_area(&s, "d") - PI / 4.0).abs() < 1e-5,
        "{}",
        object_area(&s, "d")
    );
    assert!((object_area(&s, "f") - PI).abs() < 4e-5);
    assert!(object_normals(&s, "d").iter().all(|n| *n == Vec3::Z));
    assert!(object_normals(&s, "f").iter().all(|n| *n == -Vec3::Z));
    // Vertices on the circle to the tessellation's 2.01e-4 (its radius is scaled to keep the
    // area), texture coordinates (r, phi / 2 pi).
    for i in object_vertex_ids(&s, "d") {
        let p = (s.positions[i] - Vec3::Z).as_dvec3() * 2.0;
        let uv = s.uvs[i];
        let r = p.length();
        if uv.x == 0.0 {
            assert!(r < 1e-6);
            continue;
        }
        assert!(uv.x == 1.0 && (1.0..1.0 + 2.1e-4).contains(&r), "{p} {uv}");
        let phi = p.y.atan2(p.x).rem_euclid(TAU) / TAU;
        let seam = !(1e-6..=1.0 - 1e-6).contains(&phi);
        assert!(
            (phi - uv.y as f64).abs() < 1e-6 || (seam && (uv.y == 0.0 || uv.y == 1.0)),
            "{p}: {uv} against phi {phi}"
        );
    }
    // Its power: pi L A, each photon carrying all of it (one emitter, uniform radiance).
    let lights = wisp::scene::lights::Lights::new(&s, wisp::options::LightSelection::Power);
    for u in [(0.1, 0.2), (0.7, 0.9), (0.5, 0.33)] {
        let e = lights
            .sample_emission(
                &s,
                glam::Vec2::new(u.0, u.1),
                glam::Vec2::new(u.1, u.0),
                &mut wisp::sampling::Rng::new(1, 0, 0, wisp::sampling::Purpose::Test),
            )
            .unwrap();
        let want = PI * 3.0 * PI / 4.0;
        assert!(
            e.power
                .to_array()
                .iter()
                .all(|&c| (c as f64 - want).abs() < 1e-4 * want),
            "{} against {want}",
            e.power
        );
    }
}

#[test]
fn cylinders_are_open_with_outward_normals_and_mitsubas_uvs() {
    use std::f64::consts::TAU;
    let body = "<shape type=\"cylinder\" id=\"c\"><point name=\"p0\" value=\"1, 0, 0\"/><point name=\"p1\" value=\"1, 0, 2\"/>\
                <float name=\"radius\" value=\"0.5\"/></shape>\
                <shape type=\"cylinder\" id=\"i\"><boolean name=\"flip_normals\" value=\"true\"/>\
                <transform name=\"to_world\"><scale z=\"3\"/><rotate x=\"1\" angle=\"90\"/></transform></shape>";
    let s = load_text(&scene_xml(CAMERA, body)).unwrap();
    // Area 2 pi r l, kept by the tessellation; open ends: every vertex on the mantle.
    assert!((object_area(&s, "c") - TAU * 0.5 * 2.0).abs() < 4e-5);
    assert!((object_area(&s, "i") - TAU * 3.0).abs() < 1e-4);
    let axis = glam::DVec3::new(1.0, 0.0, 0.0);
    for i in object_vertex_ids(&s, "c") {
        let p = s.positions[i].as_dvec3();
        let radial = glam::DVec3::new(p.x - axis.x, p.y, 0.0);
        assert!((0.5..0.5 + 1e-4).contains(&radial.length()), "{p}");
        assert!(p.z == 0.0 || p.z == 2.0, "{p}");
        // The exact outward normal.
        let n = s.vertex_normals[i].as_dvec3();
        assert!((n - radial.normalize()).length() < 1e-6, "{p}: {n}");
        // (phi / 2 pi, z / length), phi from +x (Mitsuba's frame about +z).
        let uv = s.uvs[i];
        let phi = radial.y.atan2(radial.x).rem_euclid(TAU) / TAU;
        let seam = !(1e-6..=1.0 - 1e-6).contains(&phi);
        assert!((phi - uv.x as f64).abs() < 1e-6 || (seam && (uv.x == 0.0 || uv.x == 1.0)));
        assert_eq!(uv.y as f64, p.z / 2.0);
    }
    let outward = |name: &str, sign: f64| {
        let object = s.objects.iter().position(|o| o == name).unwrap() as u32;
        for t in (0..s.triangle_count()).filter(|&t| s.tri_object[t] == object) {
            let [a, b, c] = s.triangle(t as u32).map(|v| v.as_dvec3());
            let centre = (a + b + c) / 3.0;
            // The axis point nearest the centroid, for either cylinder.
            let (p0, d) = if name == "c" {
                (axis, glam::DVec3::Z)
            } else {
                (glam::DVec3::ZERO, -glam::DVec3::Y)
            };
            let foot = p0 + d * (centre - p0).dot(d);
            assert!(
                sign * s.normals[t].as_dvec3().dot(centre - foot) > 0.0,
                "{name}: triangle {t} faces the wrong way"
            );
        }
    };
    outward("c", 1.0);
    // Flipped, and rotated so that its axis (scaled to length 3) runs along -y.
    outward("i", -1.0);
    assert!(object_vertex_ids(&s, "i")
        .iter()
        .all(|&i| (s.vertex_normals[i].as_dvec3().dot(glam::DVec3::Y)).abs() < 1e-6));
    // An oblique axis: phi is measured from the first tangent of Mitsuba's frame about it,
    // here Mitsuba 3.9.1's own (scripts/round-shapes-check.py prints it, and checks the uvs of
    // hits against this convention).
    let oblique = "<shape type=\"cylinder\" id=\"o\"><point name=\"p0\" value=\"1, 2, 3\"/>\
                   <point name=\"p1\" value=\"1.72, 2.96, 4.6\"/><float name=\"radius\" value=\"0.5\"/></shape>";
    let o = load_text(&scene_xml(CAMERA, oblique)).unwrap();
    let (p0, a) = (
        glam::DVec3::new(1.0, 2.0, 3.0),
        glam::DVec3::new(0.36, 0.48, 0.8),
    );
    let (fs, ft) = (
        glam::DVec3::new(0.928, -0.096, -0.36),
        glam::DVec3::new(-0.096, 0.872, -0.48),
    );
    for i in object_vertex_ids(&o, "o") {
        let q = o.positions[i].as_dvec3() - p0;
        let r = q - a * q.dot(a);
        let phi = r.dot(ft).atan2(r.dot(fs)).rem_euclid(TAU) / TAU;
        let seam = !(1e-6..=1.0 - 1e-6).contains(&phi);
        let uv = o.uvs[i];
        assert!(
            (phi - uv.x as f64).abs() < 1e-5 || (seam && (uv.x == 0.0 || uv.x == 1.0)),
            "{q}: {uv} against phi {phi}"
        );
        assert!((q.dot(a) / 2.0 - uv.y as f64).abs() < 1e-5);
    }
    // Scaled unevenly across its axis, it would no longer be round: refused.
    let oval = "<shape type=\"cylinder\">\n<transform name=\"to_world\"><scale x=\"2\"/></transform></shape>";
    let e = format!("{:#}", load_text(&scene_xml(CAMERA, oval)).unwrap_err());
    assert!(
        e.contains("s.xml:7: <transform name=\"to_world\">")
            && e.contains("bad to_world for a cylinder"),
        "{e}"
    );
}

/// A diffuse unit square (Mitsuba's `rectangle`, facing +z, reflectance 0.6) seen from
/// (0, 0, 5) on a 40 x 40 film with a box filter, lit by `emitter` alone.
fn lit_square(emitter: &str) -> String {
    lit_square_seen_by("perspective", "", "", emitter)
}

/// [`lit_square`] through a `sensor` of that type, with `lens` among its properties and
/// `film` among its film's.
fn lit_square_seen_by(sensor: &str, lens: &str, film: &str, emitter: &str) -> String {
    format!(
        "<scene version=\"3.0.0\">\n<sensor type=\"{sensor}\">{CAMERA}{lens}\n\
         <film type=\"hdrfilm\"><integer name=\"width\" value=\"40\"/><integer name=\"height\" value=\"40\"/>\
         {film}<rfilter type=\"box\"/></film>\n</sensor>\n\
         <shape type=\"rectangle\"><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.6\"/></bsdf></shape>\n\
         {emitter}\n</scene>\n"
    )
}

#[test]
fn a_directional_light_gives_a_diffuse_plane_e_cos_albedo_over_pi() {
    // Light travelling along (0, -1/2, -sqrt(3)/2) meets the square's +z normal at 30
    // degrees: every point of it reflects E cos 30 rho / pi, and nothing else lights it (one
    // plane, no environment), so the image is exact up to rounding.
    let dir = tempfile::tempdir().unwrap();
    let d = "0, -0.5, -0.8660254";
    let by_direction = format!(
        "<emitter type=\"directional\"><vector name=\"direction\" value=\"{d}\"/>\
         <rgb name=\"irradiance\" value=\"1, 2, 3\"/></emitter>"
    );
    let by_to_world = format!(
        "<emitter type=\"directional\"><transform name=\"to_world\"><lookat origin=\"0, 0, 0\" \
         target=\"{d}\" up=\"0, 0, 1\"/></transform><rgb name=\"irradiance\" value=\"1, 2, 3\"/></emitter>"
    );
    let a = load_text(&lit_square(&by_direction)).unwrap();
    let b = load_text(&lit_square(&by_to_world)).unwrap();
    let want = Vec3::new(0.0, -0.5, -0.866_025_4);
    for s in [&a, &b] {
        assert_eq!(s.directional_lights.len(), 1);
        let l = s.directional_lights[0];
        assert!((l.direction - want).length() < 1e-6, "{}", l.direction);
        assert_eq!(l.irradiance, Vec3::new(1.0, 2.0, 3.0));
        assert!(s.beyond_own_model().unwrap().contains("directional"));
    }
    let path = write(dir.path(), "sun.xml", &lit_square(&by_direction));
    let img = render(
        dir.path(),
        &path.display().to_string(),
        "sun.exr",
        &["--method", "pt", "--passes", "2"],
    );
    let expected = Vec3::new(1.0, 2.0, 3.0) * (0.866_025_4 * 0.6 / std::f32::consts::PI);
    for y in 12..28 {
        for x in 12..28 {
            let v = img[y * 40 + x];
            assert!(
                (v - expected).abs().max_element() < 1e-5 * expected.max_element(),
                "pixel ({x}, {y}): {v} instead of {expected}"
            );
        }
    }
    // Outside the square the rays leave the scene, and a directional light is not seen.
    assert_eq!(img[0], Vec3::ZERO);
    // A direction and a to_world together are refused, naming the line.
    let both = format!(
        "<emitter type=\"directional\"><vector name=\"direction\" value=\"{d}\"/>\
         <transform name=\"to_world\"><rotate x=\"1\" angle=\"10\"/></transform></emitter>"
    );
    let e = format!("{:#}", load_text(&lit_square(&both)).unwrap_err());
    assert!(e.contains("s.xml:") && e.contains("not both"), "{e}");
}

/// Mitsuba 3's spot profile: 1 within the beam, linear in angle to 0 at the cutoff.
fn spot_profile(theta: f64, beam: f64, cutoff: f64) -> f64 {
    if theta >= cutoff {
        0.0
    } else if theta <= beam {
        1.0
    } else {
        (cutoff - theta) / (cutoff - beam)
    }
}

#[test]
fn a_spot_light_falls_off_as_mitsuba_3_defines_it() {
    // A spot 2 above the square's centre, pointing down, cutoff 30 and beam 15 degrees: the
    // beam's edge is 0.54 from the centre and the cutoff's 1.15, so the square shows the
    // whole ramp. Each pixel is compared with the mean over the pixel of
    // I f(theta) cos / d^2 rho / pi (a 16 x 16 grid), within 5 standard errors of the
    // render's mean of uniform pixel samples (from the grid's spread) and the grid's own
    // error.
    let dir = tempfile::tempdir().unwrap();
    let spot = "<emitter type=\"spot\"><rgb name=\"intensity\" value=\"10, 20, 5\"/>\
        <float name=\"cutoff_angle\" value=\"30\"/><float name=\"beam_width\" value=\"15\"/>\
        <transform name=\"to_world\"><lookat origin=\"0, 0, 2\" target=\"0, 0, 0\" up=\"0, 1, 0\"/></transform></emitter>";
    let text = lit_square(spot);
    let scene = load_text(&text).unwrap();
    assert_eq!(scene.spot_lights.len(), 1);
    assert!(scene.beyond_own_model().unwrap().contains("spot"));
    let path = write(dir.path(), "spot.xml", &text);
    let passes = 64;
    let img = render(
        dir.path(),
        &path.display().to_string(),
        "spot.exr",
        &[
            "--method",
            "pt",
            "--passes",
            "64",
            "--samples-per-pass",
            "1",
        ],
    );
    let (beam, cutoff) = (15f64.to_radians(), 30f64.to_radians());
    let light = DVec3::new(0.0, 0.0, 2.0);
    let cam = &scene.camera;
    let intensity = DVec3::new(10.0, 20.0, 5.0);
    let (mut ramp, mut dark, mut full) = (0, 0, 0);
    for py in 10..30u32 {
        for px in 10..30u32 {
            let n = 16;
            let mut values = Vec::new();
            for j in 0..n {
                for i in 0..n {
                    let r = glam::Vec2::new(
                        px as f32 + (i as f32 + 0.5) / n as f32,
                        py as f32 + (j as f32 + 0.5) / n as f32,
                    );
                    let d = cam.direction(r).as_dvec3();
                    let o = cam.position.as_dvec3();
                    let p = o + d * (-o.z / d.z);
                    assert!(
                        p.x.abs() < 1.0 && p.y.abs() < 1.0,
                        "pixel ({px}, {py}) leaves the square"
                    );
                    let to = light - p;
                    let dist = to.length();
                    let theta = ((light.z - p.z) / dist).clamp(-1.0, 1.0).acos();
                    let cos = to.z / dist;
                    values.push(
                        spot_profile(theta, beam, cutoff) * cos / (dist * dist) * 0.6
                            / std::f64::consts::PI,
                    );
                }
            }
            let (m, _) = common::mean_and_standard_error(&values);
            let sd =
                (values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / values.len() as f64).sqrt();
            // The profile is continuous (only its slope jumps), so the grid's midpoint rule
            // is good to well under a thousandth.
            let grid_error = 1e-3 * m;
            let v = img[(py * 40 + px) as usize].as_dvec3();
            for c in 0..3 {
                let want = intensity[c] * m;
                let tol = 5.0 * intensity[c] * sd / (passes as f64).sqrt()
                    + intensity[c] * grid_error
                    + 1e-6;
                assert!(
                    (v[c] - want).abs() <= tol,
                    "pixel ({px}, {py}) channel {c}: {} instead of {want} (tolerance {tol})",
                    v[c]
                );
            }
            if values.iter().all(|&v| v == 0.0) {
                dark += 1;
            } else if sd > 0.05 * m {
                ramp += 1;
            } else {
                full += 1;
            }
        }
    }
    // The window spans all three parts of the profile.
    assert!(
        dark > 0 && ramp > 20 && full > 20,
        "{dark} dark, {ramp} ramp, {full} full"
    );
}

const SPOT: &str = "<emitter type=\"spot\"><rgb name=\"intensity\" value=\"10, 20, 5\"/>\
    <float name=\"cutoff_angle\" value=\"30\"/><float name=\"beam_width\" value=\"15\"/>\
    <transform name=\"to_world\"><lookat origin=\"0, 0, 2\" target=\"0, 0, 0\" up=\"0, 1, 0\"/></transform></emitter>";

/// Renders the Mitsuba text `text` at its own resolution with the path tracer.
fn render_own_size(dir: &Path, name: &str, text: &str, passes: &str) -> wisp::film::Image {
    let path = write(dir, &format!("{name}.xml"), text);
    let out = format!("{name}.exr");
    ok(&wisp(
        dir,
        &[
            "render",
            &path.display().to_string(),
            "-o",
            &out,
            "--quiet",
            "--method",
            "pt",
            "--passes",
            passes,
            "--samples-per-pass",
            "1",
        ],
    ));
    wisp::film::Image::read_exr(&dir.join(out)).unwrap()
}

#[test]
fn a_thin_lens_of_aperture_zero_is_the_pinhole_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let pinhole = render_own_size(dir.path(), "pinhole", &lit_square(SPOT), "4");
    let lens =
        "<float name=\"aperture_radius\" value=\"0\"/><float name=\"focus_distance\" value=\"3\"/>";
    let text = lit_square_seen_by("thinlens", lens, "", SPOT);
    let thin = render_own_size(dir.path(), "thin", &text, "4");
    assert_eq!(pinhole.pixels, thin.pixels);
    // With an aperture the image changes (the square's edge blurs) but keeps its mean light
    // roughly: the square is in the frame either way.
    let lens = "<float name=\"aperture_radius\" value=\"0.3\"/><float name=\"focus_distance\" value=\"2\"/>";
    let text = lit_square_seen_by("thinlens", lens, "", SPOT);
    let scene = load_text(&text).unwrap();
    let l = scene.camera.lens.unwrap();
    assert_eq!((l.aperture_radius, l.focus_distance), (0.3, 2.0));
    let blurred = render_own_size(dir.path(), "blurred", &text, "4");
    assert_ne!(pinhole.pixels, blurred.pixels);
    // A thin lens without an aperture radius is refused, naming the sensor's line.
    let e = format!(
        "{:#}",
        load_text(&lit_square_seen_by("thinlens", "", "", SPOT)).unwrap_err()
    );
    assert!(
        e.contains("s.xml:2:") && e.contains("aperture_radius"),
        "{e}"
    );
}

/// `m` as a Mitsuba `<matrix>` (row-major), every entry printed exactly.
fn matrix_xml(name: &str, m: &glam::DMat4) -> String {
    let v: Vec<String> = m
        .transpose()
        .to_cols_array()
        .iter()
        .map(|x| format!("{x}"))
        .collect();
    format!(
        "<transform name=\"{name}\"><matrix value=\"{}\"/></transform>",
        v.join(" ")
    )
}

#[test]
fn instances_render_as_their_shapes_written_out() {
    use glam::DMat4;
    // Transforms with exact products, so that the instance (composed as instance x shape)
    // and the plain shape (given the product) have the same bits.
    let shapes = [
        (
            "cube",
            DMat4::from_scale_rotation_translation(
                glam::DVec3::splat(0.25),
                glam::DQuat::IDENTITY,
                glam::DVec3::new(0.0, -0.5, 0.0),
            ),
            "<rgb name=\"reflectance\" value=\"0.8, 0.2, 0.1\"/>",
        ),
        (
            "sphere",
            DMat4::from_translation(glam::DVec3::new(0.0, 0.25, 0.5))
                * DMat4::from_scale(glam::DVec3::splat(0.5)),
            "<rgb name=\"reflectance\" value=\"0.1, 0.7, 0.3\"/>",
        ),
    ];
    // A quarter turn about y (exact in binary), and a halving with a shift.
    let quarter = DMat4::from_cols_array(&[
        0.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.75, 0.0, 0.0, 1.0,
    ]);
    let instances = [
        quarter,
        DMat4::from_translation(glam::DVec3::new(-0.75, 0.5, 0.0))
            * DMat4::from_scale(glam::DVec3::splat(0.5)),
    ];
    let light = "<shape type=\"rectangle\"><transform name=\"to_world\"><rotate x=\"1\" angle=\"90\"/><translate y=\"2\"/></transform>\
                 <emitter type=\"area\"><rgb name=\"radiance\" value=\"4\"/></emitter></shape>\n\
                 <shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"3\"/><translate z=\"-1\"/></transform></shape>\n";
    let shape = |kind: &str, m: &DMat4, bsdf: &str| {
        format!(
            "<shape type=\"{kind}\">{}<bsdf type=\"diffuse\">{bsdf}</bsdf></shape>\n",
            matrix_xml("to_world", m)
        )
    };
    let mut grouped = format!("{light}<shape type=\"shapegroup\" id=\"g\">\n");
    for (kind, m, bsdf) in &shapes {
        grouped += &shape(kind, m, bsdf);
    }
    grouped += "</shape>\n";
    let mut plain = light.to_string();
    for i in &instances {
        grouped += &format!(
            "<shape type=\"instance\">{}<ref id=\"g\"/></shape>\n",
            matrix_xml("to_world", i)
        );
        for (kind, m, bsdf) in &shapes {
            plain += &shape(kind, &(*i * *m), bsdf);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a_path = write(d, "a.xml", &scene_xml(CAMERA, &grouped));
    write(d, "b.xml", &scene_xml(CAMERA, &plain));
    let a = load_scene(&a_path).unwrap();
    assert!(
        a.notes
            .iter()
            .any(|n| n.contains("shapegroup 'g': 2 instances expanded")),
        "{:?}",
        a.notes
    );
    assert!(
        a.objects
            .iter()
            .any(|o| o.starts_with("instance-line-") && o.ends_with("/cube-line-9")),
        "{:?}",
        a.objects
    );
    for args in [
        &["--method", "pt", "--passes", "2", "--seed", "3"][..],
        &["--passes", "2", "--light-paths", "300", "--seed", "3"][..],
    ] {
        let x = render(d, "a.xml", "a.exr", args);
        let y = render(d, "b.xml", "b.exr", args);
        assert!(
            x.iter().filter(|p| p.max_element() > 0.0).count() > 100,
            "{args:?}: black"
        );
        assert!(
            x.iter()
                .zip(&y)
                .all(|(p, q)| p.to_array().map(f32::to_bits) == q.to_array().map(f32::to_bits)),
            "{args:?}: the instances render differently from their shapes"
        );
    }
}

#[test]
fn a_crop_window_renders_the_same_pixels_as_the_whole_film() {
    // The window's pixels draw the random numbers of their place in the whole frame, so the
    // crop is the full render's window bit for bit; the image has the window's size.
    let dir = tempfile::tempdir().unwrap();
    let full = render_own_size(dir.path(), "full", &lit_square(SPOT), "4");
    let film = "<integer name=\"crop_offset_x\" value=\"8\"/><integer name=\"crop_offset_y\" value=\"13\"/>\
        <integer name=\"crop_width\" value=\"20\"/><integer name=\"crop_height\" value=\"9\"/>";
    let text = lit_square_seen_by("perspective", "", film, SPOT);
    let crop = render_own_size(dir.path(), "crop", &text, "4");
    assert_eq!((crop.width, crop.height), (20, 9));
    let mut lit = 0;
    for y in 0..9 {
        for x in 0..20 {
            let c = crop.pixels[y * 20 + x];
            assert_eq!(c, full.pixels[(y + 13) * 40 + x + 8], "pixel ({x}, {y})");
            lit += (c.max_element() > 0.0) as u32;
        }
    }
    assert!(lit > 100, "{lit} lit pixels");
    // The default width runs to the film's edge; a window past it is refused.
    let film = "<integer name=\"crop_offset_x\" value=\"30\"/>";
    let s = load_text(&lit_square_seen_by("perspective", "", film, SPOT)).unwrap();
    assert_eq!((s.camera.width, s.camera.height), (10, 40));
    let film =
        "<integer name=\"crop_offset_x\" value=\"30\"/><integer name=\"crop_width\" value=\"11\"/>";
    let e = format!(
        "{:#}",
        load_text(&lit_square_seen_by("perspective", "", film, SPOT)).unwrap_err()
    );
    assert!(e.contains("s.xml:") && e.contains("does not fit"), "{e}");
}

/// Mitsuba's checkerboard at `uv`: `color0` where both fractional parts are on the same side
/// of one half.
fn checker(uv: glam::DVec2, c0: Vec3, c1: Vec3) -> Vec3 {
    let f = uv - uv.floor();
    if (f.x > 0.5) == (f.y > 0.5) {
        c0
    } else {
        c1
    }
}

#[test]
fn mirroring_instances_keep_facing_and_groups_refuse_emitters() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        root().join("tests/data/two-shapes.serialized"),
        dir.path().join("m.serialized"),
    )
    .unwrap();
    let mesh =
        "<shape type=\"serialized\" id=\"q\"><string name=\"filename\" value=\"m.serialized\"/>";
    let mirror = "<transform name=\"to_world\"><scale z=\"-1\"/></transform>";
    let body = format!(
        "<shape type=\"shapegroup\" id=\"g\">{mesh}</shape></shape>\n\
         <shape type=\"instance\" id=\"i\">{mirror}<ref id=\"g\"/></shape>\n\
         {}{mirror}</shape>",
        mesh.replace("\"q\"", "\"plain\"")
    );
    let s = load_scene(&write(dir.path(), "s.xml", &scene_xml(CAMERA, &body))).unwrap();
    // Mitsuba's instance transforms the group's normal as a normal: the quad (facing +z) now
    // faces -z. A mesh's own mirroring to_world keeps its winding, so it still faces +z.
    assert!(object_vertices(&s, "i/q").iter().all(|v| v.z == -0.5));
    assert!(object_normals(&s, "i/q").iter().all(|n| *n == -Vec3::Z));
    assert!(object_normals(&s, "plain").iter().all(|n| *n == Vec3::Z));
    // Refusals name the element.
    for (body, needles) in [
        (
            "<shape type=\"shapegroup\" id=\"g\">\n<shape type=\"rectangle\">\n<emitter type=\"area\"/></shape></shape>",
            &["s.xml:8: <emitter type=\"area\">", "cannot emit"][..],
        ),
        (
            "<shape type=\"instance\">\n<ref id=\"r\"/></shape><shape type=\"rectangle\" id=\"r\"/>",
            &["s.xml:7: <ref>", "must name a shapegroup"][..],
        ),
        (
            "<shape type=\"instance\"/>",
            &["s.xml:6: <shape type=\"instance\">", "needs a shapegroup"][..],
        ),
    ] {
        let e = format!("{:#}", load_text(&scene_xml(CAMERA, body)).unwrap_err());
        assert!(needles.iter().all(|n| e.contains(n)), "{e}");
    }
}

#[test]
fn a_textured_area_emitter_shows_its_texture_and_lights_by_it() {
    // The rectangle [-1, 1]^2 (uv = ((x + 1) / 2, (y + 1) / 2)) emits a checkerboard of
    // 2 x 2 checks towards +z, where the camera is.
    let (c0, c1) = (Vec3::new(4.0, 1.0, 0.5), Vec3::new(0.5, 2.0, 3.0));
    let emitter = "<shape type=\"rectangle\"><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0\"/></bsdf>\
        <emitter type=\"area\"><texture type=\"checkerboard\" name=\"radiance\">\
        <rgb name=\"color0\" value=\"4, 1, 0.5\"/><rgb name=\"color1\" value=\"0.5, 2, 3\"/></texture></emitter></shape>";
    let text = format!(
        "<scene version=\"3.0.0\">\n<sensor type=\"perspective\">{CAMERA}\n\
         <film type=\"hdrfilm\"><integer name=\"width\" value=\"40\"/><integer name=\"height\" value=\"40\"/>\
         <rfilter type=\"box\"/></film>\n</sensor>\n{emitter}\n</scene>\n"
    );
    let scene = load_text(&text).unwrap();
    let m = scene.materials.iter().find(|m| m.is_emitter()).unwrap();
    assert_eq!(
        m.emission,
        0.5 * (c0 + c1),
        "light selection weighs the mean"
    );
    assert!(m.has_radiance_texture() && scene.vpl_unsupported().is_none());
    let uv_of = |p: DVec3| glam::DVec2::new(0.5 * (p.x + 1.0), 0.5 * (p.y + 1.0));

    // Seen directly: a pixel wholly inside one check is that check's colour exactly.
    let dir = tempfile::tempdir().unwrap();
    let img = render_own_size(dir.path(), "checks", &text, "2");
    let cam = &scene.camera;
    let (mut whole, mut seen) = (0, [false; 2]);
    for py in 0..40u32 {
        for px in 0..40u32 {
            let mut colours = Vec::new();
            for (i, j) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.5)] {
                let d = cam
                    .direction(glam::Vec2::new(px as f32 + i, py as f32 + j))
                    .as_dvec3();
                let o = cam.position.as_dvec3();
                let p = o + d * (-o.z / d.z);
                if p.x.abs() >= 1.0 || p.y.abs() >= 1.0 {
                    colours.push(Vec3::ZERO);
                } else {
                    colours.push(checker(uv_of(p), c0, c1));
                }
            }
            if colours.iter().all(|&c| c == colours[0]) && colours[0] != Vec3::ZERO {
                whole += 1;
                seen[(colours[0] == c1) as usize] = true;
                assert_eq!(
                    img.pixels[(py * 40 + px) as usize],
                    colours[0],
                    "pixel ({px}, {py})"
                );
            }
        }
    }
    assert!(
        whole > 200 && seen == [true, true],
        "{whole} pixels inside a check"
    );

    // Next-event estimation: every sampled point carries the texture's value there, and the
    // estimate of the irradiance at a point above the emitter matches a quadrature of the
    // texture (5 standard errors of the 64 x 64 stratified samples, an overestimate).
    let lights = wisp::scene::Lights::new(&scene, wisp::options::LightSelection::Power);
    let x = DVec3::new(0.3, 0.2, 1.5);
    let n = 64;
    let mut values = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let u = glam::Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
            let ls = lights.sample(&scene, u, || 0.5).unwrap();
            let p = ls.position.as_dvec3();
            assert_eq!(ls.emission, checker(uv_of(p), c0, c1), "at {p}");
            let to = p - x;
            let r2 = to.length_squared();
            let cos_l = -to.z / r2.sqrt(); // the emitter's normal is +z
            let cos_x = -to.z / r2.sqrt(); // the receiver faces -z, towards it
            values.push(ls.emission.as_dvec3() * (cos_l * cos_x / (r2 * ls.pdf as f64)));
        }
    }
    let q = 400;
    let mut quad = DVec3::ZERO;
    for j in 0..q {
        for i in 0..q {
            let p = DVec3::new(
                -1.0 + 2.0 * (i as f64 + 0.5) / q as f64,
                -1.0 + 2.0 * (j as f64 + 0.5) / q as f64,
                0.0,
            );
            let to = p - x;
            let r2 = to.length_squared();
            let le = checker(uv_of(p), c0, c1).as_dvec3();
            quad += le * (to.z * to.z / (r2 * r2)) * (4.0 / (q * q) as f64);
        }
    }
    for c in 0..3 {
        let v: Vec<f64> = values.iter().map(|v| v[c]).collect();
        let (mean, se) = common::mean_and_standard_error(&v);
        assert!(
            (mean - quad[c]).abs() < 5.0 * se + 2e-3 * quad[c],
            "channel {c}: {mean} ± {se} against {}",
            quad[c]
        );
    }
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
    // Different ones are kept: the lobe is oriented along the surface's dp_du per hit.
    let d = rough_dielectric_of(
        "<float name=\"alpha_u\" value=\"0.1\"/><float name=\"alpha_v\" value=\"0.3\"/>",
        "3.0.0",
    )
    .unwrap();
    assert_eq!((d.distribution.alpha_u, d.distribution.alpha_v), (0.1, 0.3));
    // Glass lets light through from both sides: no absorber behind it.
    let s = load_text(&scene_xml(
        CAMERA,
        "<shape type=\"rectangle\"><bsdf type=\"roughdielectric\"/></shape>",
    ))
    .unwrap();
    assert!(s.materials[0].bsdf.is_transmissive() && !s.materials[0].bsdf.is_dirac());
    assert_eq!(
        s.materials[0].bsdf.vpl_part(),
        wisp::material::VplPart::Nothing
    );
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
