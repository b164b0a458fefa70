//! Reading a plugin's properties: attributes with `$` defaults, typed values, colours and
//! transforms, and the check that every property given was read.

use super::{plugin_suffix, Ctx, Props, Transform, PROPERTY_TAGS};
use anyhow::{anyhow, Result};
use glam::{DMat4, DVec3, DVec4, Vec3};
use roxmltree::Node;
use std::collections::HashSet;

impl<'a, 'input> Ctx<'a, 'input> {
    /// The line of `node`, by binary search of the line starts (roxmltree's `text_pos_at`
    /// counts from the file's start: a default name per shape made loading quadratic).
    pub(super) fn line(&self, node: Node) -> u32 {
        let at = node.range().start;
        self.line_starts.partition_point(|&s| s <= at) as u32
    }

    /// "file:line: <tag type="...">".
    pub(super) fn at(&self, node: Node) -> String {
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

    pub(super) fn err(&self, node: Node, msg: &str) -> anyhow::Error {
        anyhow!("{}: {msg}", self.at(node))
    }

    /// Something wisp cannot render as written: an error, or with `--approximate` a warning
    /// saying what replaces it.
    pub(super) fn approx(&mut self, node: Node, what: &str, substitute: &str) -> Result<()> {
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
    pub(super) fn attr(&self, node: Node, key: &str) -> Result<Option<String>> {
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

    pub(super) fn need_attr(&self, node: Node, key: &str) -> Result<String> {
        self.attr(node, key)?
            .ok_or_else(|| self.err(node, &format!("needs a {key} attribute")))
    }

    pub(super) fn numbers(&self, node: Node, key: &str) -> Result<Vec<f64>> {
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

    pub(super) fn vec3(&self, node: Node, key: &str) -> Result<DVec3> {
        let v = self.numbers(node, key)?;
        match v.as_slice() {
            [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
            _ => Err(self.err(node, &format!("{key} needs three numbers, got {}", v.len()))),
        }
    }

    /// The element a `ref` names (or the node itself).
    pub(super) fn resolve(&self, node: Node<'a, 'input>) -> Result<Node<'a, 'input>> {
        if node.tag_name().name() != "ref" {
            return Ok(node);
        }
        let id = self.need_attr(node, "id")?;
        self.ids
            .get(&id)
            .copied()
            .ok_or_else(|| self.err(node, &format!("refers to '{id}', which no element defines")))
    }

    pub(super) fn props(&self, owner: Node<'a, 'input>) -> Result<Props<'a, 'input>> {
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
    pub(super) fn finish(&mut self, props: Props<'a, 'input>, children: &[&str]) -> Result<()> {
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

    pub(super) fn take(
        &self,
        props: &mut Props<'a, 'input>,
        name: &str,
    ) -> Option<Node<'a, 'input>> {
        let i = props.items.iter().position(|(n, _)| n == name)?;
        props.used.insert(i);
        Some(props.items[i].1)
    }

    pub(super) fn float(
        &self,
        props: &mut Props<'a, 'input>,
        name: &str,
        default: f64,
    ) -> Result<f64> {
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

    pub(super) fn string(
        &self,
        props: &mut Props<'a, 'input>,
        name: &str,
    ) -> Result<Option<String>> {
        let Some(node) = self.take(props, name) else {
            return Ok(None);
        };
        if node.tag_name().name() != "string" {
            return Err(self.err(node, &format!("'{name}' must be a <string>")));
        }
        Ok(Some(self.need_attr(node, "value")?))
    }

    pub(super) fn boolean(
        &self,
        props: &mut Props<'a, 'input>,
        name: &str,
        default: bool,
    ) -> Result<bool> {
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

    pub(super) fn int(
        &self,
        props: &mut Props<'a, 'input>,
        name: &str,
        default: i64,
    ) -> Result<i64> {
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
    pub(super) fn color(
        &mut self,
        props: &mut Props<'a, 'input>,
        name: &str,
        default: f64,
    ) -> Result<Vec3> {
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

    pub(super) fn transform(&self, node: Node) -> Result<Transform> {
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
}
