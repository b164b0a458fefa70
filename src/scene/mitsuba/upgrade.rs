//! Mitsuba 0.5/0.6 scenes as Mitsuba 3 text, line for line, so that the Mitsuba 3 reader
//! ([`super`]) reads them and its messages name the lines of the user's file.
//!
//! The document is not re-serialised: edits are byte ranges of the original text (attribute
//! values, tag names, whole elements), and a dropped element leaves its line breaks behind.
//! What is upgraded follows Mitsuba 3's own in-memory upgrade of pre-2.0 files
//! (`upgrade_tree` in `src/core/xml.cpp` up to 3.6, `upgrade_from_v1` in `src/core/parser.cpp`
//! since): every `name` except a `<default>`'s from camelCase to snake_case (`toWorld` ->
//! `to_world`, `intIOR` -> `int_ior`), `<lookAt>` -> `<lookat>`, an `id` starting with `_` ->
//! `ID_..__UPGR`, a `diffuse` BSDF's `diffuse_reflectance` -> `reflectance`, and
//! `uoffset`/`voffset`/`uscale`/`vscale` floats -> a `<transform name="to_uv">`. Beyond it,
//! what Mitsuba 3 lacks and the file can say without it: `<srgb>` -> `<rgb>` of the linear
//! values (0.x decodes `<srgb>` with the sRGB curve; Mitsuba 3 has no `<srgb>`), `#rrggbb`
//! colours as numbers, `intent` attributes dropped, `uvscale` (0.6's default for both scales)
//! in the `to_uv`, `ldrfilm` -> `hdrfilm` (wisp writes an sRGB PNG beside its EXR) without
//! `gamma`, `banner`, `tonemapMethod`, `exposure`, `key`, `burn`, the `sobol`, `halton` and
//! `hammersley` samplers -> `independent` (wisp picks its own sampler) without `scramble`, and
//! an integrator's `strictNormals` dropped. Each of these is a note. Anything else stays as
//! written, for the Mitsuba 3 reader to accept or to report with file and line.
//!
//! Departures from Mitsuba 3's upgrader: a `to_uv` scales, then offsets (`uv * scale +
//! offset`, as 0.x evaluates textures; Mitsuba 3's upgrader offsets first), and keeps the
//! numbers' text (Mitsuba 3.6 prints them with six decimals).

use anyhow::{anyhow, bail, Result};
use roxmltree::{Document, Node, NodeId};
use std::collections::{BTreeMap, HashSet};
use std::ops::Range;

/// The text of a Mitsuba 3 scene equivalent to `text` (a 0.5/0.6 file), with the same line structure, and notes on what was changed or ignored.
pub fn upgrade(text: &str, label: &str) -> Result<(String, Vec<String>)> {
    let doc = Document::parse(text).map_err(|e| anyhow!("{label}: malformed XML: {e}"))?;
    let root = doc.root_element();
    let version = root.attribute("version").unwrap_or("");
    if root.tag_name().name() != "scene" || !version.starts_with("0.") {
        bail!("{label}: not a Mitsuba 0.x scene (<scene version=\"0.x.y\">)");
    }
    let mut up = Upgrader {
        text,
        doc: &doc,
        label,
        edits: Vec::new(),
        notes: Vec::new(),
        renamed: BTreeMap::new(),
        dropped: HashSet::new(),
    };
    let attr = root.attribute_node("version").expect("checked above");
    up.edits.push(Edit {
        range: attr.range_value(),
        text: "3.0.0".into(),
    });
    // Whole elements first (dropped or replaced), so that nothing inside them is edited or
    // noted.
    for node in doc.descendants().filter(Node::is_element) {
        up.plugin(node);
    }
    for node in doc.descendants().filter(Node::is_element) {
        if !node.ancestors().any(|a| up.dropped.contains(&a.id())) {
            up.element(node);
        }
    }
    let mut notes = Vec::new();
    if !up.renamed.is_empty() {
        let list: Vec<String> = up
            .renamed
            .iter()
            .map(|((from, to), n)| format!("{from} -> {to} ({n})"))
            .collect();
        notes.push(format!(
            "{label}: a Mitsuba {version} scene, read as Mitsuba 3: renamed {}",
            list.join(", ")
        ));
    } else {
        notes.push(format!(
            "{label}: a Mitsuba {version} scene, read as Mitsuba 3"
        ));
    }
    notes.append(&mut up.notes);
    let out = apply(text, up.edits)?;
    // The promise this module makes: the same lines, and well-formed XML.
    if out.matches('\n').count() != text.matches('\n').count() {
        bail!("{label}: internal error: the upgrade changed the number of lines");
    }
    Document::parse(&out)
        .map_err(|e| anyhow!("{label}: internal error: the upgrade wrote malformed XML: {e}"))?;
    Ok((out, notes))
}

/// camelCase to snake_case as Mitsuba 3 does it (`camel_to_underscore_case`): an underscore
/// before an upper-case letter that follows a lower-case one, that letter and the upper-case
/// letters right after it lowered (`intIOR` -> `int_ior`). ASCII only.
pub fn snake_case(name: &str) -> String {
    let b = name.as_bytes();
    let mut out = String::with_capacity(name.len() + 4);
    let mut i = 0;
    while i < b.len() {
        let c = b[i] as char;
        if i > 0 && b[i - 1].is_ascii_lowercase() && c.is_ascii_uppercase() {
            out.push('_');
            out.push(c.to_ascii_lowercase());
            while i + 1 < b.len() && b[i + 1].is_ascii_uppercase() {
                i += 1;
                out.push((b[i] as char).to_ascii_lowercase());
            }
        } else {
            out.push(c);
        }
        i += 1;
    }
    out
}

/// One replacement of a byte range of the original text.
struct Edit {
    range: Range<usize>,
    text: String,
}

/// Applies edits; one inside another's range is dropped (the outer one replaces it).
fn apply(text: &str, mut edits: Vec<Edit>) -> Result<String> {
    edits.sort_by_key(|e| (e.range.start, std::cmp::Reverse(e.range.end)));
    let mut out = String::with_capacity(text.len() + 256);
    let mut pos = 0;
    for e in edits {
        if e.range.start < pos {
            if e.range.end <= pos {
                continue;
            }
            bail!(
                "internal error: overlapping upgrade edits at byte {}",
                e.range.start
            );
        }
        out.push_str(&text[pos..e.range.start]);
        out.push_str(&e.text);
        pos = e.range.end;
    }
    out.push_str(&text[pos..]);
    Ok(out)
}

/// The line breaks of `s`: what a dropped element leaves, so the lines after it keep their
/// numbers.
fn newlines(s: &str) -> String {
    "\n".repeat(s.matches('\n').count())
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('"', "&quot;")
}

/// The sRGB decoding curve (Mitsuba 0.x `Spectrum::fromSRGB`).
fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// A 0.x colour value: `#rrggbb`, or one or three numbers (comma or space separated).
fn color_values(value: &str) -> Option<Vec<f64>> {
    let tokens: Vec<&str> = value
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .collect();
    match tokens.as_slice() {
        [hex] if hex.len() == 7 && hex.starts_with('#') => {
            let v = u32::from_str_radix(&hex[1..], 16).ok()?;
            Some(
                [16, 8, 0]
                    .iter()
                    .map(|s| ((v >> s) & 0xff) as f64 / 255.0)
                    .collect(),
            )
        }
        [_] | [_, _, _] => tokens.iter().map(|t| t.parse::<f64>().ok()).collect(),
        _ => None,
    }
}

fn join(values: &[f64]) -> String {
    let v: Vec<String> = values.iter().map(|x| format!("{x}")).collect();
    v.join(", ")
}

/// Film properties of 0.x's `ldrfilm` that an `hdrfilm` does not have.
const LDR_ONLY: &[(&str, &str)] = &[
    ("gamma", "wisp's PNG beside the EXR is sRGB-encoded"),
    ("banner", "Mitsuba 3 films have no banner"),
    ("tonemapMethod", "wisp's PNG is the linear image, clamped"),
    ("exposure", "wisp's --exposure sets the PNG's"),
    ("key", "no Reinhard tone mapping in Mitsuba 3"),
    ("burn", "no Reinhard tone mapping in Mitsuba 3"),
];

/// Texture coordinate properties of 0.x's `Texture2D`.
const UV_PROPS: &[&str] = &["uoffset", "voffset", "uscale", "vscale", "uvscale"];

struct Upgrader<'a, 'input> {
    text: &'input str,
    doc: &'a Document<'input>,
    label: &'a str,
    edits: Vec<Edit>,
    notes: Vec<String>,
    /// (from, to) -> count, for the summary note.
    renamed: BTreeMap<(String, String), usize>,
    /// Elements replaced as a whole: nothing inside them is edited.
    dropped: HashSet<NodeId>,
}

impl<'a, 'input> Upgrader<'a, 'input> {
    fn line(&self, node: Node) -> u32 {
        self.doc.text_pos_at(node.range().start).row
    }

    /// "file:line: <tag type=".." name="..">", with the file's own names.
    fn at(&self, node: Node) -> String {
        let mut s = format!(
            "{}:{}: <{}",
            self.label,
            self.line(node),
            node.tag_name().name()
        );
        for key in ["type", "name"] {
            if let Some(v) = node.attribute(key) {
                s.push_str(&format!(" {key}=\"{v}\""));
            }
        }
        s + ">"
    }

    fn note(&mut self, node: Node, msg: &str) {
        let n = format!("{}: {msg}", self.at(node));
        self.notes.push(n);
    }

    fn set_attr(&mut self, node: Node, key: &str, value: &str) {
        if let Some(a) = node.attribute_node(key) {
            self.edits.push(Edit {
                range: a.range_value(),
                text: escape(value),
            });
        }
    }

    fn remove_attr(&mut self, node: Node, key: &str) {
        if let Some(a) = node.attribute_node(key) {
            // With the blank before it, which the start tag's name always leaves.
            let r = a.range();
            let start = self.text[..r.start].trim_end_matches([' ', '\t']).len();
            self.edits.push(Edit {
                range: start..r.end,
                text: newlines(&self.text[start..r.end]),
            });
        }
    }

    /// Replaces a whole element (its line breaks kept after `with`).
    fn replace_element(&mut self, node: Node, with: &str) {
        let r = node.range();
        self.edits.push(Edit {
            text: format!("{with}{}", newlines(&self.text[r.clone()])),
            range: r,
        });
        self.dropped.insert(node.id());
    }

    fn drop_element(&mut self, node: Node, why: &str) {
        self.replace_element(node, "");
        self.note(node, &format!("dropped ({why})"));
    }

    /// Renames the start tag and, if there is one, the end tag.
    fn rename_tag(&mut self, node: Node, to: &str) {
        let r = node.range();
        let len = node.tag_name().name().len();
        self.edits.push(Edit {
            range: r.start + 1..r.start + 1 + len,
            text: to.into(),
        });
        let element = &self.text[r.clone()];
        if !element.ends_with("/>") {
            if let Some(i) = element.rfind("</") {
                let s = r.start + i + 2;
                self.edits.push(Edit {
                    range: s..s + len,
                    text: to.into(),
                });
            }
        }
    }

    /// The property name of a child, as Mitsuba 3 will see it.
    fn prop(node: Node) -> Option<String> {
        node.attribute("name").map(snake_case)
    }

    /// Plugin-level edits: elements dropped or replaced, plugin types changed.
    fn plugin(&mut self, node: Node<'a, 'input>) {
        let tag = node.tag_name().name();
        let kind = node.attribute("type").unwrap_or("");
        let children: Vec<Node> = node.children().filter(Node::is_element).collect();
        let named = |n: &str| -> Vec<Node<'a, 'input>> {
            children
                .iter()
                .copied()
                .filter(|c| Self::prop(*c).as_deref() == Some(n))
                .collect()
        };
        match (tag, kind) {
            ("integrator", _) => {
                for c in named("strict_normals") {
                    self.drop_element(c, "Mitsuba 3 has no strict normals");
                }
            }
            ("sampler", "sobol" | "halton" | "hammersley") => {
                self.set_attr(node, "type", "independent");
                self.note(
                    node,
                    "read as an independent sampler (Mitsuba 3 has no such sampler; wisp picks its own), with its sample count",
                );
                for c in named("scramble") {
                    self.drop_element(c, "a parameter of the sampler replaced");
                }
            }
            ("film", "ldrfilm") => {
                self.set_attr(node, "type", "hdrfilm");
                self.note(
                    node,
                    "read as an hdrfilm of its size and pixel format (wisp writes the EXR and an sRGB PNG beside it)",
                );
                for (name, why) in LDR_ONLY {
                    for c in named(&snake_case(name)) {
                        self.drop_element(c, why);
                    }
                }
                for c in named("file_format") {
                    if c.attribute("value") != Some("openexr") {
                        self.set_attr(c, "value", "openexr");
                        self.note(c, "written as openexr (an hdrfilm's file format)");
                    }
                }
            }
            _ => {}
        }
        self.upgrade_uv_transform(node, &children);
    }

    /// `uoffset`, `voffset`, `uscale`, `vscale`, `uvscale` floats -> one `to_uv` transform, in
    /// the place of the first of them.
    fn upgrade_uv_transform(&mut self, node: Node<'a, 'input>, children: &[Node<'a, 'input>]) {
        let uv: Vec<(String, Node)> = children
            .iter()
            .filter(|c| c.tag_name().name() == "float")
            .filter_map(|c| Some((Self::prop(*c)?, *c)))
            .filter(|(n, _)| UV_PROPS.contains(&n.as_str()))
            .collect();
        let Some((_, first)) = uv.first() else {
            return;
        };
        // The numbers' text as written (a `$name` stays one).
        let raw = |n: &str| {
            uv.iter().rev().find(|(m, _)| m == n).and_then(|(_, c)| {
                c.attribute_node("value")
                    .map(|a| self.text[a.range_value()].to_string())
            })
        };
        let both = raw("uvscale");
        let scale = [
            raw("uscale").or(both.clone()),
            raw("vscale").or(both.clone()),
        ]
        .map(|v| v.unwrap_or_else(|| "1".into()));
        let offset = [raw("uoffset"), raw("voffset")].map(|v| v.unwrap_or_else(|| "0".into()));
        let is = |v: &[String; 2], x: f64| v.iter().all(|s| s.trim().parse::<f64>() == Ok(x));
        let mut t = String::from("<transform name=\"to_uv\">");
        if !is(&scale, 1.0) {
            t += &format!("<scale x=\"{}\" y=\"{}\"/>", scale[0], scale[1]);
        }
        if !is(&offset, 0.0) {
            t += &format!("<translate x=\"{}\" y=\"{}\"/>", offset[0], offset[1]);
        }
        t += "</transform>";
        let first = *first;
        self.replace_element(first, &t);
        for (_, c) in &uv[1..] {
            self.replace_element(*c, "");
        }
        let names: Vec<&str> = uv.iter().map(|(n, _)| n.as_str()).collect();
        self.note(
            node,
            &format!(
                "{} written as {t} (uv * scale + offset, as Mitsuba 0.x)",
                names.join(", ")
            ),
        );
    }

    /// Element-level edits: names, tags, colours, ids.
    fn element(&mut self, node: Node<'a, 'input>) {
        let tag = node.tag_name().name();
        if tag != "default" {
            if let Some(name) = node.attribute("name") {
                let mut to = snake_case(name);
                let parent_diffuse = node.parent_element().is_some_and(|p| {
                    p.tag_name().name() == "bsdf" && p.attribute("type") == Some("diffuse")
                });
                if parent_diffuse && to == "diffuse_reflectance" {
                    to = "reflectance".into();
                }
                if to != name {
                    self.set_attr(node, "name", &to);
                    *self.renamed.entry((name.into(), to)).or_default() += 1;
                }
            }
        }
        if let Some(id) = node.attribute("id").filter(|id| id.starts_with('_')) {
            let to = format!("ID{id}__UPGR");
            self.set_attr(node, "id", &to);
            self.note(
                node,
                &format!(
                    "id \"{id}\" written as \"{to}\" (Mitsuba 3 reserves a leading underscore)"
                ),
            );
        }
        match tag {
            "lookAt" => self.rename_tag(node, "lookat"),
            "srgb" => self.srgb(node),
            "rgb" => {
                if let Some(v) = node
                    .attribute("value")
                    .filter(|v| v.trim().starts_with('#'))
                {
                    if let Some(c) = color_values(v) {
                        let to = join(&c);
                        self.set_attr(node, "value", &to);
                        self.note(node, &format!("\"{v}\" written as \"{to}\""));
                    }
                }
            }
            _ => {}
        }
        if matches!(tag, "rgb" | "srgb" | "spectrum") {
            if let Some(intent) = node.attribute("intent") {
                self.remove_attr(node, "intent");
                self.note(
                    node,
                    &format!("intent=\"{intent}\" dropped (Mitsuba 3 has no conversion intent)"),
                );
            }
        }
    }

    /// `<srgb value="v">` -> `<rgb value="linear v">`.
    fn srgb(&mut self, node: Node<'a, 'input>) {
        let value = node.attribute("value").unwrap_or("");
        let Some(c) = color_values(value) else {
            self.note(
                node,
                &format!("kept: its value \"{value}\" is not one or three numbers or #rrggbb"),
            );
            return;
        };
        let linear: Vec<f64> = c.into_iter().map(srgb_to_linear).collect();
        let to = join(&linear);
        self.rename_tag(node, "rgb");
        self.set_attr(node, "value", &to);
        self.note(
            node,
            &format!(
                "written as <rgb value=\"{to}\"> (the sRGB value \"{value}\" decoded to linear)"
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn shared(rel: &str) -> PathBuf {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/scenes")
            .join(rel);
        assert!(p.is_file(), "{} is missing", p.display());
        p
    }

    fn scene(body: &str) -> String {
        format!("<scene version=\"0.6.0\">\n{body}\n</scene>\n")
    }

    fn up(body: &str) -> (String, Vec<String>) {
        upgrade(&scene(body), "t.xml").unwrap()
    }

    #[test]
    fn upgrade_snake_case_as_mitsuba_3() {
        for (from, to) in [
            ("toWorld", "to_world"),
            ("intIOR", "int_ior"),
            ("extIOR", "ext_ior"),
            ("extEta", "ext_eta"),
            ("maxDepth", "max_depth"),
            ("rrDepth", "rr_depth"),
            ("sampleCount", "sample_count"),
            ("diffuseReflectance", "diffuse_reflectance"),
            ("specularReflectance", "specular_reflectance"),
            ("faceNormals", "face_normals"),
            ("flipNormals", "flip_normals"),
            ("filterType", "filter_type"),
            ("fileFormat", "file_format"),
            ("pixelFormat", "pixel_format"),
            ("hideEmitters", "hide_emitters"),
            ("fovAxis", "fov_axis"),
            ("focusDistance", "focus_distance"),
            ("apertureRadius", "aperture_radius"),
            ("cutoffAngle", "cutoff_angle"),
            ("beamWidth", "beam_width"),
            ("cropOffsetX", "crop_offset_x"),
            ("cropOffsetY", "crop_offset_y"),
            ("cropWidth", "crop_width"),
            ("cropHeight", "crop_height"),
            ("nearClip", "near_clip"),
            ("farClip", "far_clip"),
            ("shapeIndex", "shape_index"),
            ("uoffset", "uoffset"),
            ("IOR", "IOR"),
            ("alpha", "alpha"),
            ("already_snake", "already_snake"),
        ] {
            assert_eq!(snake_case(from), to, "{from}");
        }
    }

    #[test]
    fn upgrade_renames_names_but_not_defaults() {
        let (out, notes) = up(concat!(
            "<default name=\"sampleCount\" value=\"4\"/>\n",
            "<bsdf type=\"dielectric\"><float name=\"intIOR\" value=\"1.5\"/>",
            "<float name=\"extIOR\" value=\"1\"/></bsdf>\n",
            "<bsdf type=\"roughconductor\"><float name=\"extEta\" value=\"1\"/>",
            "<rgb name=\"specularReflectance\" value=\"0.5\"/></bsdf>",
        ));
        assert!(out.contains("<default name=\"sampleCount\""), "{out}");
        for n in ["int_ior", "ext_ior", "ext_eta", "specular_reflectance"] {
            assert!(out.contains(&format!("name=\"{n}\"")), "{n}: {out}");
        }
        assert!(out.starts_with("<scene version=\"3.0.0\">"), "{out}");
        assert!(notes[0].contains("intIOR -> int_ior (1)"), "{notes:?}");
    }

    #[test]
    fn upgrade_diffuse_reflectance_of_a_diffuse_bsdf() {
        let (out, _) = up(concat!(
            "<bsdf type=\"diffuse\"><rgb name=\"diffuseReflectance\" value=\"0.5\"/></bsdf>\n",
            "<bsdf type=\"plastic\"><rgb name=\"diffuseReflectance\" value=\"0.5\"/></bsdf>",
        ));
        assert!(
            out.contains("<bsdf type=\"diffuse\"><rgb name=\"reflectance\""),
            "{out}"
        );
        assert!(out.contains("<bsdf type=\"plastic\"><rgb name=\"diffuse_reflectance\""));
    }

    #[test]
    fn upgrade_lookat_tag() {
        let (out, _) = up(concat!(
            "<sensor type=\"perspective\"><transform name=\"toWorld\">",
            "<lookAt origin=\"0 0 5\" target=\"0 0 0\" up=\"0 1 0\"/></transform></sensor>\n",
            "<sensor type=\"perspective\"><transform name=\"toWorld\">\n",
            "<lookAt origin=\"0 0 5\" target=\"0 0 0\" up=\"0 1 0\">\n</lookAt></transform></sensor>",
        ));
        assert_eq!(out.matches("<lookat ").count(), 2, "{out}");
        assert!(
            out.contains("</lookat>") && !out.contains("lookAt"),
            "{out}"
        );
    }

    #[test]
    fn upgrade_uv_scale_and_offset_to_uv() {
        let (out, notes) = up(concat!(
            "<texture type=\"bitmap\" name=\"reflectance\">\n",
            "  <string name=\"filename\" value=\"a.png\"/>\n",
            "  <float name=\"uvscale\" value=\"4\"/>\n",
            "  <float name=\"voffset\" value=\"0.5\"/>\n",
            "</texture>\n",
            "<texture type=\"checkerboard\"><float name=\"uscale\" value=\"2\"/>",
            "<float name=\"vscale\" value=\"3\"/></texture>\n",
            "<texture type=\"bitmap\"><float name=\"uscale\" value=\"1\"/></texture>",
        ));
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(
            lines[3].trim(),
            "<transform name=\"to_uv\"><scale x=\"4\" y=\"4\"/><translate x=\"0\" y=\"0.5\"/></transform>",
            "{out}"
        );
        assert_eq!(lines[4].trim(), "", "{out}");
        assert!(
            lines[6].contains(
                "<texture type=\"checkerboard\"><transform name=\"to_uv\"><scale x=\"2\" y=\"3\"/></transform></texture>"
            ),
            "{out}"
        );
        assert!(
            lines[7].contains(
                "<texture type=\"bitmap\"><transform name=\"to_uv\"></transform></texture>"
            ),
            "{out}"
        );
        assert!(notes
            .iter()
            .any(|n| n.starts_with("t.xml:2: <texture type=\"bitmap\"")
                && n.contains("uvscale, voffset written as")));
        // The reader's order: scale first, then translate (uv * scale + offset).
        let doc = Document::parse(&out).unwrap();
        let t = doc
            .descendants()
            .find(|n| n.attribute("name") == Some("to_uv"))
            .unwrap();
        let ops: Vec<&str> = t.children().map(|c| c.tag_name().name()).collect();
        assert_eq!(ops, ["scale", "translate"]);
    }

    #[test]
    fn upgrade_srgb_to_linear_rgb() {
        let (out, notes) = up(concat!(
            "<bsdf type=\"diffuse\"><srgb name=\"reflectance\" value=\"0.5, 0.04, 1\"/></bsdf>\n",
            "<bsdf type=\"diffuse\"><srgb name=\"reflectance\" value=\"#ff0000\"></srgb></bsdf>\n",
            "<bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"#336699\" intent=\"reflectance\"/></bsdf>\n",
            "<bsdf type=\"diffuse\"><srgb name=\"reflectance\" value=\"$c\"/></bsdf>",
        ));
        let doc = Document::parse(&out).unwrap();
        let rgb: Vec<Node> = doc
            .descendants()
            .filter(|n| n.has_tag_name("rgb"))
            .collect();
        assert_eq!(rgb.len(), 3, "{out}");
        let v = color_values(rgb[0].attribute("value").unwrap()).unwrap();
        assert!((v[0] - 0.214041).abs() < 1e-6, "{v:?}");
        assert!((v[1] - 0.04 / 12.92).abs() < 1e-12 && v[2] == 1.0, "{v:?}");
        assert_eq!(rgb[1].attribute("value"), Some("1, 0, 0"));
        assert_eq!(
            color_values(rgb[2].attribute("value").unwrap()).unwrap(),
            [
                0x33 as f64 / 255.0,
                0x66 as f64 / 255.0,
                0x99 as f64 / 255.0
            ]
        );
        assert_eq!(rgb[2].attribute("intent"), None);
        assert!(!out.contains("</srgb>") && out.contains("</rgb>"), "{out}");
        // A value it cannot decode stays for the reader to report.
        assert!(
            out.contains("<srgb name=\"reflectance\" value=\"$c\"/>"),
            "{out}"
        );
        assert!(notes.iter().any(|n| n.starts_with("t.xml:2: <srgb")));
        assert!(notes
            .iter()
            .any(|n| n.contains("intent=\"reflectance\" dropped")));
    }

    #[test]
    fn upgrade_film_sampler_integrator() {
        let text = scene(concat!(
            "<integrator type=\"path\">\n",
            "  <integer name=\"maxDepth\" value=\"8\"/>\n",
            "  <boolean name=\"strictNormals\" value=\"true\"/>\n",
            "</integrator>\n",
            "<sensor type=\"perspective\">\n",
            "  <sampler type=\"sobol\"><integer name=\"sampleCount\" value=\"16\"/>",
            "<boolean name=\"scramble\" value=\"true\"/></sampler>\n",
            "  <sampler type=\"ldsampler\"/>\n",
            "  <film type=\"ldrfilm\">\n",
            "    <string name=\"fileFormat\" value=\"png\"/>\n",
            "    <float name=\"gamma\"\n value=\"2.2\"/>\n",
            "    <string name=\"tonemapMethod\" value=\"gamma\"/>\n",
            "    <float name=\"exposure\" value=\"1\"/>\n",
            "    <boolean name=\"banner\" value=\"false\"/>\n",
            "    <rfilter type=\"gaussian\"/>\n",
            "  </film>\n",
            "</sensor>",
        ));
        let (out, notes) = upgrade(&text, "t.xml").unwrap();
        assert_eq!(out.lines().count(), text.lines().count());
        for gone in [
            "strict", "scramble", "gamma", "tonemap", "exposure", "banner", "png",
        ] {
            assert!(!out.contains(gone), "{gone}: {out}");
        }
        for kept in [
            "<sampler type=\"independent\"><integer name=\"sample_count\" value=\"16\"/>",
            "<sampler type=\"ldsampler\"/>",
            "<film type=\"hdrfilm\">",
            "<string name=\"file_format\" value=\"openexr\"/>",
            "<rfilter type=\"gaussian\"/>",
            "<integer name=\"max_depth\" value=\"8\"/>",
        ] {
            assert!(out.contains(kept), "{kept}: {out}");
        }
        let doc = Document::parse(&out).unwrap();
        let rfilter = doc
            .descendants()
            .find(|n| n.has_tag_name("rfilter"))
            .unwrap();
        assert_eq!(doc.text_pos_at(rfilter.range().start).row, 16);
        let expect = [
            "t.xml:4: <boolean name=\"strictNormals\">: dropped (Mitsuba 3 has no strict normals)",
            "t.xml:7: <sampler type=\"sobol\">: read as an independent sampler",
            "t.xml:7: <boolean name=\"scramble\">: dropped",
            "t.xml:9: <film type=\"ldrfilm\">: read as an hdrfilm",
            "t.xml:10: <string name=\"fileFormat\">: written as openexr",
            "t.xml:11: <float name=\"gamma\">: dropped",
            "t.xml:13: <string name=\"tonemapMethod\">: dropped",
            "t.xml:14: <float name=\"exposure\">: dropped",
            "t.xml:15: <boolean name=\"banner\">: dropped",
        ];
        for e in expect {
            assert!(notes.iter().any(|n| n.starts_with(e)), "{e}: {notes:#?}");
        }
        // Nothing inside a dropped element is renamed or counted.
        assert!(!notes[0].contains("strictNormals"), "{}", notes[0]);
    }

    #[test]
    fn upgrade_leaves_unknown_things_alone() {
        let body = concat!(
            "<bsdf type=\"roughdiffuse\" id=\"a\"><float name=\"alpha\" value=\"1\"/>",
            "<weird name=\"xy\" value=\"q\"/></bsdf>\n",
            "<emitter type=\"sunsky\"><float name=\"turbidity\" value=\"3\"/></emitter>\n",
            "<hdrfilm/><texture type=\"bitmap\"><string name=\"filter_type\" value=\"trilinear\"/></texture>\n",
            "<shape type=\"obj\"><ref id=\"a\"/><float name=\"weird_thing\" value=\"1\"/></shape>",
        );
        let (out, notes) = up(body);
        assert_eq!(out, scene(body).replace("0.6.0", "3.0.0"));
        assert_eq!(notes.len(), 1, "{notes:?}");
    }

    #[test]
    fn upgrade_reserved_ids() {
        let (out, notes) =
            up("<bsdf type=\"diffuse\" id=\"_m\"/><shape type=\"obj\"><ref id=\"_m\"/></shape>");
        assert_eq!(out.matches("id=\"ID_m__UPGR\"").count(), 2, "{out}");
        assert_eq!(notes.len(), 3, "{notes:?}");
    }

    #[test]
    fn upgrade_refuses_other_versions() {
        let e = upgrade("<scene version=\"3.0.0\"/>", "t.xml").unwrap_err();
        assert!(
            format!("{e}").contains("t.xml: not a Mitsuba 0.x scene"),
            "{e}"
        );
        assert!(upgrade("<scene version=\"0.5.0\">", "t.xml").is_err());
    }

    /// The elements of a document in order, without `<default>`s and with `$name` replaced:
    /// (line, tag, type, name, value, id).
    fn elements(doc: &Document) -> Vec<(u32, String, String, String, String, String)> {
        let defaults: Vec<(String, String)> = doc
            .descendants()
            .filter(|n| n.has_tag_name("default"))
            .map(|n| {
                (
                    format!("${}", n.attribute("name").unwrap()),
                    n.attribute("value").unwrap().to_string(),
                )
            })
            .collect();
        let get = |n: Node, k: &str| {
            let mut v = n.attribute(k).unwrap_or("").to_string();
            for (from, to) in &defaults {
                v = v.replace(from, to);
            }
            v
        };
        doc.descendants()
            .filter(|n| n.is_element() && !n.has_tag_name("default"))
            .map(|n| {
                (
                    doc.text_pos_at(n.range().start).row,
                    n.tag_name().name().to_string(),
                    get(n, "type"),
                    get(n, "name"),
                    get(n, "value"),
                    get(n, "id"),
                )
            })
            .collect()
    }

    #[test]
    fn upgrade_cornell_box_matches_its_mitsuba_3_file() {
        let old = std::fs::read_to_string(shared("bitterli-cornell-box/scene_v0.6.xml")).unwrap();
        let new = std::fs::read_to_string(shared("bitterli-cornell-box/scene.xml")).unwrap();
        let (out, notes) = upgrade(&old, "scene_v0.6.xml").unwrap();
        assert_eq!(out.lines().count(), old.lines().count());
        let old_doc = Document::parse(&old).unwrap();
        let out_doc = Document::parse(&out).unwrap();
        let new_doc = Document::parse(&new).unwrap();
        let dropped = ["strictNormals", "gamma", "banner"];
        // Every element not dropped is on its line of the original file.
        let old_lines: Vec<(u32, String)> = elements(&old_doc)
            .into_iter()
            .filter(|e| !dropped.contains(&e.3.as_str()))
            .map(|e| (e.0, snake_case(&e.3)))
            .collect();
        let out_elements = elements(&out_doc);
        let out_lines: Vec<(u32, String)> =
            out_elements.iter().map(|e| (e.0, e.3.clone())).collect();
        assert_eq!(old_lines, out_lines);
        // And equals the Mitsuba 3 file's, but for its ids: "...BSDF" for the BSDFs (and the
        // refs to them), and one for each shape.
        let new_elements = elements(&new_doc);
        assert_eq!(out_elements.len(), new_elements.len());
        for (a, b) in out_elements.iter().zip(&new_elements) {
            assert_eq!(
                (&a.1, &a.2, &a.3, &a.4),
                (&b.1, &b.2, &b.3, &b.4),
                "line {}",
                a.0
            );
            match a.1.as_str() {
                "shape" => assert!(a.5.is_empty() && !b.5.is_empty()),
                _ if a.5.is_empty() => assert!(b.5.is_empty()),
                _ => assert_eq!(format!("{}BSDF", a.5), b.5),
            }
        }
        let expect = [
            "scene_v0.6.xml: a Mitsuba 0.5.0 scene, read as Mitsuba 3: renamed",
            "scene_v0.6.xml:6: <boolean name=\"strictNormals\">: dropped (Mitsuba 3 has no strict normals)",
            "scene_v0.6.xml:13: <sampler type=\"sobol\">: read as an independent sampler",
            "scene_v0.6.xml:16: <film type=\"ldrfilm\">: read as an hdrfilm",
            "scene_v0.6.xml:19: <string name=\"fileFormat\">: written as openexr",
            "scene_v0.6.xml:21: <float name=\"gamma\">: dropped",
            "scene_v0.6.xml:22: <boolean name=\"banner\">: dropped",
        ];
        assert_eq!(notes.len(), expect.len(), "{notes:#?}");
        for e in expect {
            assert!(notes.iter().any(|n| n.starts_with(e)), "{e}: {notes:#?}");
        }
        assert!(notes[0].contains("toWorld -> to_world (9)"), "{}", notes[0]);
    }

    #[test]
    fn upgrade_cornell_box_loads_as_its_mitsuba_3_file() {
        use crate::scene::mitsuba::parse_xml;
        let dir = shared("bitterli-cornell-box/scene.xml")
            .parent()
            .unwrap()
            .to_path_buf();
        let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
        let (old, old_w) = parse_xml(&read("scene_v0.6.xml"), "old.xml", &dir, "c", true).unwrap();
        let (new, new_w) = parse_xml(&read("scene.xml"), "new.xml", &dir, "c", true).unwrap();
        assert_eq!(old.positions, new.positions);
        assert_eq!(old.indices, new.indices);
        assert_eq!(old.tri_material, new.tri_material);
        assert_eq!(format!("{:?}", old.camera), format!("{:?}", new.camera));
        let look = |s: &crate::scene::Scene| -> Vec<String> {
            s.materials
                .iter()
                .map(|m| format!("{:?} {:?}", m.bsdf, m.emission))
                .collect()
        };
        assert_eq!(look(&old), look(&new));
        // The same approximations (tent filter, max_depth), on the same lines but for the
        // Mitsuba 3 file's five <default>s.
        let strip = |w: &[String]| -> Vec<String> {
            w.iter()
                .map(|s| s.split_once(": <").map(|(_, r)| r.to_string()).unwrap())
                .collect()
        };
        assert_eq!(strip(&old_w), strip(&new_w));
    }

    #[test]
    fn upgrade_living_room_names_match_mitsuba_3_9() {
        let old = std::fs::read_to_string(shared("bitterli-living-room/scene.xml")).unwrap();
        let v3 = std::fs::read_to_string(shared("bitterli-living-room/scene_v3.xml")).unwrap();
        let (out, notes) = upgrade(&old, "scene.xml").unwrap();
        assert_eq!(out.lines().count(), old.lines().count());
        let names = |text: &str| -> std::collections::BTreeSet<String> {
            let doc = Document::parse(text).unwrap();
            doc.descendants()
                .filter(|n| n.is_element() && !n.has_tag_name("default"))
                .filter_map(|n| n.attribute("name").map(String::from))
                .collect()
        };
        let mut ours = names(&out);
        // scene_v3.xml's hand edits (shared/scenes/README.md): the conductor's ext_eta
        // dropped; roughdiffuse's alpha is gone there but other BSDFs have one.
        assert!(ours.remove("ext_eta"));
        // Mitsuba 3.9's writer names an unnamed nested BSDF `_arg_0`.
        let mut theirs = names(&v3);
        theirs.remove("_arg_0");
        assert_eq!(ours, theirs);
        for n in ["strictNormals", "sobol", "ldrfilm", "gamma", "banner"] {
            assert!(notes.iter().any(|x| x.contains(n)), "{n}: {notes:#?}");
        }
        assert!(!out.contains("trilinear") || out.contains("\"filter_type\" value=\"trilinear\""));
    }
}
