//! Loading `scene.toml` + OBJ/MTL (through `tobj`) into a validated [`Scene`].
//!
//! ```toml
//! mesh = "cornell-box.obj"      # relative to scene.toml; its mtllib is relative to the OBJ
//! [camera]                      # see camera.rs
//! [render]                      # optional defaults: method, passes, light_paths, time
//! [[point_light]]               # optional, any number
//! position = [278.0, 274.4, 279.6]
//! intensity = [1e5, 1e5, 1e5]   # W/sr
//! ```
//!
//! Every error names the file (and the line, where it can be known) and what is wrong. Input is
//! checked line by line before `tobj` sees it, because `tobj` reports neither lines nor
//! non-finite numbers.

use super::checks::{check_extent, check_obj_lines, check_render_defaults, MAX_PHONG_EXPONENT};
use super::procedural::Procedural;
use super::{Camera, PointLight, RenderDefaults, Scene, SceneMaterial};
use crate::material::{Dielectric, Lambert, Material, Mirror, Phong};
use anyhow::{anyhow, bail, Context, Result};
use glam::Vec3;
use serde::Deserialize;
use std::collections::HashMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    mesh: String,
    camera: CameraFile,
    #[serde(default)]
    render: RenderDefaults,
    #[serde(default, rename = "point_light")]
    point_lights: Vec<PointLight>,
    #[serde(default)]
    procedural: Vec<Procedural>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    position: [f32; 3],
    look_at: [f32; 3],
    up: [f32; 3],
    fov: f32,
    width: u32,
    height: u32,
}

/// Where the files of a scene come from: a directory on disk, or the built-in Cornell box.
trait SceneFiles {
    /// The text of `rel` (relative to the scene's base) and a label for messages.
    fn read(&self, rel: &Path) -> Result<(String, String)>;
    /// The files read so far, and those beside them that belong to the scene (its
    /// reference), on disk.
    fn inputs(&self) -> Vec<PathBuf> {
        Vec::new()
    }
}

struct DiskFiles {
    base: PathBuf,
    read: std::cell::RefCell<Vec<PathBuf>>,
}

impl SceneFiles for DiskFiles {
    fn inputs(&self) -> Vec<PathBuf> {
        let mut inputs = self.read.borrow().clone();
        for name in ["reference.exr", "reference.json"] {
            let p = self.base.join(name);
            if p.is_file() {
                inputs.push(p);
            }
        }
        inputs
    }

    fn read(&self, rel: &Path) -> Result<(String, String)> {
        let path = self.base.join(rel);
        self.read.borrow_mut().push(path.clone());
        let label = path.display().to_string();
        let text = crate::input::read_to_string(&path)?;
        Ok((text, label))
    }
}

struct EmbeddedFiles(&'static [(&'static str, &'static str)]);

impl SceneFiles for EmbeddedFiles {
    fn read(&self, rel: &Path) -> Result<(String, String)> {
        let name = rel.to_string_lossy();
        self.0
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(n, text)| (text.to_string(), format!("<built-in>/{n}")))
            .ok_or_else(|| anyhow!("<built-in>/{name}: no such built-in file"))
    }
}

const BUILTIN_CORNELL: &[(&str, &str)] = &[
    (
        "scene.toml",
        include_str!("../../scenes/cornell-box/scene.toml"),
    ),
    (
        "cornell-box.obj",
        include_str!("../../scenes/cornell-box/cornell-box.obj"),
    ),
    (
        "cornell-box.mtl",
        include_str!("../../scenes/cornell-box/cornell-box.mtl"),
    ),
];

/// The Cornell box built into the binary (the same files as `scenes/cornell-box`).
pub fn builtin_cornell_box() -> Result<Scene> {
    load_with("cornell-box", &EmbeddedFiles(BUILTIN_CORNELL))
}

/// Loads a scene from its directory or its `scene.toml`, or a Mitsuba 3 XML scene (a `.xml`
/// file, or a directory with a `scene.xml` and no `scene.toml`), refusing what it cannot
/// render exactly.
pub fn load_scene(path: &Path) -> Result<Scene> {
    load_scene_with(path, false).map(|(scene, _)| scene)
}

/// As [`load_scene`]; with `approximate`, a Mitsuba scene's unsupported parts are substituted
/// (the returned warnings say how) instead of refused.
pub fn load_scene_with(path: &Path, approximate: bool) -> Result<(Scene, Vec<String>)> {
    let is_xml = |p: &Path| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml"));
    if is_xml(path) {
        return super::mitsuba::load_xml(path, approximate);
    }
    if path.is_dir() && !path.join("scene.toml").exists() && path.join("scene.xml").is_file() {
        return super::mitsuba::load_xml(&path.join("scene.xml"), approximate);
    }
    load_toml(path).map(|scene| (scene, Vec::new()))
}

fn load_toml(path: &Path) -> Result<Scene> {
    let toml_path = if path.is_dir() {
        path.join("scene.toml")
    } else {
        path.to_path_buf()
    };
    if !toml_path.is_file() {
        bail!(
            "{}: no such scene (expected a scene directory or its scene.toml)",
            toml_path.display()
        );
    }
    let base = toml_path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let name = base
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    let file_name = toml_path
        .file_name()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("scene.toml"));
    let files = DiskFiles {
        base,
        read: Default::default(),
    };
    let mut scene = load_toml_named(&name, &files, &file_name)?;
    scene.inputs = files.inputs();
    Ok(scene)
}

fn load_with(name: &str, files: &dyn SceneFiles) -> Result<Scene> {
    load_toml_named(name, files, Path::new("scene.toml"))
}

fn finite3(v: [f32; 3], what: &str, label: &str) -> Result<Vec3> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(Vec3::from_array(v))
    } else {
        bail!("{label}: {what} has a non-finite component: {v:?}")
    }
}

fn load_toml_named(name: &str, files: &dyn SceneFiles, toml_rel: &Path) -> Result<Scene> {
    let (text, label) = files.read(toml_rel)?;
    let file: SceneFile = toml::from_str(&text).map_err(|e| anyhow!("{label}: {e}"))?;

    let c = &file.camera;
    let camera = Camera::new(
        finite3(c.position, "camera position", &label)?,
        finite3(c.look_at, "camera look_at", &label)?,
        finite3(c.up, "camera up", &label)?,
        c.fov,
        c.width,
        c.height,
    )
    .map_err(|e| anyhow!("{label}: {e}"))?;

    for (i, light) in file.point_lights.iter().enumerate() {
        finite3(light.position, &format!("point_light {i} position"), &label)?;
        let intensity = finite3(
            light.intensity,
            &format!("point_light {i} intensity"),
            &label,
        )?;
        if intensity.min_element() < 0.0 {
            bail!("{label}: point_light {i} has a negative intensity {intensity}");
        }
    }
    check_render_defaults(&file.render, &label)?;

    let obj_rel = toml_rel.parent().unwrap_or(Path::new("")).join(&file.mesh);
    // The referencing file is named too: the path alone may be the scene directory (`mesh = ""`).
    let (obj_text, obj_label) = files
        .read(&obj_rel)
        .with_context(|| format!("{label}: mesh \"{}\"", file.mesh))?;
    let mut scene = load_obj(name, &obj_text, &obj_label, &obj_rel, files)?;
    for (i, shape) in file.procedural.iter().enumerate() {
        shape
            .validate()
            .map_err(|e| anyhow!("{label}: procedural {i}: {e}"))?;
        let material = scene
            .materials
            .iter()
            .position(|m| m.name == shape.material)
            .ok_or_else(|| {
                anyhow!(
                    "{label}: procedural {i}: no material '{}' in the MTL",
                    shape.material
                )
            })?;
        let (positions, indices) = shape.triangles();
        // Finite center and radius can still overflow f32 (center 3e38, radius 3e38).
        if !positions.iter().all(|p| p.is_finite()) {
            bail!("{label}: procedural {i}: the shape's vertices overflow f32");
        }
        scene.append_mesh(
            &format!("procedural-{i}"),
            material as u32,
            &positions,
            &indices,
        );
    }
    scene.drop_duplicate_triangles();
    scene.note_skipped_triangles();
    scene.camera = camera;
    scene.point_lights = file.point_lights;
    scene.defaults = file.render;
    scene.source = label;
    for light in &scene.point_lights {
        let p = Vec3::from_array(light.position);
        scene.bounds_min = scene.bounds_min.min(p);
        scene.bounds_max = scene.bounds_max.max(p);
    }
    // Procedural shapes and point lights extend the bounds too.
    check_extent(&scene, &scene.source)?;
    Ok(scene)
}

/// MTL keys wisp understands; `Ka`, `d` and `Tf` are accepted and ignored.
const MTL_KEYS: &[&str] = &[
    "newmtl", "Kd", "Ks", "Ke", "Ns", "Ni", "illum", "Ka", "d", "Tf",
];

/// Checks every MTL line for known keys and finite numbers; returns each material's line.
fn check_mtl_lines(text: &str, label: &str) -> Result<HashMap<String, usize>> {
    let mut lines = HashMap::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        if key.starts_with('#') {
            continue;
        }
        if !MTL_KEYS.contains(&key) {
            bail!(
                "{label}:{line_no}: unknown or unsupported material key '{key}' (wisp reads {})",
                MTL_KEYS.join(", ")
            );
        }
        let args: Vec<&str> = words.collect();
        match key {
            "newmtl" => {
                let name = args.join(" ");
                if name.is_empty() {
                    bail!("{label}:{line_no}: newmtl without a name");
                }
                lines.insert(name, line_no);
            }
            "Kd" | "Ks" | "Ke" | "Ka" | "Tf" | "Ns" | "Ni" | "d" | "illum" => {
                let want = if matches!(key, "Ns" | "Ni" | "d" | "illum") {
                    1
                } else {
                    3
                };
                if args.len() != want {
                    bail!(
                        "{label}:{line_no}: {key} needs {want} number(s), got '{}'",
                        args.join(" ")
                    );
                }
                for w in args {
                    match w.parse::<f32>() {
                        Ok(x) if x.is_finite() => {}
                        _ => bail!("{label}:{line_no}: {key} value '{w}' is not a finite number"),
                    }
                }
            }
            _ => {}
        }
    }
    Ok(lines)
}

fn convert_material(m: &tobj::Material, label: &str, line: Option<usize>) -> Result<SceneMaterial> {
    let at = match line {
        Some(l) => format!("{label}:{l}: material '{}'", m.name),
        None => format!("{label}: material '{}'", m.name),
    };
    let kd = Vec3::from_array(m.diffuse.unwrap_or([0.0; 3]));
    let ks = Vec3::from_array(m.specular.unwrap_or([0.0; 3]));
    let ke = Vec3::from_array(m.emissive.unwrap_or([0.0; 3]));
    let in_unit = |c: Vec3, key: &str| -> Result<()> {
        if c.min_element() < 0.0 || c.max_element() > 1.0 {
            bail!(
                "{at}: {key} {c} must lie in [0, 1] per channel (an albedo above 1 creates energy)"
            );
        }
        Ok(())
    };
    in_unit(kd, "Kd")?;
    in_unit(ks, "Ks")?;
    if ke.min_element() < 0.0 {
        bail!("{at}: Ke {ke} must not be negative");
    }
    if !m.unknown_param.is_empty() {
        let keys: Vec<&String> = m.unknown_param.keys().collect();
        bail!("{at}: unknown material keys {keys:?}");
    }
    let illum = m
        .illumination_model
        .unwrap_or(if ks.max_element() > 0.0 { 2 } else { 1 });
    let bsdf = match illum {
        3 | 5 => Material::Mirror(Mirror { ks }),
        4 | 6 | 7 => {
            let ior = m
                .optical_density
                .ok_or_else(|| anyhow!("{at}: a dielectric (illum {illum}) needs Ni"))?;
            if !(ior > 0.0) {
                bail!("{at}: Ni {ior} must be positive");
            }
            Material::Dielectric(Dielectric { ior })
        }
        2 if ks.max_element() > 0.0 => {
            if (kd + ks).max_element() > 1.0 {
                bail!("{at}: Kd + Ks = {} exceeds 1 in some channel", kd + ks);
            }
            let exponent = m.shininess.unwrap_or(1.0);
            if !(exponent >= 0.0) {
                bail!("{at}: Ns {exponent} must not be negative");
            }
            if exponent > MAX_PHONG_EXPONENT {
                bail!(
                    "{at}: Ns {exponent} is above {MAX_PHONG_EXPONENT:e}: f32 directions cannot \
                     resolve so sharp a lobe; use illum 3 for a mirror"
                );
            }
            Material::Phong(Phong { kd, ks, exponent })
        }
        0..=2 => Material::Lambert(Lambert { kd }),
        other => bail!("{at}: illum {other} is not supported (use 1, 2, 3, 5 or 7)"),
    };
    Ok(SceneMaterial {
        name: m.name.clone(),
        bsdf,
        twosided: true,
        textures: Vec::new(),
        perturbation: None,
        emission: ke,
    })
}

/// Refuses a `usemtl` naming a material the MTL does not define (tobj would give its faces the
/// grey default without a word).
fn check_usemtl(
    obj_text: &str,
    obj_label: &str,
    materials: &[tobj::Material],
    mtl_label: &str,
) -> Result<()> {
    for (i, line) in obj_text.lines().enumerate() {
        let line = line.trim();
        if line.split_whitespace().next() != Some("usemtl") {
            continue;
        }
        // As tobj reads the name: everything after the first space.
        let name = line.split_once(' ').unwrap_or_default().1.trim();
        if name.is_empty() || materials.iter().any(|m| m.name == name) {
            continue;
        }
        let known: Vec<&str> = materials.iter().map(|m| m.name.as_str()).collect();
        if mtl_label.is_empty() {
            bail!(
                "{obj_label}:{}: usemtl '{name}', but the OBJ has no mtllib defining materials",
                i + 1
            );
        }
        bail!(
            "{obj_label}:{}: usemtl '{name}': {mtl_label} defines no such material (it defines {})",
            i + 1,
            if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            }
        );
    }
    Ok(())
}

fn load_obj(
    name: &str,
    obj_text: &str,
    obj_label: &str,
    obj_rel: &Path,
    files: &dyn SceneFiles,
) -> Result<Scene> {
    check_obj_lines(obj_text, obj_label)?;
    let obj_dir = obj_rel.parent().unwrap_or(Path::new("")).to_path_buf();
    let mtl_errors = std::cell::RefCell::new(None::<anyhow::Error>);
    let mtl_lines = std::cell::RefCell::new(HashMap::new());
    let mtl_label = std::cell::RefCell::new(String::new());
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let loaded = tobj::load_obj_buf(&mut BufReader::new(obj_text.as_bytes()), &options, |mtl| {
        let rel = obj_dir.join(mtl);
        // As for the mesh: an `mtllib` without a name asks for the OBJ's directory.
        let read = files
            .read(&rel)
            .with_context(|| format!("{obj_label}: mtllib \"{}\"", mtl.display()));
        let result = read.and_then(|(text, label)| {
            *mtl_lines.borrow_mut() = check_mtl_lines(&text, &label)?;
            *mtl_label.borrow_mut() = label;
            Ok(text)
        });
        match result {
            Ok(text) => tobj::load_mtl_buf(&mut BufReader::new(text.as_bytes())),
            Err(e) => {
                *mtl_errors.borrow_mut() = Some(e);
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    });
    if let Some(e) = mtl_errors.into_inner() {
        return Err(e);
    }
    let (models, materials) = loaded.map_err(|e| anyhow!("{obj_label}: cannot parse OBJ: {e}"))?;
    let mtl_label = mtl_label.into_inner();
    let mtl_lines = mtl_lines.into_inner();
    let materials = materials.map_err(|e| anyhow!("{mtl_label}: cannot parse MTL: {e}"))?;

    check_usemtl(obj_text, obj_label, &materials, &mtl_label)?;
    let mut scene_materials = materials
        .iter()
        .map(|m| convert_material(m, &mtl_label, mtl_lines.get(&m.name).copied()))
        .collect::<Result<Vec<_>>>()?;
    let default_material = scene_materials.len() as u32;
    scene_materials.push(SceneMaterial {
        name: "default".into(),
        bsdf: Material::Lambert(Lambert {
            kd: Vec3::splat(0.5),
        }),
        twosided: true,
        textures: Vec::new(),
        perturbation: None,
        emission: Vec3::ZERO,
    });

    let camera = Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, 45.0, 1, 1).map_err(|e| anyhow!(e))?;
    let mut scene = Scene::empty(name, "", scene_materials, Vec::new(), camera);
    for model in &models {
        let mesh = &model.mesh;
        let base = scene.positions.len() as u32;
        for p in mesh.positions.chunks_exact(3) {
            let v = Vec3::new(p[0], p[1], p[2]);
            scene.bounds_min = scene.bounds_min.min(v);
            scene.bounds_max = scene.bounds_max.max(v);
            scene.positions.push(v);
        }
        let object = scene.objects.len() as u32;
        scene.objects.push(model.name.clone());
        let material = mesh.material_id.map_or(default_material, |m| m as u32);
        for tri in mesh.indices.chunks_exact(3) {
            let idx = [base + tri[0], base + tri[1], base + tri[2]];
            if idx.iter().any(|&i| i as usize >= scene.positions.len()) {
                bail!(
                    "{obj_label}: face index out of range in object '{}'",
                    model.name
                );
            }
            scene.push_triangle(idx, material, object);
        }
    }
    if scene.indices.is_empty() {
        bail!("{obj_label}: the mesh has no (non-degenerate) triangles");
    }
    check_extent(&scene, obj_label)?;
    Ok(scene)
}
