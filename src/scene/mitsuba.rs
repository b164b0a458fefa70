//! Mitsuba 3 XML scenes: the subset wisp renders faithfully (docs/design.md section
//! "Mitsuba scenes").
//!
//! Read exactly: a `perspective` sensor (`to_world`, `fov`, `fov_axis`) with an `hdrfilm`
//! (`width`, `height`, a `box` filter); shapes `obj`, `ply`, `rectangle`, `cube`, `sphere`
//! (tessellated) with `to_world` and `flip_normals`; BSDFs `diffuse`, `twosided`,
//! `dielectric`, `conductor` without a material (a mirror); `area` and `point` emitters;
//! `ref`/`id`, `default` and `$name`. Approximated only with `--approximate`, each with a
//! warning saying what was substituted: `roughconductor` and `plastic`/`roughplastic` as
//! modified Phong, a tinted `conductor` as a mirror, other filters as a box, `thinlens` as a
//! pinhole, smooth shading normals as face normals. Anything else is an error naming the
//! file, the line and the element.

use super::ply::read_ply;
use super::{Camera, PointLight, RenderDefaults, Scene, SceneMaterial};
use crate::material::{Dielectric, Lambert, Material, Mirror, Phong};
use anyhow::{anyhow, bail, Context, Result};
use glam::{DMat4, DVec3, DVec4, Vec3};
use roxmltree::{Document, Node};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// Loads a Mitsuba 3 XML scene. With `approximate`, constructs wisp cannot render exactly are
/// substituted and the returned warnings say how; without it they are errors.
pub fn load_xml(path: &Path, approximate: bool) -> Result<(Scene, Vec<String>)> {
    let label = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("{label}: cannot read"))?;
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let name = path
        .file_stem()
        .filter(|s| *s != "scene")
        .or_else(|| base.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    parse_xml(&text, &label, &base, &name, approximate)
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
        defaults: HashMap::new(),
        ids: HashMap::new(),
        approximate,
        warnings: Vec::new(),
    };
    let root = doc.root_element();
    if root.tag_name().name() != "scene" {
        return Err(ctx.err(root, "the root element must be <scene>"));
    }
    let version = root
        .attribute("version")
        .ok_or_else(|| ctx.err(root, "<scene> needs a version attribute (3.0.0)"))?;
    if !(version.starts_with("2.") || version.starts_with("3.")) {
        return Err(ctx.err(
            root,
            &format!("version {version}: wisp reads Mitsuba 3 scenes (2.x or 3.x); upgrade older ones with Mitsuba"),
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
            super::loader::check_render_defaults(&defaults, &ctx.at(c))?;
        }
    }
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
    if scene.indices.is_empty() {
        bail!("{label}: the scene has no (non-degenerate) triangles");
    }
    scene.drop_duplicate_triangles();
    super::loader::check_extent(&scene, label)?;
    Ok((scene, ctx.warnings))
}

fn plugin_suffix(node: Node) -> String {
    node.attribute("type")
        .map(|t| format!(" type=\"{t}\""))
        .unwrap_or_default()
}

/// A shape as read: its name, material, vertices and triangles.
type Shape = (String, u32, Vec<Vec3>, Vec<[u32; 3]>);

/// A mesh file's vertices, triangles, and corner normals if it has them.
type MeshData = (Vec<Vec3>, Vec<[u32; 3]>, Option<CornerNormals>);

/// Triangles, materials and lights as they are read.
#[derive(Default)]
struct Builder {
    /// Name, material, vertices and triangles of each shape, in the file's order.
    objects: Vec<Shape>,
    materials: Vec<SceneMaterial>,
    point_lights: Vec<PointLight>,
}

impl Builder {
    /// The index of a material equal to `m` (bsdf and emission), adding it if it is new.
    fn material(&mut self, m: SceneMaterial) -> u32 {
        if let Some(i) = self
            .materials
            .iter()
            .position(|x| x.bsdf == m.bsdf && x.emission == m.emission)
        {
            return i as u32;
        }
        self.materials.push(m);
        (self.materials.len() - 1) as u32
    }

    fn finish(self, name: &str, label: &str, camera: Camera) -> Scene {
        let mut scene = Scene::empty(name, label, self.materials, self.point_lights, camera);
        for (object, material, positions, tris) in &self.objects {
            scene.append_mesh(object, *material, positions, tris);
        }
        for light in &scene.point_lights {
            let p = Vec3::from_array(light.position);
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
    defaults: HashMap<String, String>,
    ids: HashMap<String, Node<'a, 'input>>,
    approximate: bool,
    warnings: Vec<String>,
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

impl<'a, 'input> Ctx<'a, 'input> {
    fn line(&self, node: Node) -> u32 {
        self.doc.text_pos_at(node.range().start).row
    }

    /// "file:line: <tag type="...">".
    fn at(&self, node: Node) -> String {
        let tag = node.tag_name().name();
        let name = node
            .attribute("name")
            .map(|n| format!(" name=\"{n}\""))
            .unwrap_or_default();
        format!(
            "{}:{}: <{tag}{}{name}>",
            self.label,
            self.line(node),
            plugin_suffix(node)
        )
    }

    fn err(&self, node: Node, msg: &str) -> anyhow::Error {
        anyhow!("{}: {msg}", self.at(node))
    }

    /// Something wisp cannot render as written: an error, or with `--approximate` a warning
    /// saying what replaces it.
    fn approx(&mut self, node: Node, what: &str, substitute: &str) -> Result<()> {
        if self.approximate {
            let w = format!("{}: {what}; substituted {substitute}", self.at(node));
            self.warnings.push(w);
            Ok(())
        } else {
            Err(self.err(
                node,
                &format!("{what} (--approximate substitutes {substitute})"),
            ))
        }
    }

    /// An attribute with `$name` replaced by the `default` of that name.
    fn attr(&self, node: Node, key: &str) -> Result<Option<String>> {
        let Some(raw) = node.attribute(key) else {
            return Ok(None);
        };
        let mut out = String::new();
        let mut rest = raw;
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let tail = &rest[i + 1..];
            let end = tail
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(tail.len());
            let var = &tail[..end];
            let value = self.defaults.get(var).ok_or_else(|| {
                self.err(
                    node,
                    &format!("${var} has no <default> (in {key}=\"{raw}\")"),
                )
            })?;
            out.push_str(value);
            rest = &tail[end..];
        }
        out.push_str(rest);
        Ok(Some(out))
    }

    fn need_attr(&self, node: Node, key: &str) -> Result<String> {
        self.attr(node, key)?
            .ok_or_else(|| self.err(node, &format!("needs a {key} attribute")))
    }

    fn numbers(&self, node: Node, key: &str) -> Result<Vec<f64>> {
        let text = self.need_attr(node, key)?;
        text.split(|c: char| c == ',' || c.is_whitespace())
            .filter(|w| !w.is_empty())
            .map(|w| match w.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => Err(self.err(
                    node,
                    &format!("{key}=\"{text}\": '{w}' is not a finite number"),
                )),
            })
            .collect()
    }

    fn vec3(&self, node: Node, key: &str) -> Result<DVec3> {
        let v = self.numbers(node, key)?;
        match v.as_slice() {
            [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
            _ => Err(self.err(node, &format!("{key} needs three numbers, got {}", v.len()))),
        }
    }

    /// The element a `ref` names (or the node itself).
    fn resolve(&self, node: Node<'a, 'input>) -> Result<Node<'a, 'input>> {
        if node.tag_name().name() != "ref" {
            return Ok(node);
        }
        let id = self.need_attr(node, "id")?;
        self.ids
            .get(&id)
            .copied()
            .ok_or_else(|| self.err(node, &format!("refers to '{id}', which no element defines")))
    }

    fn props(&self, owner: Node<'a, 'input>) -> Result<Props<'a, 'input>> {
        let mut items = Vec::new();
        for child in owner.children().filter(Node::is_element) {
            if PROPERTY_TAGS.contains(&child.tag_name().name()) {
                let name = self.need_attr(child, "name")?;
                if items.iter().any(|(n, _)| *n == name) {
                    return Err(self.err(child, &format!("property '{name}' is given twice")));
                }
                items.push((name, child));
            }
        }
        Ok(Props {
            owner,
            items,
            used: HashSet::new(),
        })
    }

    /// Refuses (or with `--approximate` ignores) the properties no reader asked for, and child
    /// plugins other than those in `children`.
    fn finish(&mut self, props: Props<'a, 'input>, children: &[&str]) -> Result<()> {
        for (i, (name, node)) in props.items.iter().enumerate() {
            if !props.used.contains(&i) {
                let owner = format!(
                    "<{}{}>",
                    props.owner.tag_name().name(),
                    plugin_suffix(props.owner)
                );
                self.approx(
                    *node,
                    &format!("{owner} has no property '{name}' that wisp reads"),
                    "nothing (ignored)",
                )?;
            }
        }
        for child in props.owner.children().filter(Node::is_element) {
            let tag = child.tag_name().name();
            if !PROPERTY_TAGS.contains(&tag) && !children.contains(&tag) {
                self.approx(
                    child,
                    &format!("<{tag}> is not supported here"),
                    "nothing (ignored)",
                )?;
            }
        }
        Ok(())
    }

    fn take(&self, props: &mut Props<'a, 'input>, name: &str) -> Option<Node<'a, 'input>> {
        let i = props.items.iter().position(|(n, _)| n == name)?;
        props.used.insert(i);
        Some(props.items[i].1)
    }

    fn float(&self, props: &mut Props<'a, 'input>, name: &str, default: f64) -> Result<f64> {
        let Some(node) = self.take(props, name) else {
            return Ok(default);
        };
        match node.tag_name().name() {
            "float" | "integer" => {
                let v = self.numbers(node, "value")?;
                match v.as_slice() {
                    [x] => Ok(*x),
                    _ => Err(self.err(node, "value needs one number")),
                }
            }
            other => Err(self.err(node, &format!("'{name}' must be a float, not <{other}>"))),
        }
    }

    fn string(&self, props: &mut Props<'a, 'input>, name: &str) -> Result<Option<String>> {
        let Some(node) = self.take(props, name) else {
            return Ok(None);
        };
        if node.tag_name().name() != "string" {
            return Err(self.err(node, &format!("'{name}' must be a <string>")));
        }
        Ok(Some(self.need_attr(node, "value")?))
    }

    fn boolean(&self, props: &mut Props<'a, 'input>, name: &str, default: bool) -> Result<bool> {
        let Some(node) = self.take(props, name) else {
            return Ok(default);
        };
        match (
            node.tag_name().name(),
            self.need_attr(node, "value")?.as_str(),
        ) {
            ("boolean", "true") => Ok(true),
            ("boolean", "false") => Ok(false),
            _ => Err(self.err(
                node,
                &format!("'{name}' must be <boolean value=\"true|false\">"),
            )),
        }
    }

    fn int(&self, props: &mut Props<'a, 'input>, name: &str, default: i64) -> Result<i64> {
        let Some(node) = self.take(props, name) else {
            return Ok(default);
        };
        let text = self.need_attr(node, "value")?;
        match (node.tag_name().name(), text.trim().parse::<i64>()) {
            ("integer", Ok(v)) => Ok(v),
            _ => Err(self.err(
                node,
                &format!("'{name}' must be <integer> with a whole number"),
            )),
        }
    }

    /// A colour: `rgb`, `spectrum` or `float` of one value or three; a `texture` or a sampled
    /// spectrum only approximately.
    fn color(&mut self, props: &mut Props<'a, 'input>, name: &str, default: f64) -> Result<Vec3> {
        let Some(node) = self.take(props, name) else {
            return Ok(Vec3::splat(default as f32));
        };
        let node = self.resolve(node)?;
        let tag = node.tag_name().name();
        if tag == "texture" {
            self.approx(
                node,
                &format!("a texture for '{name}'"),
                &format!("the default {default}"),
            )?;
            return Ok(Vec3::splat(default as f32));
        }
        if tag == "spectrum" && self.need_attr(node, "value")?.contains(':') {
            let text = self.need_attr(node, "value")?;
            let mut values = Vec::new();
            for pair in text.split(',') {
                let v = pair
                    .split(':')
                    .nth(1)
                    .and_then(|v| v.trim().parse::<f64>().ok());
                values.push(
                    v.ok_or_else(|| self.err(node, &format!("bad spectrum entry '{pair}'")))?,
                );
            }
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            self.approx(
                node,
                "a sampled spectrum",
                &format!("its mean {mean} in every channel"),
            )?;
            return Ok(Vec3::splat(mean as f32));
        }
        if !matches!(tag, "rgb" | "spectrum" | "float") {
            return Err(self.err(node, &format!("'{name}' must be a colour, not <{tag}>")));
        }
        let v = self.numbers(node, "value")?;
        let c = match v.as_slice() {
            [x] => DVec3::splat(*x),
            [r, g, b] => DVec3::new(*r, *g, *b),
            _ => return Err(self.err(node, "a colour needs one or three numbers")),
        };
        Ok(c.as_vec3())
    }

    fn transform(&self, node: Node) -> Result<Transform> {
        if node.tag_name().name() != "transform" {
            return Err(self.err(node, "must be a <transform>"));
        }
        let mut m = DMat4::IDENTITY;
        let ops: Vec<Node> = node.children().filter(Node::is_element).collect();
        let mut lookat = None;
        for op in &ops {
            let op = *op;
            let xyz = |default: f64| -> Result<DVec3> {
                if op.attribute("value").is_some() {
                    let v = self.numbers(op, "value")?;
                    return match v.as_slice() {
                        [s] if op.tag_name().name() == "scale" => Ok(DVec3::splat(*s)),
                        [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
                        _ => Err(self.err(op, "value needs three numbers")),
                    };
                }
                let mut v = DVec3::splat(default);
                for (k, key) in ["x", "y", "z"].iter().enumerate() {
                    if op.attribute(*key).is_some() {
                        let n = self.numbers(op, key)?;
                        v[k] = *n.first().ok_or_else(|| self.err(op, "empty number"))?;
                    }
                }
                Ok(v)
            };
            let step = match op.tag_name().name() {
                "translate" => DMat4::from_translation(xyz(0.0)?),
                "scale" => DMat4::from_scale(xyz(1.0)?),
                "rotate" => {
                    let axis = xyz(0.0)?;
                    let angle = self.numbers(op, "angle")?;
                    let [angle] = angle.as_slice() else {
                        return Err(self.err(op, "angle needs one number"));
                    };
                    if axis.length() == 0.0 {
                        return Err(self.err(op, "the rotation axis is zero"));
                    }
                    DMat4::from_axis_angle(axis.normalize(), angle.to_radians())
                }
                "matrix" => {
                    let v = self.numbers(op, "value")?;
                    // Mitsuba writes matrices row by row.
                    match v.len() {
                        16 => DMat4::from_cols_array(&v.try_into().expect("16")).transpose(),
                        9 => {
                            let r =
                                |i: usize| DVec4::new(v[3 * i], v[3 * i + 1], v[3 * i + 2], 0.0);
                            DMat4::from_cols(r(0), r(1), r(2), DVec4::W).transpose()
                        }
                        n => {
                            return Err(
                                self.err(op, &format!("a matrix needs 16 or 9 numbers, got {n}"))
                            )
                        }
                    }
                }
                "lookat" => {
                    let origin = self.vec3(op, "origin")?;
                    let target = self.vec3(op, "target")?;
                    let up = self.vec3(op, "up")?;
                    let dir = (target - origin).normalize_or_zero();
                    let left = up.cross(dir).normalize_or_zero();
                    if dir == DVec3::ZERO || left == DVec3::ZERO {
                        return Err(
                            self.err(op, "target equals origin, or up is parallel to the view")
                        );
                    }
                    if ops.len() == 1 {
                        lookat = Some([origin, target, up]);
                    }
                    DMat4::from_cols(
                        left.extend(0.0),
                        dir.cross(left).extend(0.0),
                        dir.extend(0.0),
                        origin.extend(1.0),
                    )
                }
                other => {
                    return Err(self.err(op, &format!("<{other}> is not a transform operation")))
                }
            };
            m = step * m;
        }
        let row3 = m.row(3);
        if !m.is_finite() || row3 != DVec4::W {
            return Err(self.err(
                node,
                &format!(
                    "bad to_world: the matrix must be finite and affine (its last row is {row3})"
                ),
            ));
        }
        let det = m.determinant();
        let scale = m
            .x_axis
            .length()
            .max(m.y_axis.length())
            .max(m.z_axis.length());
        if !(det.abs() > 1e-12 * scale.powi(3)) {
            return Err(self.err(node, "bad to_world: the matrix is singular"));
        }
        Ok(Transform { matrix: m, lookat })
    }

    fn sensor(&mut self, node: Node<'a, 'input>) -> Result<Camera> {
        let kind = self.need_attr(node, "type")?;
        match kind.as_str() {
            "perspective" => {}
            "thinlens" => self.approx(node, "a thin lens", "a pinhole (no depth of field)")?,
            _ => {
                return Err(self.err(
                    node,
                    &format!("sensor '{kind}' is not supported (wisp has perspective)"),
                ))
            }
        }
        let mut p = self.props(node)?;
        if kind == "thinlens" {
            self.take(&mut p, "aperture_radius");
            self.take(&mut p, "focus_distance");
        }
        let fov_node = self.take(&mut p, "fov");
        let fov = self.float(&mut p, "fov", f64::NAN)?;
        let fov_node = fov_node.ok_or_else(|| {
            self.err(
                node,
                "needs <float name=\"fov\"> (focal_length is not supported)",
            )
        })?;
        let axis = self
            .string(&mut p, "fov_axis")?
            .unwrap_or_else(|| "x".into());
        for clip in ["near_clip", "far_clip"] {
            if let Some(c) = self.take(&mut p, clip) {
                self.approx(
                    c,
                    &format!("{clip}: wisp does not clip camera rays"),
                    "no clipping",
                )?;
            }
        }
        let to_world = match self.take(&mut p, "to_world") {
            Some(t) => Some((t, self.transform(t)?)),
            None => None,
        };
        let films: Vec<Node> = node.children().filter(|c| c.has_tag_name("film")).collect();
        let (width, height) = match films.as_slice() {
            [] => (768, 576),
            [film] => self.film(*film)?,
            [_, second, ..] => return Err(self.err(*second, "a sensor has one film")),
        };
        self.finish(p, &["film", "sampler"])?;
        let aspect = width as f64 / height as f64;
        let half = (0.5 * fov).to_radians().tan();
        let tan_y = match axis.as_str() {
            "y" => half,
            "x" => half / aspect,
            "diagonal" => half / (1.0 + aspect * aspect).sqrt(),
            "smaller" if width < height => half / aspect,
            "smaller" => half,
            "larger" if width > height => half / aspect,
            "larger" => half,
            other => {
                return Err(self.err(
                    node,
                    &format!("fov_axis '{other}' (x, y, diagonal, smaller or larger)"),
                ))
            }
        };
        // Exactly the number written when the fov is vertical already.
        let fov_y = if axis == "y" || (axis != "x" && tan_y == half) {
            fov as f32
        } else {
            (2.0 * tan_y.atan()).to_degrees() as f32
        };
        let at_fov = self.at(fov_node);
        let camera = match to_world {
            None => Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, fov_y, width, height),
            Some((
                _,
                Transform {
                    lookat: Some([o, t, u]),
                    ..
                },
            )) => Camera::new(o.as_vec3(), t.as_vec3(), u.as_vec3(), fov_y, width, height),
            Some((t, Transform { matrix: m, .. })) => {
                // Mitsuba's camera looks along +z with +y up and +x to the image's left.
                let c = |v: DVec4| v.truncate().as_vec3();
                let camera = Camera::from_frame(
                    c(m.w_axis),
                    c(m.z_axis),
                    -c(m.x_axis),
                    c(m.y_axis),
                    fov_y,
                    width,
                    height,
                )
                .map_err(|e| self.err(t, &format!("bad to_world for a camera: {e}")))?;
                Ok(camera)
            }
        };
        camera.map_err(|e| anyhow!("{at_fov}: {e}"))
    }

    fn film(&mut self, node: Node<'a, 'input>) -> Result<(u32, u32)> {
        let kind = self.need_attr(node, "type")?;
        if kind != "hdrfilm" {
            self.approx(node, &format!("film '{kind}'"), "an hdrfilm of its size")?;
        }
        let mut p = self.props(node)?;
        let mut size = [768i64, 576];
        for (k, key) in ["width", "height"].iter().enumerate() {
            size[k] = self.int(&mut p, key, size[k])?;
        }
        let [w, h] = size;
        if !(1..=u32::MAX as i64).contains(&w) || !(1..=u32::MAX as i64).contains(&h) {
            return Err(self.err(node, &format!("film size {w} x {h} must be positive")));
        }
        for key in [
            "pixel_format",
            "component_format",
            "file_format",
            "banner",
            "high_quality_edges",
            "sample_border",
            "compensate",
        ] {
            self.take(&mut p, key);
        }
        for crop in [
            "crop_offset_x",
            "crop_offset_y",
            "crop_width",
            "crop_height",
        ] {
            if let Some(c) = self.take(&mut p, crop) {
                self.approx(c, "a crop window", "the whole film")?;
            }
        }
        for f in node.children().filter(|c| c.has_tag_name("rfilter")) {
            let t = self.need_attr(f, "type")?;
            if t != "box" {
                self.approx(
                    f,
                    &format!("reconstruction filter '{t}'"),
                    "a box filter (wisp's film)",
                )?;
            }
        }
        self.finish(p, &["rfilter"])?;
        Ok((w as u32, h as u32))
    }

    fn integrator(&mut self, node: Node<'a, 'input>) -> Result<()> {
        let kind = self.need_attr(node, "type")?;
        if kind != "path" {
            return self.approx(
                node,
                &format!("integrator '{kind}'"),
                "all light transport (wisp's --method chooses how)",
            );
        }
        let mut p = self.props(node)?;
        let depth = self.int(&mut p, "max_depth", -1)?;
        self.int(&mut p, "rr_depth", 5)?;
        if depth != -1 {
            self.approx(
                node,
                &format!("max_depth {depth}"),
                "unbounded paths (max_depth -1)",
            )?;
        }
        if self.boolean(&mut p, "hide_emitters", false)? {
            self.approx(node, "hide_emitters", "visible emitters")?;
        }
        self.finish(p, &[])
    }

    /// A BSDF element (after `ref`s) as a wisp material.
    fn bsdf(&mut self, node: Node<'a, 'input>) -> Result<Material> {
        let node = self.resolve(node)?;
        if node.tag_name().name() != "bsdf" {
            return Err(self.err(node, "expected a <bsdf>"));
        }
        let kind = self.need_attr(node, "type")?;
        let mut p = self.props(node)?;
        let material = match kind.as_str() {
            "twosided" => {
                let inner: Vec<Node> = node
                    .children()
                    .filter(|c| c.has_tag_name("bsdf") || c.has_tag_name("ref"))
                    .collect();
                match inner.as_slice() {
                    [one] => {
                        self.finish(p, &["bsdf", "ref"])?;
                        return self.bsdf(*one);
                    }
                    [front, _] => {
                        self.approx(
                            node,
                            "different BSDFs on the two sides",
                            "the front's on both",
                        )?;
                        let m = self.bsdf(*front)?;
                        self.finish(p, &["bsdf", "ref"])?;
                        return Ok(m);
                    }
                    _ => return Err(self.err(node, "twosided needs one or two nested BSDFs")),
                }
            }
            "diffuse" => Material::Lambert(Lambert {
                kd: self.color(&mut p, "reflectance", 0.5)?,
            }),
            "dielectric" => {
                let int = self.ior(&mut p, "int_ior", 1.5046)?;
                let ext = self.ior(&mut p, "ext_ior", 1.000277)?;
                for key in ["specular_reflectance", "specular_transmittance"] {
                    if self.color(&mut p, key, 1.0)? != Vec3::ONE {
                        self.approx(node, &format!("a {key} other than 1"), "1")?;
                    }
                }
                Material::Dielectric(Dielectric {
                    ior: (int / ext) as f32,
                })
            }
            "conductor" => {
                let preset = self.string(&mut p, "material")?;
                let eta = self.take(&mut p, "eta").is_some() | self.take(&mut p, "k").is_some();
                let ks = self.color(&mut p, "specular_reflectance", 1.0)?;
                if eta || preset.as_deref().is_some_and(|m| m != "none") {
                    self.approx(
                        node,
                        "a conductor's Fresnel reflectance (material, eta, k)",
                        "a mirror of its specular_reflectance",
                    )?;
                }
                Material::Mirror(Mirror { ks })
            }
            "roughconductor" => {
                self.string(&mut p, "material")?;
                self.take(&mut p, "eta");
                self.take(&mut p, "k");
                self.string(&mut p, "distribution")?;
                let alpha = self.roughness(&mut p)?;
                let ks = self.color(&mut p, "specular_reflectance", 1.0)?;
                let exponent = phong_exponent(alpha);
                self.approx(node, "a rough conductor", &format!("modified Phong with Ks {ks}, Kd 0, exponent {exponent} (the lobe width of alpha {alpha}; Fresnel dropped)"))?;
                Material::Phong(Phong {
                    kd: Vec3::ZERO,
                    ks,
                    exponent,
                })
            }
            "plastic" | "roughplastic" => {
                let int = self.ior(&mut p, "int_ior", 1.49)?;
                let ext = self.ior(&mut p, "ext_ior", 1.000277)?;
                let kd = self.color(&mut p, "diffuse_reflectance", 0.5)?;
                let spec = self.color(&mut p, "specular_reflectance", 1.0)?;
                self.boolean(&mut p, "nonlinear", false)?;
                self.string(&mut p, "distribution")?;
                let exponent = if kind == "plastic" {
                    1e4
                } else {
                    phong_exponent(self.roughness(&mut p)?)
                };
                let eta = int / ext;
                let f0 = (((eta - 1.0) / (eta + 1.0)).powi(2)) as f32;
                let ks = spec * f0;
                let kd = kd * (1.0 - f0);
                self.approx(node, &kind, &format!("modified Phong with Kd {kd} (diffuse_reflectance times 1 - F0), Ks {ks} (F0 = {f0}), exponent {exponent}"))?;
                Material::Phong(Phong { kd, ks, exponent })
            }
            "blendbsdf" if wisp_phong(node).is_some() => {
                // wisp's own export of a modified Phong material: the comment before the
                // element holds the exact numbers, the blend is Mitsuba's approximation of it.
                self.take(&mut p, "weight");
                let (kd, ks, exponent) = wisp_phong(node).expect("checked");
                self.finish(p, &["bsdf"])?;
                return self.check_material(node, Material::Phong(Phong { kd, ks, exponent }));
            }
            other => {
                self.approx(
                    node,
                    &format!("BSDF '{other}' is not supported"),
                    "a diffuse 0.5",
                )?;
                return Ok(Material::Lambert(Lambert {
                    kd: Vec3::splat(0.5),
                }));
            }
        };
        self.finish(p, &[])?;
        self.check_material(node, material)
    }

    fn check_material(&self, node: Node, m: Material) -> Result<Material> {
        let in_unit = |c: Vec3, what: &str| -> Result<()> {
            if c.min_element() < 0.0 || c.max_element() > 1.0 {
                return Err(self.err(node, &format!("{what} {c} must lie in [0, 1] per channel (an albedo above 1 creates energy)")));
            }
            Ok(())
        };
        match &m {
            Material::Lambert(l) => in_unit(l.kd, "reflectance")?,
            Material::Mirror(r) => in_unit(r.ks, "specular_reflectance")?,
            Material::Phong(ph) => {
                in_unit(ph.kd, "Kd")?;
                in_unit(ph.ks, "Ks")?;
                in_unit(ph.kd + ph.ks, "Kd + Ks")?;
                if !(ph.exponent >= 0.0 && ph.exponent <= super::loader::MAX_PHONG_EXPONENT) {
                    return Err(self.err(
                        node,
                        &format!("Phong exponent {} outside [0, 1e6]", ph.exponent),
                    ));
                }
            }
            Material::Dielectric(d) => {
                if !(d.ior > 0.0 && d.ior.is_finite()) {
                    return Err(
                        self.err(node, &format!("relative index {} must be positive", d.ior))
                    );
                }
            }
        }
        Ok(m)
    }

    fn roughness(&mut self, p: &mut Props<'a, 'input>) -> Result<f64> {
        let has = |p: &Props, n: &str| p.items.iter().any(|i| i.0 == n);
        if has(p, "alpha_u") && has(p, "alpha_v") {
            let u = self.float(p, "alpha_u", 0.1)?;
            let v = self.float(p, "alpha_v", 0.1)?;
            return Ok(0.5 * (u + v));
        }
        let a = self.float(p, "alpha", 0.1)?;
        if !(a > 0.0) {
            return Err(self.err(p.owner, &format!("alpha {a} must be positive")));
        }
        Ok(a)
    }

    /// An index of refraction: a number or one of Mitsuba's named presets.
    fn ior(&self, p: &mut Props<'a, 'input>, name: &str, default: f64) -> Result<f64> {
        let Some(node) = p
            .items
            .iter()
            .position(|i| i.0 == name)
            .map(|i| p.items[i].1)
        else {
            return Ok(default);
        };
        if node.tag_name().name() == "string" {
            let s = self.string(p, name)?.expect("present");
            return IOR_PRESETS
                .iter()
                .find(|(n, _)| *n == s)
                .map(|&(_, v)| v)
                .ok_or_else(|| self.err(node, &format!("unknown index of refraction '{s}'")));
        }
        let v = self.float(p, name, default)?;
        if !(v > 0.0) {
            return Err(self.err(node, &format!("{name} {v} must be positive")));
        }
        Ok(v)
    }

    fn shape(&mut self, node: Node<'a, 'input>, out: &mut Builder) -> Result<()> {
        let kind = self.need_attr(node, "type")?;
        let mut p = self.props(node)?;
        let to_world = match self.take(&mut p, "to_world") {
            Some(t) => Some(self.transform(t)?),
            None => None,
        };
        let flip = self.boolean(&mut p, "flip_normals", false)?;
        // Local vertices, triangles, and whether a mirroring to_world must keep the normal
        // Mitsuba gives analytic shapes (transformed as a normal, not by the winding).
        let (mut positions, mut tris, normals, analytic) = match kind.as_str() {
            "obj" | "ply" => {
                let file = self
                    .string(&mut p, "filename")?
                    .ok_or_else(|| self.err(node, "needs <string name=\"filename\">"))?;
                let face_normals = self.boolean(&mut p, "face_normals", false)?;
                self.boolean(&mut p, "flip_tex_coords", true)?;
                let path = self.base.join(&file);
                let (pos, tris, normals) = if kind == "ply" {
                    let m = read_ply(&path).with_context(|| self.at(node))?;
                    let corners = m.normals.map(|n| {
                        m.triangles
                            .iter()
                            .map(|t| t.map(|i| n[i as usize]))
                            .collect()
                    });
                    (m.positions, m.triangles, corners)
                } else {
                    read_obj(&path).with_context(|| self.at(node))?
                };
                let normals = if face_normals { None } else { Some(normals) };
                (
                    pos.iter().map(|v| v.as_dvec3()).collect::<Vec<_>>(),
                    tris,
                    normals,
                    false,
                )
            }
            "rectangle" => (
                vec![
                    DVec3::new(-1.0, -1.0, 0.0),
                    DVec3::new(1.0, -1.0, 0.0),
                    DVec3::new(1.0, 1.0, 0.0),
                    DVec3::new(-1.0, 1.0, 0.0),
                ],
                vec![[0, 1, 2], [0, 2, 3]],
                None,
                true,
            ),
            "cube" => {
                let (v, t) = cube();
                (v, t, None, true)
            }
            "sphere" => {
                let center = match self.take(&mut p, "center") {
                    Some(c) => self.vec3(c, "value")?,
                    None => DVec3::ZERO,
                };
                let radius = self.float(&mut p, "radius", 1.0)?;
                if !(radius > 0.0) {
                    return Err(self.err(node, &format!("radius {radius} must be positive")));
                }
                if let Some(t) = &to_world {
                    let l = [t.matrix.x_axis, t.matrix.y_axis, t.matrix.z_axis]
                        .map(|a| a.truncate().length());
                    let shear = t
                        .matrix
                        .x_axis
                        .truncate()
                        .dot(t.matrix.y_axis.truncate())
                        .abs()
                        + t.matrix
                            .y_axis
                            .truncate()
                            .dot(t.matrix.z_axis.truncate())
                            .abs()
                        + t.matrix
                            .x_axis
                            .truncate()
                            .dot(t.matrix.z_axis.truncate())
                            .abs();
                    if (l[0] - l[1]).abs() > 1e-6 * l[0]
                        || (l[0] - l[2]).abs() > 1e-6 * l[0]
                        || shear > 1e-6 * l[0] * l[0]
                    {
                        let tnode = node
                            .children()
                            .find(|c| c.attribute("name") == Some("to_world"))
                            .unwrap_or(node);
                        return Err(self.err(
                            tnode,
                            "bad to_world for a sphere: non-uniform scale or shear",
                        ));
                    }
                }
                let (v, t) = sphere();
                (
                    v.iter().map(|&x| center + radius * x).collect(),
                    t,
                    None,
                    true,
                )
            }
            other => {
                return Err(self.err(
                    node,
                    &format!(
                        "shape '{other}' is not supported (obj, ply, rectangle, cube, sphere)"
                    ),
                ))
            }
        };
        if let Some(t) = &to_world {
            for v in &mut positions {
                *v = t.matrix.transform_point3(*v);
            }
            if analytic && t.matrix.determinant() < 0.0 {
                tris.iter_mut().for_each(|t| t.swap(1, 2));
            }
        }
        if flip {
            tris.iter_mut().for_each(|t| t.swap(1, 2));
        }
        let positions: Vec<Vec3> = positions.iter().map(|v| v.as_vec3()).collect();
        if !positions.iter().all(|v| v.is_finite()) {
            return Err(self.err(node, "the shape's vertices overflow f32"));
        }
        if let Some(normals) = normals {
            let normals = normals.map(|n| {
                let nt = to_world.as_ref().map_or(glam::DMat3::IDENTITY, |t| {
                    glam::DMat3::from_mat4(t.matrix).inverse().transpose()
                });
                let sign = if flip { -1.0 } else { 1.0 };
                n.iter()
                    .map(|c| c.map(|v| (nt * v.as_dvec3()).normalize_or_zero().as_vec3() * sign))
                    .collect::<Vec<_>>()
            });
            let worst = shading_normal_deviation(&positions, &tris, normals.as_deref());
            if worst > 1e-3 {
                let whose = if normals.is_some() {
                    "the file's vertex normals"
                } else {
                    "Mitsuba's smooth vertex normals (face_normals is false)"
                };
                self.approx(node, &format!("{whose} differ from the face normals by up to {:.3} degrees; wisp shades with face normals", worst.to_degrees()), "face normals (set face_normals to true for the same in Mitsuba)")?;
            }
        }
        let children: Vec<Node> = node
            .children()
            .filter(|c| c.has_tag_name("bsdf") || c.has_tag_name("ref"))
            .collect();
        let bsdf = match children.as_slice() {
            [] => Material::Lambert(Lambert {
                kd: Vec3::splat(0.5),
            }),
            [one] => self.bsdf(*one)?,
            [_, second, ..] => return Err(self.err(*second, "a shape has one BSDF")),
        };
        let mut emission = Vec3::ZERO;
        for e in node.children().filter(|c| c.has_tag_name("emitter")) {
            let t = self.need_attr(e, "type")?;
            if t != "area" {
                return Err(self.err(e, &format!("a shape's emitter must be 'area', not '{t}'")));
            }
            let mut ep = self.props(e)?;
            emission = self.color(&mut ep, "radiance", 1.0)?;
            if emission.min_element() < 0.0 || !emission.is_finite() {
                return Err(self.err(
                    e,
                    &format!("radiance {emission} must be finite and not negative"),
                ));
            }
            self.finish(ep, &[])?;
        }
        self.finish(p, &["bsdf", "ref", "emitter"])?;
        let material_name = children
            .first()
            .and_then(|c| c.attribute("id"))
            .map(String::from)
            .unwrap_or_else(|| format!("bsdf-line-{}", self.line(node)));
        let material = out.material(SceneMaterial {
            name: material_name,
            bsdf,
            emission,
        });
        let object = node
            .attribute("id")
            .map(String::from)
            .unwrap_or_else(|| format!("{kind}-line-{}", self.line(node)));
        out.objects.push((object, material, positions, tris));
        Ok(())
    }

    fn emitter(&mut self, node: Node<'a, 'input>, out: &mut Builder) -> Result<()> {
        let kind = self.need_attr(node, "type")?;
        if kind != "point" {
            let what = if kind == "area" {
                "an area emitter outside a shape".to_string()
            } else {
                format!("emitter '{kind}' is not supported (wisp has point and area)")
            };
            return self.approx(node, &what, "nothing (the emitter is dropped)");
        }
        let mut p = self.props(node)?;
        let intensity = self.color(&mut p, "intensity", 1.0)?;
        let position = match (self.take(&mut p, "position"), self.take(&mut p, "to_world")) {
            (Some(pos), None) => self.vec3(pos, "value")?,
            (None, Some(t)) => self.transform(t)?.matrix.w_axis.truncate(),
            (None, None) => DVec3::ZERO,
            (Some(_), Some(t)) => {
                return Err(self.err(t, "a point emitter has position or to_world, not both"))
            }
        };
        if intensity.min_element() < 0.0 || !intensity.is_finite() {
            return Err(self.err(
                node,
                &format!("intensity {intensity} must be finite and not negative"),
            ));
        }
        self.finish(p, &[])?;
        out.point_lights.push(PointLight {
            position: position.as_vec3().to_array(),
            intensity: intensity.to_array(),
        });
        Ok(())
    }
}

/// Mitsuba's named indices of refraction (its documentation's table).
const IOR_PRESETS: &[(&str, f64)] = &[
    ("vacuum", 1.0),
    ("helium", 1.00004),
    ("hydrogen", 1.00013),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.333),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.47),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.575),
    ("diamond", 2.419),
];

/// The modified Phong exponent whose lobe width matches a Beckmann roughness: the inverse of
/// the peer converter's `alpha = sqrt(2 / (4 n + 2))` (scripts/peer/mitsuba_scene.py).
fn phong_exponent(alpha: f64) -> f32 {
    ((0.5 / (alpha * alpha) - 0.5).max(0.0) as f32).min(super::loader::MAX_PHONG_EXPONENT)
}

/// The exact modified Phong parameters wisp's exporter writes in a comment before the
/// `blendbsdf` that approximates them for Mitsuba: `wisp:phong kd=r,g,b ks=r,g,b exponent=n`.
fn wisp_phong(node: Node) -> Option<(Vec3, Vec3, f32)> {
    let comment = node
        .prev_sibling()
        .filter(|n| n.is_text())
        .and_then(|n| n.prev_sibling())
        .or_else(|| node.prev_sibling())?;
    let text = comment
        .is_comment()
        .then(|| comment.text())
        .flatten()?
        .trim();
    let rest = text.strip_prefix("wisp:phong ")?;
    let mut kd = None;
    let mut ks = None;
    let mut exponent = None;
    for part in rest.split_whitespace() {
        let (key, value) = part.split_once('=')?;
        let v: Vec<f32> = value
            .split(',')
            .map(|x| x.parse().ok())
            .collect::<Option<_>>()?;
        match (key, v.as_slice()) {
            ("kd", [r, g, b]) => kd = Some(Vec3::new(*r, *g, *b)),
            ("ks", [r, g, b]) => ks = Some(Vec3::new(*r, *g, *b)),
            ("exponent", [n]) => exponent = Some(*n),
            _ => return None,
        }
    }
    Some((kd?, ks?, exponent?))
}

/// The largest angle (radians) between a triangle's face normal and the shading normal Mitsuba
/// would use at one of its corners: the file's (`Some`, per triangle corner), or else the
/// average of the faces around the vertex, which Mitsuba computes when a mesh has none and
/// `face_normals` is false.
fn shading_normal_deviation(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    normals: Option<&[[Vec3; 3]]>,
) -> f64 {
    let face = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|i| positions[i as usize].as_dvec3());
        (b - a).cross(c - a).normalize_or_zero()
    };
    let mut smooth = Vec::new();
    if normals.is_none() {
        smooth = vec![DVec3::ZERO; positions.len()];
        // Weighted by the corner's angle, as Mitsuba's `recompute_vertex_normals` does.
        for t in tris {
            let f = face(t);
            let p = t.map(|i| positions[i as usize].as_dvec3());
            for c in 0..3 {
                let (u, v) = (p[(c + 1) % 3] - p[c], p[(c + 2) % 3] - p[c]);
                let angle = u
                    .normalize_or_zero()
                    .dot(v.normalize_or_zero())
                    .clamp(-1.0, 1.0)
                    .acos();
                smooth[t[c] as usize] += angle * f;
            }
        }
        smooth.iter_mut().for_each(|s| *s = s.normalize_or_zero());
    }
    let mut worst: f64 = 0.0;
    for (k, t) in tris.iter().enumerate() {
        let f = face(t);
        if f == DVec3::ZERO {
            continue;
        }
        for c in 0..3 {
            let n = match normals {
                Some(n) => n[k][c].as_dvec3(),
                None => smooth[t[c] as usize],
            };
            worst = worst.max(f.dot(n).clamp(-1.0, 1.0).acos());
        }
    }
    worst
}

/// Mitsuba's cube: `[-1, 1]^3`, four vertices per face, wound outwards.
fn cube() -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    let mut t = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let n = DVec3::AXES[axis] * sign;
            let u = DVec3::AXES[(axis + 1) % 3];
            let w = n.cross(u);
            let base = v.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                v.push(n + a * u + b * w);
            }
            t.push([base, base + 1, base + 2]);
            t.push([base, base + 2, base + 3]);
        }
    }
    (v, t)
}

/// Latitude rings of the tessellated sphere (twice as many longitude segments).
pub const SPHERE_RINGS: u32 = 64;

/// A unit sphere tessellated into `SPHERE_RINGS` rings of `2 SPHERE_RINGS` segments, wound
/// outwards, its radius scaled so that its area is `4 pi`: an emitting sphere keeps its power,
/// and the surface stays within 4e-4 of the unit sphere (vertices 2.5e-4 outside, faces at
/// most 3.5e-4 inside).
fn sphere() -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let rings = SPHERE_RINGS;
    let segs = 2 * rings;
    let mut v = vec![DVec3::Z];
    for i in 1..rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
            v.push(DVec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ));
        }
    }
    v.push(-DVec3::Z);
    let south = (v.len() - 1) as u32;
    let at = |i: u32, j: u32| 1 + (i - 1) * segs + j % segs;
    let mut t = Vec::new();
    for j in 0..segs {
        t.push([0, at(1, j), at(1, j + 1)]);
        t.push([south, at(rings - 1, j + 1), at(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    let area: f64 = t
        .iter()
        .map(|tri| {
            let [a, b, c] = tri.map(|i| v[i as usize]);
            0.5 * (b - a).cross(c - a).length()
        })
        .sum();
    let s = (4.0 * std::f64::consts::PI / area).sqrt();
    (v.iter().map(|&x| x * s).collect(), t)
}

/// The corner normals of each triangle.
type CornerNormals = Vec<[Vec3; 3]>;

/// The geometry of an OBJ file (Mitsuba's `obj` shape ignores its materials): positions,
/// fanned triangles, and each corner's normal when every corner has one.
fn read_obj(path: &Path) -> Result<MeshData> {
    let label = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("{label}: cannot read"))?;
    super::loader::check_obj_lines(&text, &label)?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _) = tobj::load_obj_buf(
        &mut std::io::BufReader::new(text.as_bytes()),
        &options,
        |_| Err(tobj::LoadError::OpenFileFailed),
    )
    .map_err(|e| anyhow!("{label}: cannot parse OBJ: {e}"))?;
    let mut positions = Vec::new();
    let mut tris = Vec::new();
    let mut normals = Some(Vec::new());
    for model in &models {
        let m = &model.mesh;
        let base = positions.len() as u32;
        positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        let count = (m.positions.len() / 3) as u32;
        for (k, tri) in m.indices.chunks_exact(3).enumerate() {
            if tri.iter().any(|&i| i >= count) {
                bail!(
                    "{label}: face index out of range in object '{}'",
                    model.name
                );
            }
            tris.push([base + tri[0], base + tri[1], base + tri[2]]);
            let corner = |c: usize| {
                let j = *m.normal_indices.get(3 * k + c)? as usize;
                let n = m.normals.get(3 * j..3 * j + 3)?;
                Some(Vec3::new(n[0], n[1], n[2]))
            };
            match (&mut normals, corner(0), corner(1), corner(2)) {
                (Some(all), Some(a), Some(b), Some(c)) => all.push([a, b, c]),
                _ => normals = None,
            }
        }
    }
    if normals.as_ref().is_some_and(|n| n.is_empty()) {
        normals = None;
    }
    Ok((positions, tris, normals))
}
