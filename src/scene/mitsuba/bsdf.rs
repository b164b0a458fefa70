//! BSDF elements as wisp materials.

use super::{Ctx, Props};
use crate::material::{
    conductor_preset, Conductor, Dielectric, Lambert, Mask, Material, Microfacet, MicrofacetKind,
    Mirror, Param, Phong, Plastic, RoughConductor, RoughDielectric, RoughDiffuse, RoughPlastic,
    ThinDielectric,
};
use crate::scene::perturbation::{NormalPerturbation, PerturbationMap};
use crate::texture::Texture;
use anyhow::Result;
use glam::Vec3;
use roxmltree::Node;

/// A BSDF as read: the lobe, whether `twosided` wraps it, and its textured parameters.
pub(super) struct ParsedBsdf {
    pub material: Material,
    pub twosided: bool,
    pub textures: Vec<(Param, Texture)>,
    pub perturbation: Option<NormalPerturbation>,
}

/// Mitsuba's BSDF of a shape that names none: a one-sided diffuse of reflectance 0.5, or 0
/// on a shape that emits.
pub(super) fn default_bsdf(emitter: bool) -> ParsedBsdf {
    // As Mitsuba 3's `Shape::Shape` (shape.cpp) makes it.
    let kd = Vec3::splat(if emitter { 0.0 } else { 0.5 });
    ParsedBsdf {
        material: Material::Lambert(Lambert { kd }),
        twosided: false,
        textures: Vec::new(),
        perturbation: None,
    }
}

impl<'a, 'input> Ctx<'a, 'input> {
    /// A BSDF element (after `ref`s) as a wisp material.
    pub(super) fn bsdf(&mut self, node: Node<'a, 'input>) -> Result<ParsedBsdf> {
        self.bsdf_nested(node, &[])
    }

    /// A BSDF inside the BSDFs `outer` (each a `twosided`, `mask` or map holding one): a `ref`
    /// to one of them is a cycle, and nesting deeper than [`MAX_NESTING`] is refused, so that
    /// input cannot drive the recursion deep.
    fn bsdf_nested(
        &mut self,
        written: Node<'a, 'input>,
        outer: &[Node<'a, 'input>],
    ) -> Result<ParsedBsdf> {
        let node = self.resolve(written)?;
        if node.tag_name().name() != "bsdf" {
            return Err(self.err(node, "expected a <bsdf>"));
        }
        if let Some(start) = outer.iter().position(|o| *o == node) {
            let chain: Vec<String> = outer[start..]
                .iter()
                .chain([&node])
                .map(|n| {
                    let id = n
                        .attribute("id")
                        .map(|i| format!("'{i}'"))
                        .unwrap_or("a BSDF".into());
                    format!("{id} (line {})", self.line(*n))
                })
                .collect();
            return Err(self.err(
                written,
                &format!("a cycle of references: {}", chain.join(" holds ")),
            ));
        }
        let depth = outer.len();
        if depth > MAX_NESTING {
            return Err(self.err(node, &format!("BSDFs nested more than {MAX_NESTING} deep")));
        }
        let outer: Vec<Node<'a, 'input>> = outer.iter().copied().chain([node]).collect();
        let kind = self.need_attr(node, "type")?;
        let mut p = self.props(node)?;
        let mut textures = Vec::new();
        let inner: Vec<Node> = node
            .children()
            .filter(|c| c.has_tag_name("bsdf") || c.has_tag_name("ref"))
            .filter(|c| {
                !c.has_tag_name("ref") || self.resolve(*c).is_ok_and(|r| r.has_tag_name("bsdf"))
            })
            .collect();
        let material = match kind.as_str() {
            "twosided" => {
                let mut parsed = match inner.as_slice() {
                    [one] => self.bsdf_nested(*one, &outer)?,
                    [front, _] => {
                        self.approx(
                            node,
                            "different BSDFs on the two sides",
                            "the front's on both",
                        )?;
                        self.bsdf_nested(*front, &outer)?
                    }
                    _ => return Err(self.err(node, "twosided needs one or two nested BSDFs")),
                };
                self.finish(p, &["bsdf", "ref"])?;
                parsed.twosided = true;
                if let Some(perturbation) = &mut parsed.perturbation {
                    perturbation.inside_twosided = true;
                }
                return Ok(parsed);
            }
            "mask" => {
                let opacity = self
                    .textured(&mut p, "opacity", 0.5, Param::Opacity, &mut textures)?
                    .x;
                if !(0.0..=1.0).contains(&opacity) {
                    return Err(self.err(node, &format!("opacity {opacity} must lie in [0, 1]")));
                }
                let [one] = inner.as_slice() else {
                    return Err(self.err(node, "mask needs one nested BSDF"));
                };
                let nested = self.bsdf_nested(*one, &outer)?;
                self.finish(p, &["bsdf", "ref"])?;
                textures.extend(nested.textures);
                let material = Material::Mask(Mask {
                    opacity,
                    inner: Box::new(nested.material),
                });
                return Ok(ParsedBsdf {
                    material: self.check_material(node, material)?,
                    twosided: nested.twosided,
                    textures,
                    perturbation: nested.perturbation,
                });
            }
            "normalmap" | "bumpmap" => {
                let [one] = inner.as_slice() else {
                    return Err(self.err(node, &format!("{kind} needs one nested BSDF")));
                };
                let map = self.perturbation_map(&kind, node, &mut p)?;
                let flip_invalid_normals = self.boolean(&mut p, "flip_invalid_normals", true)?;
                let shadowing = self.boolean(&mut p, "use_shadowing_function", true)?;
                let mut parsed = self.bsdf_nested(*one, &outer)?;
                self.finish(p, &["bsdf", "ref"])?;
                if parsed.perturbation.is_some() {
                    return Err(
                        self.err(node, "a normal or bump map inside another is not supported")
                    );
                }
                parsed.perturbation = Some(NormalPerturbation {
                    map,
                    flip_invalid_normals,
                    shadowing,
                    inside_twosided: false,
                });
                return Ok(parsed);
            }
            "diffuse" => Material::Lambert(Lambert {
                kd: self.textured(
                    &mut p,
                    "reflectance",
                    0.5,
                    Param::Reflectance,
                    &mut textures,
                )?,
            }),
            "roughdiffuse" => {
                let reflectance = self.textured(
                    &mut p,
                    "reflectance",
                    0.5,
                    Param::Reflectance,
                    &mut textures,
                )?;
                let alpha = self.float(&mut p, "alpha", 0.2)?;
                self.boolean(&mut p, "use_fast_approx", false)?;
                if !(alpha >= 0.0 && alpha.is_finite()) {
                    return Err(self.err(
                        node,
                        &format!("alpha {alpha} must be finite and not negative"),
                    ));
                }
                Material::RoughDiffuse(RoughDiffuse {
                    reflectance,
                    alpha: alpha as f32,
                })
            }
            "dielectric" | "thindielectric" => {
                let int = self.ior(&mut p, "int_ior", 1.5046)?;
                let ext = self.ior(&mut p, "ext_ior", 1.000277)?;
                let eta = (int / ext) as f32;
                if kind == "thindielectric" {
                    let specular_reflectance = self.color(&mut p, "specular_reflectance", 1.0)?;
                    let specular_transmittance =
                        self.color(&mut p, "specular_transmittance", 1.0)?;
                    Material::ThinDielectric(ThinDielectric {
                        eta,
                        specular_reflectance,
                        specular_transmittance,
                    })
                } else {
                    for key in ["specular_reflectance", "specular_transmittance"] {
                        if self.color(&mut p, key, 1.0)? != Vec3::ONE {
                            self.approx(node, &format!("a {key} other than 1"), "1")?;
                        }
                    }
                    Material::Dielectric(Dielectric { ior: eta })
                }
            }
            "roughdielectric" => {
                let int = self.ior(&mut p, "int_ior", 1.5046)?;
                let ext = self.ior(&mut p, "ext_ior", 1.000277)?;
                let specular_reflectance = self.color(&mut p, "specular_reflectance", 1.0)?;
                let specular_transmittance = self.color(&mut p, "specular_transmittance", 1.0)?;
                let distribution = self.microfacet(&mut p, node, true)?;
                if int == ext {
                    // Refraction straight through is a Dirac the microfacet lobe cannot
                    // express (its Jacobian is infinite there).
                    return Err(self.err(
                        node,
                        &format!(
                            "int_ior = ext_ior = {int}: an index-matched interface (a null BSDF)"
                        ),
                    ));
                }
                Material::RoughDielectric(RoughDielectric {
                    distribution,
                    tangent: Vec3::ZERO,
                    eta: (int / ext) as f32,
                    specular_reflectance,
                    specular_transmittance,
                })
            }
            "conductor" | "roughconductor" => {
                let (eta, k) = self.conductor_ior(&mut p, node)?;
                let specular_reflectance = self.textured(
                    &mut p,
                    "specular_reflectance",
                    1.0,
                    Param::SpecularReflectance,
                    &mut textures,
                )?;
                if kind == "conductor" && (eta, k) == (Vec3::ZERO, Vec3::ONE) {
                    // Mitsuba's `none`: a Fresnel reflectance of exactly 1, a mirror.
                    Material::Mirror(Mirror {
                        ks: specular_reflectance,
                    })
                } else if kind == "conductor" {
                    Material::Conductor(Conductor {
                        eta,
                        k,
                        specular_reflectance,
                    })
                } else {
                    let distribution = self.microfacet(&mut p, node, true)?;
                    Material::RoughConductor(RoughConductor {
                        distribution,
                        tangent: Vec3::ZERO,
                        eta,
                        k,
                        specular_reflectance,
                    })
                }
            }
            "plastic" | "roughplastic" => {
                let int = self.ior(&mut p, "int_ior", 1.49)?;
                let ext = self.ior(&mut p, "ext_ior", 1.000277)?;
                let eta = (int / ext) as f32;
                let diffuse = self.textured(
                    &mut p,
                    "diffuse_reflectance",
                    0.5,
                    Param::DiffuseReflectance,
                    &mut textures,
                )?;
                let specular = self.textured(
                    &mut p,
                    "specular_reflectance",
                    1.0,
                    Param::SpecularReflectance,
                    &mut textures,
                )?;
                let nonlinear = self.boolean(&mut p, "nonlinear", false)?;
                if kind == "plastic" {
                    Material::Plastic(Plastic::new(eta, diffuse, specular, nonlinear))
                } else {
                    let m = self.microfacet(&mut p, node, false)?;
                    Material::RoughPlastic(RoughPlastic::new(
                        m.kind, m.alpha_u, eta, diffuse, specular, nonlinear,
                    ))
                }
            }
            "blendbsdf" if wisp_phong(node).is_some() => {
                // wisp's own export of a modified Phong material: the comment before the
                // element holds the exact numbers, the blend is Mitsuba's approximation of it.
                self.take(&mut p, "weight");
                let (kd, ks, exponent) = wisp_phong(node).expect("checked");
                self.finish(p, &["bsdf"])?;
                let material =
                    self.check_material(node, Material::Phong(Phong { kd, ks, exponent }))?;
                return Ok(ParsedBsdf {
                    material,
                    twosided: true,
                    textures,
                    perturbation: None,
                });
            }
            other => {
                self.approx(
                    node,
                    &format!("BSDF '{other}' is not supported"),
                    "a diffuse 0.5",
                )?;
                return Ok(default_bsdf(false));
            }
        };
        self.finish(p, &[])?;
        Ok(ParsedBsdf {
            material: self.check_material(node, material)?,
            twosided: false,
            textures,
            perturbation: None,
        })
    }

    /// The texture of a `normalmap` (its `normalmap` property) or a `bumpmap` (its one
    /// texture, whatever its name, and `scale`).
    fn perturbation_map(
        &mut self,
        kind: &str,
        node: Node<'a, 'input>,
        p: &mut Props<'a, 'input>,
    ) -> Result<PerturbationMap> {
        let texture_names: Vec<String> = p
            .items
            .iter()
            .filter(|(_, n)| n.has_tag_name("texture"))
            .map(|(name, _)| name.clone())
            .collect();
        if kind == "normalmap" {
            let Some(t) = self.take(p, "normalmap") else {
                return Err(self.err(node, "normalmap needs <texture name=\"normalmap\">"));
            };
            return Ok(PerturbationMap::Normal(self.texture(t)?));
        }
        let [name] = texture_names.as_slice() else {
            return Err(self.err(
                node,
                "bumpmap needs exactly one <texture> (the height field)",
            ));
        };
        let t = self.take(p, name).expect("listed");
        let height = self.texture(t)?;
        if height.eval_1_grad(glam::Vec2::ZERO).is_none() {
            return Err(self.err(t, "a bump map's height field must be a bitmap or a constant (a checkerboard has no gradient)"));
        }
        let scale = self.float(p, "scale", 1.0)? as f32;
        if !scale.is_finite() {
            return Err(self.err(node, &format!("scale {scale} must be finite")));
        }
        Ok(PerturbationMap::Bump { height, scale })
    }

    /// A conductor's complex index: a named `material` (Mitsuba's RGB values) or `eta` and
    /// `k`; Mitsuba's default is `none`, a perfect mirror.
    fn conductor_ior(&mut self, p: &mut Props<'a, 'input>, node: Node) -> Result<(Vec3, Vec3)> {
        let preset = self.string(p, "material")?;
        // Mitsuba 0.6's exterior index (Mitsuba 3 has none: its eta and k are relative).
        let ext = self.ior(p, "ext_eta", 1.0)? as f32;
        let (eta, k) = self.conductor_ior_absolute(p, node, preset)?;
        Ok((eta / ext, k / ext))
    }

    fn conductor_ior_absolute(
        &mut self,
        p: &mut Props<'a, 'input>,
        node: Node,
        preset: Option<String>,
    ) -> Result<(Vec3, Vec3)> {
        let has = |p: &Props, n: &str| p.items.iter().any(|i| i.0 == n);
        if has(p, "eta") || has(p, "k") {
            if preset.is_some() {
                return Err(self.err(node, "a conductor has a material or eta and k, not both"));
            }
            let eta = self.color(p, "eta", 0.0)?;
            let k = self.color(p, "k", 1.0)?;
            if !(eta.min_element() >= 0.0
                && k.min_element() >= 0.0
                && eta.is_finite()
                && k.is_finite())
            {
                return Err(self.err(
                    node,
                    &format!("eta {eta} and k {k} must be finite and not negative"),
                ));
            }
            return Ok((eta, k));
        }
        let name = preset.unwrap_or_else(|| "none".into());
        conductor_preset(&name)
            .ok_or_else(|| self.err(node, &format!("unknown conductor material '{name}'")))
    }

    /// A microfacet distribution: `distribution` (`beckmann`, Mitsuba's default, or `ggx`) and
    /// `alpha`, or `alpha_u` and `alpha_v` where `anisotropic` lobes are allowed.
    fn microfacet(
        &mut self,
        p: &mut Props<'a, 'input>,
        node: Node,
        anisotropic: bool,
    ) -> Result<Microfacet> {
        let kind = match self.string(p, "distribution")?.as_deref() {
            None | Some("beckmann") => MicrofacetKind::Beckmann,
            Some("ggx") => MicrofacetKind::Ggx,
            Some(other) => {
                return Err(self.err(node, &format!("distribution '{other}' (beckmann or ggx)")))
            }
        };
        if !self.boolean(p, "sample_visible", true)? {
            self.notes.push(format!(
                "{}: sample_visible false ignored: wisp samples visible normals (the same image, less noise)",
                self.at(node)
            ));
        }
        let has = |p: &Props, n: &str| p.items.iter().any(|i| i.0 == n);
        let (au, av) = if has(p, "alpha_u") || has(p, "alpha_v") {
            let u = self.float(p, "alpha_u", 0.1)?;
            let v = self.float(p, "alpha_v", 0.1)?;
            (u, v)
        } else {
            let a = self.float(p, "alpha", 0.1)?;
            (a, a)
        };
        for a in [au, av] {
            if !(a > 0.0 && a.is_finite()) {
                return Err(self.err(node, &format!("roughness {a} must be positive")));
            }
        }
        if au != av && !anisotropic {
            let a = 0.5 * (au + av);
            self.approx(
                node,
                "alpha_u and alpha_v on an isotropic lobe",
                &format!("the isotropic alpha {a}"),
            )?;
            return Ok(Microfacet::isotropic(kind, a as f32));
        }
        Ok(Microfacet::new(kind, au as f32, av as f32))
    }

    pub(super) fn check_material(&self, node: Node, m: Material) -> Result<Material> {
        let in_unit = |c: Vec3, what: &str| -> Result<()> {
            if !(c.min_element() >= 0.0 && c.max_element() <= 1.0) {
                return Err(self.err(node, &format!("{what} {c} must lie in [0, 1] per channel (an albedo above 1 creates energy)")));
            }
            Ok(())
        };
        let positive_eta = |eta: f32| -> Result<()> {
            if !(eta > 0.0 && eta.is_finite()) {
                return Err(self.err(node, &format!("relative index {eta} must be positive")));
            }
            Ok(())
        };
        match &m {
            Material::Lambert(l) => in_unit(l.kd, "reflectance")?,
            Material::RoughDiffuse(l) => in_unit(l.reflectance, "reflectance")?,
            Material::Mirror(r) => in_unit(r.ks, "specular_reflectance")?,
            Material::Conductor(c) => in_unit(c.specular_reflectance, "specular_reflectance")?,
            Material::RoughConductor(c) => in_unit(c.specular_reflectance, "specular_reflectance")?,
            Material::Plastic(c) => {
                in_unit(c.diffuse_reflectance, "diffuse_reflectance")?;
                in_unit(c.specular_reflectance, "specular_reflectance")?;
                positive_eta(c.eta)?;
            }
            Material::RoughPlastic(c) => {
                in_unit(c.diffuse_reflectance, "diffuse_reflectance")?;
                in_unit(c.specular_reflectance, "specular_reflectance")?;
                positive_eta(c.eta)?;
            }
            Material::ThinDielectric(d) => {
                in_unit(d.specular_reflectance, "specular_reflectance")?;
                in_unit(d.specular_transmittance, "specular_transmittance")?;
                positive_eta(d.eta)?;
            }
            Material::Phong(ph) => {
                in_unit(ph.kd, "Kd")?;
                in_unit(ph.ks, "Ks")?;
                in_unit(ph.kd + ph.ks, "Kd + Ks")?;
                if !(ph.exponent >= 0.0 && ph.exponent <= crate::scene::checks::MAX_PHONG_EXPONENT)
                {
                    return Err(self.err(
                        node,
                        &format!("Phong exponent {} outside [0, 1e6]", ph.exponent),
                    ));
                }
            }
            Material::Dielectric(d) => positive_eta(d.ior)?,
            Material::RoughDielectric(d) => {
                in_unit(d.specular_reflectance, "specular_reflectance")?;
                in_unit(d.specular_transmittance, "specular_transmittance")?;
                positive_eta(d.eta)?;
            }
            // A perturbation is the scene material's, not a lobe's: the loader makes none.
            Material::Mask(_)
            | Material::Absorber(_)
            | Material::Null(_)
            | Material::Perturbed(_) => {}
        }
        Ok(m)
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

/// The deepest nesting of BSDFs read (a `twosided` around a `mask` around a `twosided` is 2):
/// deeper is a mistake, and a bound keeps the reader's recursion small.
const MAX_NESTING: usize = 16;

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
