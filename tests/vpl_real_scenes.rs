//! The VPL methods on the real-scene model: microfacet and plastic lobes, textures, shading
//! normals, glass, environment, spot and directional lights, `max_depth`. On small boxes of
//! each, every VPL method must converge to the path tracer within noise, and full-path
//! weighting, written for wisp's own material model, must refuse them with the reason.

mod common;

use common::{luminance, mean_and_standard_error, Run};
use std::path::Path;
use wisp::options::{Method, VplOptions};
use wisp::render::RenderOutput;
use wisp::scene::{load_scene, Scene};

/// A 24 x 24 camera at `origin` looking at `target`.
fn camera(origin: &str, target: &str, fov: u32) -> String {
    format!(
        "<sensor type=\"perspective\"><float name=\"fov\" value=\"{fov}\"/>\
         <transform name=\"to_world\"><lookat origin=\"{origin}\" target=\"{target}\" up=\"0, 1, 0\"/></transform>\
         <film type=\"hdrfilm\"><integer name=\"width\" value=\"24\"/><integer name=\"height\" value=\"24\"/>\
         <rfilter type=\"box\"/></film></sensor>"
    )
}

fn diffuse(rho: f32) -> String {
    format!("<bsdf type=\"twosided\"><bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"{rho}\"/></bsdf></bsdf>")
}

/// A sphere of `bsdf` on the floor of [`closed_box`] (tessellated: shading normals).
fn sphere(bsdf: &str) -> String {
    format!(
        "<shape type=\"sphere\"><point name=\"center\" value=\"0.35, -0.64, -0.3\"/>\
         <float name=\"radius\" value=\"0.35\"/>{bsdf}</shape>"
    )
}

/// A turned cube of `bsdf` on the floor of [`closed_box`] (flat faces: single-step weighting's
/// boundary probes assume a flat neighbourhood, and on a sphere's curve they shrink the kNN
/// areas, brightening its image by about 6%: docs/design.md section 6.1).
fn block(bsdf: &str) -> String {
    format!(
        "<shape type=\"cube\"><transform name=\"to_world\"><scale value=\"0.3\"/>\
         <rotate y=\"1\" angle=\"30\"/><translate x=\"0.35\" y=\"-0.69\" z=\"-0.3\"/></transform>{bsdf}</shape>"
    )
}

/// A closed unit box seen from inside, its walls `wall`, its floor `floor`, `object` on the
/// floor, lit by a small square light under the ceiling; `integrator` may set `max_depth`.
fn closed_box(wall: &str, floor: &str, object: &str, integrator: &str) -> String {
    format!(
        "<scene version=\"3.0.0\">{integrator}{camera}\
         <shape type=\"cube\">{wall}</shape>\
         <shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"0.99\"/>\
         <rotate x=\"1\" angle=\"-90\"/><translate y=\"-0.99\"/></transform>{floor}</shape>\
         {object}\
         <shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"0.3\"/>\
         <rotate x=\"1\" angle=\"90\"/><translate y=\"0.98\"/></transform>{black}\
         <emitter type=\"area\"><rgb name=\"radiance\" value=\"8\"/></emitter></shape></scene>",
        camera = camera("0, 0, 0.9", "0, -0.2, -1", 80),
        black = diffuse(0.0),
    )
}

/// An open ground with a box and a sphere on it, lit by `emitters`.
fn open_ground(emitters: &str) -> String {
    format!(
        "<scene version=\"3.0.0\">{camera}\
         <shape type=\"rectangle\"><transform name=\"to_world\"><scale value=\"3\"/>\
         <rotate x=\"1\" angle=\"-90\"/></transform>{ground}</shape>\
         <shape type=\"cube\"><transform name=\"to_world\"><scale value=\"0.5\"/>\
         <translate x=\"-0.6\" y=\"0.5\"/></transform>{wall}</shape>\
         <shape type=\"sphere\"><point name=\"center\" value=\"0.6, 0.4, 0.2\"/>\
         <float name=\"radius\" value=\"0.4\"/>{plastic}</shape>{emitters}</scene>",
        camera = camera("0, 2.5, 3.5", "0, 0.3, 0", 50),
        ground = diffuse(0.5),
        wall = diffuse(0.7),
        plastic = ROUGH_PLASTIC,
    )
}

const GGX: &str = "<bsdf type=\"roughconductor\"><string name=\"distribution\" value=\"ggx\"/>\
                   <float name=\"alpha\" value=\"0.1\"/></bsdf>";
const ROUGH_PLASTIC: &str = "<bsdf type=\"twosided\"><bsdf type=\"roughplastic\">\
                             <float name=\"alpha\" value=\"0.2\"/>\
                             <rgb name=\"diffuse_reflectance\" value=\"0.6, 0.4, 0.3\"/></bsdf></bsdf>";
const CHECKERED: &str = "<bsdf type=\"twosided\"><bsdf type=\"diffuse\">\
                         <texture type=\"checkerboard\" name=\"reflectance\">\
                         <rgb name=\"color0\" value=\"0.2\"/><rgb name=\"color1\" value=\"0.8, 0.7, 0.5\"/>\
                         <transform name=\"to_uv\"><scale x=\"4\" y=\"4\"/></transform></texture></bsdf></bsdf>";
const GLASS: &str = "<bsdf type=\"dielectric\"/>";

fn load(dir: &Path, name: &str, xml: &str) -> Scene {
    let path = dir.join(format!("{name}.xml"));
    std::fs::write(&path, xml).unwrap();
    load_scene(&path).unwrap_or_else(|e| panic!("{name}: {e:#}"))
}

/// The image mean's luminance and its standard error from the spread of the passes.
fn over_passes(out: &RenderOutput) -> (f64, f64) {
    let totals: Vec<f64> = out
        .stats
        .pass_means
        .iter()
        .map(|m| luminance(m.total()))
        .collect();
    mean_and_standard_error(&totals)
}

/// How a method must agree with the path tracer.
struct Check {
    label: &'static str,
    method: Method,
    vpl: VplOptions,
    light_paths: u32,
    /// The bias allowed besides the noise, as a share of the mean: 0.5% for the unbiased sums
    /// (the ratio of two noisy means), 3% for single-step weighting, whose kNN densities are
    /// biased at finite counts (`normalised_weighting_is_within_three_percent_of_the_truth`).
    bias: f64,
}

/// The methods each scene is checked with: the plain sum, the bounded and compensated sum,
/// single-step weighting.
fn checks() -> [Check; 3] {
    let compensated = VplOptions {
        glimit: Some(30.0),
        compensate: true,
        ..VplOptions::default()
    };
    [
        Check {
            label: "vpl",
            method: Method::Vpl,
            vpl: VplOptions::default(),
            light_paths: 256,
            bias: 0.005,
        },
        Check {
            label: "vpl --glimit 30 --compensate",
            method: Method::Vpl,
            vpl: compensated,
            light_paths: 256,
            bias: 0.005,
        },
        Check {
            label: "wis-step",
            method: Method::WisStep,
            vpl: VplOptions::default(),
            light_paths: 1024,
            bias: 0.03,
        },
    ]
}

/// `check` on `scene` against the path tracer's `pt` (mean, standard error): within four
/// combined standard errors plus the allowed bias, with a combined standard error below
/// 2.5% (a 10% error could not pass).
fn converges(scene: &Scene, name: &str, check: &Check, pt: (f64, f64)) {
    let passes = 48 * 256 / check.light_paths;
    let out = Run::new(check.method, passes, check.light_paths)
        .seed(5)
        .vpl(check.vpl.clone())
        .render(scene);
    let (mean, se) = over_passes(&out);
    let se = se.hypot(pt.1);
    let label = format!("{name}, {}", check.label);
    println!(
        "{label}: {mean:.5} against pt {:.5} ({:+.2}%, standard error {:.2}%)",
        pt.0,
        100.0 * (mean / pt.0 - 1.0),
        100.0 * se / pt.0
    );
    assert!(
        (mean - pt.0).abs() < 4.0 * se + check.bias * pt.0,
        "{label}: {mean} against pt {} ({:.1} standard errors)",
        pt.0,
        (mean - pt.0).abs() / se
    );
    assert!(
        se < 0.025 * pt.0,
        "{label}: the budget cannot tell (s.e. {se})"
    );
}

fn check_all(name: &str, xml: &str) {
    let dir = tempfile::tempdir().unwrap();
    let scene = load(dir.path(), name, xml);
    let pt = over_passes(&Run::new(Method::Pt, 2048, 1).seed(9).render(&scene));
    for check in checks() {
        converges(&scene, name, &check, pt);
    }
}

#[test]
fn a_ggx_floor_is_path_traced_to_the_walls_that_gather() {
    check_all(
        "ggx-floor",
        &closed_box(&diffuse(0.6), GGX, &block(&diffuse(0.5)), ""),
    );
}

#[test]
fn rough_plastic_walls_carry_their_base_in_vpls_and_trace_their_coat() {
    check_all(
        "rough-plastic",
        &closed_box(ROUGH_PLASTIC, &diffuse(0.5), &block(ROUGH_PLASTIC), ""),
    );
}

#[test]
fn textured_walls_and_a_shading_normal_glass_sphere() {
    // VPLs on the checkerboard keep their own reflectance; light paths through the glass
    // carry the adjoint of its shading-normal refraction.
    check_all(
        "textured",
        &closed_box(CHECKERED, CHECKERED, &sphere(GLASS), ""),
    );
}

#[test]
fn max_depth_bounds_the_gathered_paths() {
    let integrator =
        "<integrator type=\"path\"><integer name=\"max_depth\" value=\"4\"/></integrator>";
    let dir = tempfile::tempdir().unwrap();
    let object = block(&diffuse(0.8));
    let xml = closed_box(&diffuse(0.8), &diffuse(0.8), &object, integrator);
    let bounded = load(dir.path(), "bounded", &xml);
    check_all("max-depth-4", &xml);
    // The bound matters here: the unbounded box is brighter by more than the noise.
    let unbounded = closed_box(&diffuse(0.8), &diffuse(0.8), &object, "");
    let unbounded = load(dir.path(), "unbounded", &unbounded);
    let a = over_passes(&Run::new(Method::Vpl, 32, 256).seed(5).render(&bounded));
    let b = over_passes(&Run::new(Method::Vpl, 32, 256).seed(5).render(&unbounded));
    assert!(
        b.0 - a.0 > 5.0 * a.1.hypot(b.1),
        "bounded {a:?}, unbounded {b:?}"
    );
}

#[test]
fn light_paths_start_on_the_environment() {
    check_all(
        "environment",
        &open_ground("<emitter type=\"constant\"><rgb name=\"radiance\" value=\"1\"/></emitter>"),
    );
}

#[test]
fn light_paths_start_on_spot_and_directional_lights() {
    check_all(
        "spot-directional",
        &open_ground(
            "<emitter type=\"spot\"><transform name=\"to_world\"><lookat origin=\"1, 3, 1\" target=\"0, 0, 0\" up=\"0, 1, 0\"/></transform>\
             <rgb name=\"intensity\" value=\"20\"/><float name=\"cutoff_angle\" value=\"30\"/></emitter>\
             <emitter type=\"directional\"><vector name=\"direction\" value=\"-1, -2, -0.5\"/>\
             <rgb name=\"irradiance\" value=\"1\"/></emitter>",
        ),
    );
}

#[test]
fn full_path_weighting_refuses_what_its_path_ratios_do_not_model() {
    let dir = tempfile::tempdir().unwrap();
    let scene = load(
        dir.path(),
        "plastic",
        &closed_box(ROUGH_PLASTIC, &diffuse(0.5), &block(&diffuse(0.5)), ""),
    );
    let err = wisp::render::render(&scene, &Run::new(Method::WisPath, 1, 64).config())
        .err()
        .expect("wis-path must refuse a rough plastic");
    let message = format!("{err:#}");
    assert!(
        message.contains("not Lambert, Phong, mirror or glass"),
        "{message}"
    );
    // A scene in wisp's own model renders.
    let own = common::scene_at("cornell-box", 8);
    wisp::render::render(&own, &Run::new(Method::WisPath, 1, 64).config()).unwrap();
}
