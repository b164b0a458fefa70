//! No per-triangle quantity leaks into the image (issue 17's seam).
//!
//! Every planar quad of a scene can be split into two triangles along either diagonal; the
//! surface, and so the image, is the same. A per-triangle quantity in light transport (an area,
//! a density, a normalisation, a sampling pdf) would show as a seam along the diagonal, and
//! splitting the other way would move it, changing every pixel between the two diagonals. So a
//! scene is rendered twice with the same seed, once as shipped and once with every planar quad
//! split along its other diagonal, and the two images must agree to rounding: the hit points
//! differ in the last bits, which now and then flips a discrete decision (a roulette, a
//! shadow ray grazing an edge) and changes a pixel, but nowhere a region.
//!
//! Non-planar quads are left as they are: there the split is a real crease (the Cornell box's
//! left wall, whose fourth vertex lies 3.2 mm off the plane of the other three). Emitters are
//! left too: re-splitting a light changes which random number picks which light point, so the
//! VPLs, and the image, differ by noise.

mod common;

use common::{scene_dir, Run};
use std::path::Path;
use wisp::geometry::luminance;
use wisp::options::{GatherModel, Method, Normalize, VplOptions};
use wisp::scene::load_scene;

/// Copies the scene directory `name` to a new directory, splitting each planar quad of its OBJ
/// along the other diagonal (its vertex list rotated by one); returns the copy's path and the
/// number of quads re-split. With `plant`, one triangle of each re-split quad gets a material
/// 5% brighter: the per-triangle quantity the test must find (its positive control).
fn resplit_copy(name: &str, plant: bool) -> (tempfile::TempDir, usize) {
    let from = scene_dir(name);
    // Removed when dropped, on a panic too.
    let copy = tempfile::tempdir().unwrap();
    let to = copy.path();
    let mut resplit = 0;
    for entry in std::fs::read_dir(&from).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join(path.file_name().unwrap());
        if path.extension().is_some_and(|e| e == "obj") {
            let text = std::fs::read_to_string(&path).unwrap();
            let (text, n) = resplit_obj(&text, &emitters(&from), plant);
            std::fs::write(&target, text).unwrap();
            resplit += n;
        } else if plant && path.extension().is_some_and(|e| e == "mtl") {
            let text = std::fs::read_to_string(&path).unwrap();
            std::fs::write(&target, with_planted_materials(&text)).unwrap();
        } else if path.is_file() {
            std::fs::copy(&path, &target).unwrap();
        }
    }
    (copy, resplit)
}

/// The materials of the scene's MTL files that emit (`Ke` not black).
fn emitters(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "mtl") {
            continue;
        }
        let mut current = String::new();
        for line in std::fs::read_to_string(&path).unwrap().lines() {
            let mut t = line.split_whitespace();
            match t.next() {
                Some("newmtl") => current = t.next().unwrap_or_default().to_string(),
                Some("Ke") if t.any(|v| v.parse::<f32>().is_ok_and(|v| v > 0.0)) => {
                    out.push(current.clone())
                }
                _ => {}
            }
        }
    }
    out
}

/// The MTL `text` with a copy of each material, named `NAME-planted`, whose `Kd` is 5% larger.
fn with_planted_materials(text: &str) -> String {
    let mut out = text.to_string();
    for block in text.split("newmtl ").skip(1) {
        out.push_str("\nnewmtl ");
        for (i, line) in block.lines().enumerate() {
            let t: Vec<&str> = line.split_whitespace().collect();
            if i == 0 {
                out.push_str(&format!("{}-planted\n", line.trim()));
            } else if t.first() == Some(&"Kd") {
                let kd: Vec<String> = t[1..]
                    .iter()
                    .map(|v| format!("{}", v.parse::<f32>().unwrap() * 1.05))
                    .collect();
                out.push_str(&format!("Kd {}\n", kd.join(" ")));
            } else {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    out
}

/// The OBJ `text` with every planar quad of a non-emitting material rotated by one vertex
/// (with `plant`, written as two triangles, the first in the material's planted copy).
fn resplit_obj(text: &str, emitters: &[String], plant: bool) -> (String, usize) {
    let mut vertices: Vec<glam::Vec3> = Vec::new();
    let mut material = String::new();
    let mut out = String::new();
    let mut resplit = 0;
    for line in text.lines() {
        let t: Vec<&str> = line.split_whitespace().collect();
        match t.first() {
            Some(&"v") => vertices.push(glam::Vec3::new(
                t[1].parse().unwrap(),
                t[2].parse().unwrap(),
                t[3].parse().unwrap(),
            )),
            Some(&"usemtl") => material = t[1].to_string(),
            Some(&"f") if t.len() == 5 && !emitters.contains(&material) => {
                let corner = |s: &str| {
                    let i: usize = s.split('/').next().unwrap().parse().unwrap();
                    vertices[i - 1]
                };
                let [a, b, c, d] = [corner(t[1]), corner(t[2]), corner(t[3]), corner(t[4])];
                let n = (b - a).cross(c - a).normalize();
                if n.dot(d - a).abs() <= 1e-6 * (c - a).length() {
                    if plant {
                        out.push_str(&format!(
                            "usemtl {material}-planted\nf {} {} {}\nusemtl {material}\nf {} {} {}\n",
                            t[2], t[3], t[4], t[4], t[1], t[2]
                        ));
                    } else {
                        out.push_str(&format!("f {} {} {} {}\n", t[2], t[3], t[4], t[1]));
                    }
                    resplit += 1;
                    continue;
                }
            }
            _ => {}
        }
        out.push_str(line);
        out.push('\n');
    }
    (out, resplit)
}

/// How the image of `name` rendered with `run` at 96 x 96 changes when its quads are re-split
/// (with `plant`: and one triangle of each made brighter): the share of pixels that changed
/// by more than 0.1%, and the relative change of the image mean.
fn split_change(name: &str, run: &Run, plant: bool) -> (f64, f64) {
    let size = 96;
    let (copy, resplit) = resplit_copy(name, plant);
    assert!(
        resplit >= 10,
        "{name}: only {resplit} planar quads re-split"
    );
    let render = |dir: &Path| {
        let mut scene = load_scene(dir).unwrap();
        scene.camera = scene.camera.with_resolution(size, size).unwrap();
        run.render(&scene).image
    };
    let (a, b) = (render(&scene_dir(name)), render(copy.path()));
    let differ: Vec<f32> = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(&p, &q)| {
            let (p, q) = (luminance(p), luminance(q));
            (p - q).abs() / p.max(q).max(1e-12)
        })
        .collect();
    let changed = differ.iter().filter(|&&d| d > 1e-3).count();
    let mean =
        |img: &wisp::film::Image| img.pixels.iter().map(|&p| luminance(p) as f64).sum::<f64>();
    let mean_change = (mean(&a) / mean(&b) - 1.0).abs();
    println!(
        "{name} {:?}{}: {resplit} quads re-split; {changed} of {} pixels changed by more than \
         0.1%, image mean by {mean_change:.1e}",
        run.method,
        if plant { " (planted)" } else { "" },
        differ.len()
    );
    (changed as f64 / differ.len() as f64, mean_change)
}

/// A seam along one diagonal moves to the other: every pixel between them changes, a few
/// percent of the image for the smallest visible quad. Rounding changes isolated pixels.
const MAX_CHANGED_SHARE: f64 = 1.0 / 200.0;

/// Renders `name` as shipped and re-split with `run` and checks that the images agree.
fn check_split_invariance(name: &str, run: Run) {
    let (changed, mean_change) = split_change(name, &run, false);
    assert!(
        changed < MAX_CHANGED_SHARE,
        "{name} {:?}: re-splitting the quads changed {:.2}% of the pixels: a per-triangle \
         quantity reaches the image",
        run.method,
        100.0 * changed
    );
    assert!(
        mean_change < 1e-3,
        "{name}: the image mean moved by {mean_change:.1e}"
    );
}

/// The positive control: one triangle of each re-split quad 5% brighter is a per-triangle
/// quantity, and the check sees it.
#[test]
fn a_planted_per_triangle_difference_is_found() {
    let (changed, _) = split_change("cornell-box", &Run::new(Method::Vpl, 2, 1024), true);
    assert!(
        changed > 10.0 * MAX_CHANGED_SHARE,
        "a 5% brighter triangle in each quad changed only {:.2}% of the pixels",
        100.0 * changed
    );
}

/// The figure script's `occluded-wis-path-continue` configuration, where issue 17 saw a seam.
#[test]
fn full_path_weighting_does_not_depend_on_how_quads_are_split() {
    let options = VplOptions {
        gather_model: GatherModel::ContinueOccluded,
        normalize: Normalize::Object,
        ..VplOptions::default()
    };
    check_split_invariance(
        "cornell-occluded",
        Run::new(Method::WisPath, 2, 1024).vpl(options),
    );
}

/// Single-step weighting (kNN areas, boundary probes), the hybrid, and the compensated sum.
#[test]
fn the_other_methods_do_not_depend_on_it_either() {
    check_split_invariance("cornell-box", Run::new(Method::WisStep, 2, 1024));
    check_split_invariance("cornell-occluded", Run::new(Method::WisHybrid, 2, 1024));
    let compensated = VplOptions {
        glimit: Some(30.0),
        compensate: true,
        ..VplOptions::default()
    };
    check_split_invariance(
        "cornell-occluded",
        Run::new(Method::Vpl, 2, 1024).vpl(compensated),
    );
}
