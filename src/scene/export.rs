//! `wisp export --mitsuba DIR`: a scene as a Mitsuba 3 XML file and binary PLY meshes, in the
//! conventions scripts/peer/mitsuba_scene.py validated against wisp's references, written so
//! that wisp reads it back to the same bits (docs/design.md section "Mitsuba scenes").
//!
//! Every number is written as the shortest decimal of the f32 widened to f64, which parses back
//! to the same f32; vertices go into the PLY files as f32. Triangles keep their order (one
//! shape per run of triangles of one object and material), so that the imported scene's
//! triangle indices, which light sampling draws by, are the original ones.

use super::ply::write_ply;
use super::Scene;
use crate::film::write_atomically;
use crate::material::{Material, MicrofacetKind};
use anyhow::{bail, Context, Result};
use glam::Vec3;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Warnings of an export: what Mitsuba will render differently from wisp.
pub type Warnings = Vec<String>;

/// Writes `dir/scene.xml` and `dir/meshes/*.ply`; returns the files written and the warnings.
/// The XML is written last, so an interrupted export leaves no scene that names missing meshes.
pub fn export_mitsuba(scene: &Scene, dir: &Path) -> Result<(Vec<PathBuf>, Warnings)> {
    // wisp's own scenes have none of these; a Mitsuba file that does is its own export.
    if scene.camera.lens.is_some() || scene.camera.crop.is_some() {
        bail!("{}: export writes a pinhole camera of the whole film; this camera has a thin lens or a crop window", scene.source);
    }
    if !scene.spot_lights.is_empty() || !scene.directional_lights.is_empty() {
        bail!("{}: export writes point and area emitters only; this scene has spot or directional lights", scene.source);
    }
    let meshes = dir.join("meshes");
    std::fs::create_dir_all(&meshes)
        .with_context(|| format!("{}: cannot create the directory", meshes.display()))?;
    let mut warnings = Warnings::new();
    let mut written = Vec::new();
    let mut xml = String::new();
    let c = &scene.camera;
    let _ = write!(
        xml,
        "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n\
         <!-- {} exported by wisp {} (wisp export). Units and conventions:\n     \
         docs/design.md, \"Mitsuba scenes\". -->\n\
         <scene version=\"3.0.0\">\n    \
         <!-- wisp:render {} -->\n    \
         <integrator type=\"path\">\n        <integer name=\"max_depth\" value=\"-1\"/>\n    </integrator>\n    \
         <sensor type=\"perspective\">\n        \
         <float name=\"fov\" value=\"{}\"/>\n        \
         <string name=\"fov_axis\" value=\"y\"/>\n        \
         <transform name=\"to_world\">\n            \
         <!-- columns: left (= -right), up, forward, position -->\n            \
         <matrix value=\"{}\"/>\n        </transform>\n        \
         <sampler type=\"independent\">\n            <integer name=\"sample_count\" value=\"64\"/>\n        </sampler>\n        \
         <film type=\"hdrfilm\">\n            \
         <integer name=\"width\" value=\"{}\"/>\n            \
         <integer name=\"height\" value=\"{}\"/>\n            \
         <string name=\"pixel_format\" value=\"rgb\"/>\n            \
         <string name=\"component_format\" value=\"float32\"/>\n            \
         <rfilter type=\"box\"/>\n        </film>\n    </sensor>\n",
        xml_text(&scene.name),
        env!("CARGO_PKG_VERSION"),
        // The scene's render defaults, which Mitsuba has no place for (read back by wisp).
        serde_json::to_string(&scene.defaults).expect("plain data"),
        num(c.fov_degrees),
        camera_matrix(scene),
        c.width,
        c.height
    );
    // Materials as named BSDFs, emitters' too: wisp's emitters scatter on both sides with their
    // material and emit on the front, which is a `twosided` BSDF under Mitsuba's (one-sided)
    // area emitter. (scripts/peer/mitsuba_scene.py gives emitters a one-sided diffuse, black
    // from behind; the difference is the light the back of an emitter reflects.)
    let ids: Vec<String> = scene
        .materials
        .iter()
        .enumerate()
        .map(|(i, m)| format!("mat{i}-{}", sanitize(&m.name)))
        .collect();
    let mut used = vec![false; scene.materials.len()];
    scene
        .tri_material
        .iter()
        .for_each(|&m| used[m as usize] = true);
    for (i, m) in scene.materials.iter().enumerate() {
        if used[i] {
            bsdf_xml(&mut xml, &m.bsdf, &ids[i], &mut warnings, &m.name);
        }
    }
    let mut start = 0;
    let mut run = 0;
    while start < scene.indices.len() {
        let key = |t: usize| (scene.tri_material[t], scene.tri_object[t]);
        let mut end = start + 1;
        while end < scene.indices.len() && key(end) == key(start) {
            end += 1;
        }
        let (material, object) = key(start);
        let mut remap = std::collections::HashMap::new();
        let mut positions: Vec<Vec3> = Vec::new();
        let tris: Vec<[u32; 3]> = scene.indices[start..end]
            .iter()
            .map(|t| {
                t.map(|i| {
                    *remap.entry(i).or_insert_with(|| {
                        positions.push(scene.positions[i as usize]);
                        (positions.len() - 1) as u32
                    })
                })
            })
            .collect();
        let object_name = scene
            .objects
            .get(object as usize)
            .map_or("mesh", String::as_str);
        let file = format!("meshes/{run:04}-{}.ply", sanitize(object_name));
        let path = dir.join(&file);
        write_atomically(&path, |tmp| write_ply(tmp, &positions, &tris))?;
        written.push(path);
        let m = &scene.materials[material as usize];
        let _ = write!(
            xml,
            "    <shape type=\"ply\" id=\"shape{run:04}\">\n        \
             <string name=\"filename\" value=\"{}\"/>\n        \
             <boolean name=\"face_normals\" value=\"true\"/>\n",
            xml_text(&file)
        );
        let _ = writeln!(xml, "        <ref id=\"{}\"/>", ids[material as usize]);
        if m.is_emitter() {
            let _ = writeln!(
                xml,
                "        <emitter type=\"area\">\n            <rgb name=\"radiance\" value=\"{}\"/>\n        </emitter>",
                rgb(m.emission)
            );
        }
        xml.push_str("    </shape>\n");
        start = end;
        run += 1;
    }
    for light in &scene.point_lights {
        let _ = writeln!(
            xml,
            "    <emitter type=\"point\">\n        <point name=\"position\" value=\"{}\"/>\n        \
             <rgb name=\"intensity\" value=\"{}\"/>\n    </emitter>",
            rgb(Vec3::from_array(light.position)),
            rgb(Vec3::from_array(light.intensity))
        );
    }
    xml.push_str("</scene>\n");
    let scene_path = dir.join("scene.xml");
    write_atomically(&scene_path, |tmp| {
        std::fs::write(tmp, &xml).with_context(|| format!("{}: cannot write", tmp.display()))
    })?;
    written.push(scene_path);
    Ok((written, warnings))
}

/// The shortest decimal that reads back as `x` (through f64, as the importer parses).
fn num(x: f32) -> String {
    format!("{}", x as f64)
}

fn rgb(c: Vec3) -> String {
    format!("{}, {}, {}", num(c.x), num(c.y), num(c.z))
}

/// The sensor's `to_world`, row by row: Mitsuba's camera looks along its +z with +y up and +x
/// to the image's left, wisp's along `forward` with `right` to the image's right.
fn camera_matrix(scene: &Scene) -> String {
    let c = &scene.camera;
    let cols = [-c.right, c.up, c.forward, c.position];
    let mut values = Vec::new();
    for row in 0..3 {
        for col in &cols {
            values.push(num(col[row]));
        }
    }
    values.extend(["0", "0", "0", "1"].map(String::from));
    values.join(" ")
}

fn sanitize(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .take(40)
        .collect();
    if s.is_empty() {
        "unnamed".into()
    } else {
        s
    }
}

fn xml_text(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace("--", "- -")
}

/// Writes a BSDF element with id `id`, reflective ones inside `twosided` (wisp's materials are
/// two-sided; glass is two-sided in Mitsuba already).
fn bsdf_xml(xml: &mut String, m: &Material, id: &str, warnings: &mut Warnings, name: &str) {
    let pad = "    ";
    let id_attr = format!(" id=\"{id}\"");
    let inner = match m {
        Material::Lambert(l) => format!(
            "<bsdf type=\"diffuse\">\n{pad}        <rgb name=\"reflectance\" value=\"{}\"/>\n{pad}    </bsdf>",
            rgb(l.kd)
        ),
        Material::Absorber(_) => format!(
            "<bsdf type=\"diffuse\">\n{pad}        <rgb name=\"reflectance\" value=\"0\"/>\n{pad}    </bsdf>"
        ),
        Material::Null(_) => {
            let _ = writeln!(xml, "{pad}<bsdf type=\"null\"{id_attr}/>");
            return;
        }
        Material::Conductor(_)
        | Material::RoughConductor(_)
        | Material::Plastic(_)
        | Material::RoughPlastic(_)
        | Material::RoughDiffuse(_)
        | Material::ThinDielectric(_)
        | Material::Mask(_)
        | Material::Perturbed(_) => {
            warnings.push(format!(
                "material '{name}': its Mitsuba lobe is not exported yet; written as a diffuse of its albedo at normal incidence"
            ));
            let a = m.albedo(Vec3::Z, Vec3::Z).clamp(Vec3::ZERO, Vec3::ONE);
            format!(
                "<bsdf type=\"diffuse\">\n{pad}        <rgb name=\"reflectance\" value=\"{}\"/>\n{pad}    </bsdf>",
                rgb(a)
            )
        }
        Material::Mirror(r) => format!(
            "<bsdf type=\"conductor\">\n{pad}        <string name=\"material\" value=\"none\"/>\n{pad}        \
             <rgb name=\"specular_reflectance\" value=\"{}\"/>\n{pad}    </bsdf>",
            rgb(r.ks)
        ),
        Material::Dielectric(d) => {
            let _ = writeln!(
                xml,
                "{pad}<bsdf type=\"dielectric\"{id_attr}>\n{pad}    <float name=\"int_ior\" value=\"{}\"/>\n{pad}    \
                 <float name=\"ext_ior\" value=\"1\"/>\n{pad}</bsdf>",
                num(d.ior)
            );
            return;
        }
        Material::RoughDielectric(d) => {
            let distribution = match d.distribution.kind {
                MicrofacetKind::Beckmann => "beckmann",
                MicrofacetKind::Ggx => "ggx",
            };
            let (au, av) = (d.distribution.alpha_u, d.distribution.alpha_v);
            let alpha = if au == av {
                format!("<float name=\"alpha\" value=\"{}\"/>", num(au))
            } else {
                format!(
                    "<float name=\"alpha_u\" value=\"{}\"/>\n{pad}    <float name=\"alpha_v\" value=\"{}\"/>",
                    num(au),
                    num(av)
                )
            };
            let _ = writeln!(
                xml,
                "{pad}<bsdf type=\"roughdielectric\"{id_attr}>\n{pad}    <string name=\"distribution\" value=\"{distribution}\"/>\n{pad}    \
                 {alpha}\n{pad}    <float name=\"int_ior\" value=\"{}\"/>\n{pad}    \
                 <float name=\"ext_ior\" value=\"1\"/>\n{pad}    <rgb name=\"specular_reflectance\" value=\"{}\"/>\n{pad}    \
                 <rgb name=\"specular_transmittance\" value=\"{}\"/>\n{pad}</bsdf>",
                num(d.eta),
                rgb(d.specular_reflectance),
                rgb(d.specular_transmittance)
            );
            return;
        }
        Material::Phong(p) => {
            // Mitsuba has no modified Phong: the peer converter's blend of a diffuse and a
            // Beckmann conductor of the same lobe width, and the exact numbers in a comment
            // that wisp's importer reads.
            let n = p.exponent as f64;
            let alpha = (2.0 / (4.0 * n + 2.0)).sqrt().clamp(1e-3, 1.0);
            let (skd, sks) = (p.kd.element_sum() as f64, p.ks.element_sum() as f64);
            let w = if skd + sks > 0.0 { sks / (skd + sks) } else { 0.0 };
            let scale = |c: Vec3, f: f64| if f > 0.0 { c / f as f32 } else { Vec3::ZERO };
            warnings.push(format!(
                "material '{name}' is modified Phong (Kd {}, Ks {}, exponent {}): Mitsuba has no \
                 equivalent; written as a blend of diffuse and a Beckmann roughconductor of alpha \
                 {alpha:.4}, weight {w:.3}, which Mitsuba renders differently",
                p.kd, p.ks, p.exponent
            ));
            let comment = format!(
                "<!-- wisp:phong kd={},{},{} ks={},{},{} exponent={} -->",
                num(p.kd.x), num(p.kd.y), num(p.kd.z), num(p.ks.x), num(p.ks.y), num(p.ks.z), num(p.exponent)
            );
            format!(
                "{comment}\n{pad}    <bsdf type=\"blendbsdf\">\n{pad}        <float name=\"weight\" value=\"{w}\"/>\n{pad}        \
                 <bsdf type=\"diffuse\">\n{pad}            <rgb name=\"reflectance\" value=\"{}\"/>\n{pad}        </bsdf>\n{pad}        \
                 <bsdf type=\"roughconductor\">\n{pad}            <string name=\"material\" value=\"none\"/>\n{pad}            \
                 <string name=\"distribution\" value=\"beckmann\"/>\n{pad}            <float name=\"alpha\" value=\"{alpha}\"/>\n{pad}            \
                 <rgb name=\"specular_reflectance\" value=\"{}\"/>\n{pad}        </bsdf>\n{pad}    </bsdf>",
                rgb(scale(p.kd, 1.0 - w)),
                rgb(scale(p.ks, w))
            )
        }
    };
    // (A Phong material's comment stays inside, right before the element it describes.)
    let _ = writeln!(
        xml,
        "{pad}<bsdf type=\"twosided\"{id_attr}>\n{pad}    {inner}\n{pad}</bsdf>"
    );
}

/// Refuses to export into a file that is not a directory.
pub fn check_export_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("{}: not a directory", dir.display());
    }
    Ok(())
}
