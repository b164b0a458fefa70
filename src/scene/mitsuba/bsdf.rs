//! BSDF elements as wisp materials.

use super::{Ctx, Props};
use crate::material::{Dielectric, Lambert, Material, Mirror, Phong};
use anyhow::Result;
use glam::Vec3;
use roxmltree::Node;

impl<'a, 'input> Ctx<'a, 'input> {
    /// A BSDF element (after `ref`s) as a wisp material.
    pub(super) fn bsdf(&mut self, node: Node<'a, 'input>) -> Result<Material> {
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

    pub(super) fn check_material(&self, node: Node, m: Material) -> Result<Material> {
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
                if !(ph.exponent >= 0.0 && ph.exponent <= crate::scene::loader::MAX_PHONG_EXPONENT)
                {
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
            Material::Absorber(_) | Material::Null(_) => {}
        }
        Ok(m)
    }

    pub(super) fn roughness(&mut self, p: &mut Props<'a, 'input>) -> Result<f64> {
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
    pub(super) fn ior(&self, p: &mut Props<'a, 'input>, name: &str, default: f64) -> Result<f64> {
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
}

/// Mitsuba's named indices of refraction (its documentation's table).
pub(super) const IOR_PRESETS: &[(&str, f64)] = &[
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
pub(super) fn phong_exponent(alpha: f64) -> f32 {
    ((0.5 / (alpha * alpha) - 0.5).max(0.0) as f32).min(crate::scene::loader::MAX_PHONG_EXPONENT)
}

/// The exact modified Phong parameters wisp's exporter writes in a comment before the
/// `blendbsdf` that approximates them for Mitsuba: `wisp:phong kd=r,g,b ks=r,g,b exponent=n`.
pub(super) fn wisp_phong(node: Node) -> Option<(Vec3, Vec3, f32)> {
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
