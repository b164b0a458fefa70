//! Mitsuba 3 XML scenes: the subset wisp renders faithfully (docs/design.md section
//! "Mitsuba scenes").
//!
//! Read exactly: a `perspective` or `thinlens` sensor (`to_world`, `fov`, `fov_axis`,
//! `aperture_radius`, `focus_distance`) with an `hdrfilm` (`width`, `height`, a crop window,
//! its filter); shapes, BSDFs and textures as docs/design.md lists them; `area`, `point`,
//! `spot`, `directional`, `envmap` and `constant` emitters; `ref`/`id`, `default` and
//! `$name`. Approximated only with `--approximate`, each with a warning saying what was
//! substituted. Anything else is an error naming the file, the line and the element.

mod bsdf;
mod emitter;
mod mesh;
mod prefetch;
mod props;
mod sensor;
mod shape;
mod texture;
mod upgrade;

pub use mesh::{ROUND_SEGMENTS, SPHERE_RINGS};

use super::{
    Camera, DirectionalLight, PathSettings, PointLight, RenderDefaults, Scene, SceneMaterial,
    SpotLight,
};
use anyhow::{anyhow, bail, Result};
use glam::{DMat4, DVec3, Vec2, Vec3};
use roxmltree::{Document, Node};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// Loads a Mitsuba 3 XML scene. With `approximate`, constructs wisp cannot render exactly are
/// substituted and the returned warnings say how; without it they are errors.
pub fn load_xml(path: &Path, approximate: bool) -> Result<(Scene, Vec<String>)> {
    let label = path.display().to_string();
    let text = crate::input::read_to_string(path)?;
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let name = path
        .file_stem()
        .filter(|s| *s != "scene")
        .or_else(|| base.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    let (mut scene, warnings) = parse_xml(&text, &label, &base, &name, approximate)?;
    scene.inputs.insert(0, path.to_path_buf());
    Ok((scene, warnings))
}

/// Parses the text of a scene file; relative `filename`s are resolved against `base`.
pub fn parse_xml(
    text: &str,
    label: &str,
    base: &Path,
    name: &str,
    approximate: bool,
) -> Result<(Scene, Vec<String>)> {
    let doc = Document::parse(text).map_err(|e| anyhow!("{label}: malformed XML: {e}"))?;
    let mut ctx = Ctx {
        label: label.to_string(),
        base: base.to_path_buf(),
        doc: &doc,
        line_starts: std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect(),
        defaults: HashMap::new(),
        ids: HashMap::new(),
        approximate,
        warnings: Vec::new(),
        notes: Vec::new(),
        expanded: std::collections::BTreeMap::new(),
        paths: PathSettings::default(),
        bitmaps: crate::texture::BitmapCache::new(),
        meshes: prefetch::MeshCache::default(),
        inputs: Vec::new(),
        environment: None,
    };
    let root = doc.root_element();
    if root.tag_name().name() != "scene" {
        return Err(ctx.err(root, "the root element must be <scene>"));
    }
    let version = root
        .attribute("version")
        .ok_or_else(|| ctx.err(root, "<scene> needs a version attribute (3.0.0)"))?;
    if version.starts_with("0.") {
        // Mitsuba 0.5/0.6: upgraded line for line, so that messages name the user's lines.
        let (upgraded, notes) = upgrade::upgrade(text, label)?;
        let (mut scene, warnings) = parse_xml(&upgraded, label, base, name, approximate)?;
        scene.notes.splice(0..0, notes);
        return Ok((scene, warnings));
    }
    if !(version.starts_with("2.") || version.starts_with("3.")) {
        return Err(ctx.err(
            root,
            &format!("version {version}: wisp reads Mitsuba 0.5 to 0.6 and 2.x to 3.x scenes"),
        ));
    }
    // Ids first (a `ref` may precede what it names), and `default`s, which Mitsuba applies
    // wherever they are in the scene.
    for node in root.descendants().filter(Node::is_element) {
        if let Some(id) = node.attribute("id") {
            if node.tag_name().name() != "ref" && ctx.ids.insert(id.to_string(), node).is_some() {
                return Err(ctx.err(node, &format!("the id '{id}' is used twice")));
            }
        }
        if node.tag_name().name() == "default" {
            let (Some(n), Some(v)) = (node.attribute("name"), node.attribute("value")) else {
                return Err(ctx.err(node, "<default> needs name and value"));
            };
            ctx.defaults.entry(n.to_string()).or_insert(v.to_string());
        }
    }
    let mut defaults = RenderDefaults::default();
    for c in root.children().filter(|c| c.is_comment()) {
        if let Some(json) = c.text().and_then(|t| t.trim().strip_prefix("wisp:render ")) {
            defaults = serde_json::from_str(json)
                .map_err(|e| ctx.err(c, &format!("wisp:render comment: {e}")))?;
            crate::scene::checks::check_render_defaults(&defaults, &ctx.at(c))?;
        }
    }
    let read_ahead = ctx.prefetch(root);
    let mut builder = Builder::default();
    let mut camera = None;
    for node in root.children().filter(Node::is_element) {
        match node.tag_name().name() {
            "default" => {}
            "sensor" => {
                if camera.is_some() {
                    ctx.approx(
                        node,
                        "a second sensor",
                        "the first sensor, this one ignored",
                    )?;
                } else {
                    camera = Some(ctx.sensor(node)?);
                }
            }
            "integrator" => ctx.integrator(node)?,
            "shape" => ctx.shape(node, &mut builder)?,
            "emitter" => ctx.emitter(node, &mut builder)?,
            // Definitions: they matter only where a `ref` uses them.
            "bsdf" | "texture" | "spectrum" | "rgb" if node.attribute("id").is_some() => {}
            other => {
                let what = format!("<{other}{}>", plugin_suffix(node));
                ctx.approx(
                    node,
                    &format!("{what} is not supported"),
                    "nothing (ignored)",
                )?;
            }
        }
    }
    let camera = camera.ok_or_else(|| anyhow!("{label}: the scene has no <sensor>"))?;
    let mut scene = builder.finish(name, label, camera);
    scene.defaults = defaults;
    scene.paths = ctx.paths;
    scene.environment = ctx.environment.take().map(std::sync::Arc::new);
    for (group, (count, tris)) in &ctx.expanded {
        ctx.notes.push(format!(
            "{label}: shapegroup '{group}': {count} instance{} expanded into transformed copies \
             ({tris} triangles in all; the ray-tracing core has no instancing)",
            if *count == 1 { "" } else { "s" }
        ));
    }
    scene.notes = std::mem::take(&mut ctx.notes);
    scene.inputs = std::mem::take(&mut ctx.inputs);
    scene.load_phases = vec![
        ("load meshes".into(), read_ahead.meshes),
        ("load textures".into(), read_ahead.textures),
    ];
    if scene.indices.is_empty() {
        bail!("{label}: the scene has no (non-degenerate) triangles");
    }
    scene.drop_duplicate_triangles();
    scene.note_skipped_triangles();
    crate::scene::checks::check_extent(&scene, label)?;
    Ok((scene, ctx.warnings))
}

fn plugin_suffix(node: Node) -> String {
    node.attribute("type")
        .map(|t| format!(" type=\"{t}\""))
        .unwrap_or_default()
}

/// A shape as read: its name and material, and its mesh in world space.
struct Shape {
    name: String,
    material: u32,
    mesh: MeshData,
}

/// A mesh: vertices, triangles, and per-vertex normals and texture coordinates where it has
/// them.
#[derive(Default)]
struct MeshData {
    positions: Vec<Vec3>,
    tris: Vec<[u32; 3]>,
    normals: Option<Vec<Vec3>>,
    uvs: Option<Vec<Vec2>>,
}

/// Triangles, materials and lights as they are read.
#[derive(Default)]
struct Builder {
    /// Name, material, vertices and triangles of each shape, in the file's order.
    objects: Vec<Shape>,
    materials: Vec<SceneMaterial>,
    point_lights: Vec<PointLight>,
    spot_lights: Vec<SpotLight>,
    directional_lights: Vec<DirectionalLight>,
}

impl Builder {
    /// The index of a material equal to `m` (all but its name), adding it if it is new.
    fn material(&mut self, m: SceneMaterial) -> u32 {
        if let Some(i) = self.materials.iter().position(|x| {
            x.bsdf == m.bsdf
                && x.emission == m.emission
                && x.twosided == m.twosided
                && x.textures == m.textures
                && x.perturbation == m.perturbation
        }) {
            return i as u32;
        }
        self.materials.push(m);
        (self.materials.len() - 1) as u32
    }

    fn finish(self, name: &str, label: &str, camera: Camera) -> Scene {
        let mut scene = Scene::empty(name, label, self.materials, self.point_lights, camera);
        scene.spot_lights = self.spot_lights;
        scene.directional_lights = self.directional_lights;
        for shape in &self.objects {
            let m = &shape.mesh;
            scene.append_mesh_with(
                &shape.name,
                shape.material,
                &m.positions,
                &m.tris,
                m.normals.as_deref(),
                m.uvs.as_deref(),
            );
        }
        let spots = scene.spot_lights.iter().map(|l| l.position);
        let points = scene
            .point_lights
            .iter()
            .map(|l| Vec3::from_array(l.position));
        for p in points.chain(spots).collect::<Vec<_>>() {
            scene.bounds_min = scene.bounds_min.min(p);
            scene.bounds_max = scene.bounds_max.max(p);
        }
        scene
    }
}

/// A `to_world`: the matrix, and the `lookat` itself when it is the only operation (a camera
/// built from it then rounds exactly as a TOML camera with the same numbers does).
struct Transform {
    matrix: DMat4,
    lookat: Option<[DVec3; 3]>,
}

struct Ctx<'a, 'input> {
    label: String,
    base: PathBuf,
    doc: &'a Document<'input>,
    /// The byte offset of each line's start (the first 0), for [`Ctx::line`].
    line_starts: Vec<usize>,
    defaults: HashMap<String, String>,
    ids: HashMap<String, Node<'a, 'input>>,
    approximate: bool,
    warnings: Vec<String>,
    /// What was changed or ignored without changing the image.
    notes: Vec<String>,
    /// Per shapegroup, the instances expanded into copies and their triangles.
    expanded: std::collections::BTreeMap<String, (usize, usize)>,
    /// The integrator's `max_depth` and `hide_emitters`.
    paths: PathSettings,
    /// Pictures decoded so far, each once.
    bitmaps: crate::texture::BitmapCache,
    /// Mesh files read ahead of the walk.
    meshes: prefetch::MeshCache,
    /// Every file read (the scene's inputs, which no output may overwrite).
    inputs: Vec<PathBuf>,
    /// The `envmap` emitter, if the scene has one.
    environment: Option<crate::scene::envmap::Envmap>,
}

/// The properties of one plugin element, and which of them were used.
struct Props<'a, 'input> {
    owner: Node<'a, 'input>,
    items: Vec<(String, Node<'a, 'input>)>,
    used: HashSet<usize>,
}

const PROPERTY_TAGS: &[&str] = &[
    "float",
    "integer",
    "boolean",
    "string",
    "rgb",
    "spectrum",
    "point",
    "vector",
    "transform",
    "texture",
];
