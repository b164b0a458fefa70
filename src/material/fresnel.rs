//! Fresnel reflectance as Mitsuba 3 computes it (`include/mitsuba/render/fresnel.h`): the
//! dielectric `fresnel()` with its sign convention, the conductor formula for a complex index
//! `eta + i k`, the diffuse Fresnel reflectance fits, and the RGB `(eta, k)` of Mitsuba's named
//! conductor presets (`src/bsdfs/conductor.cpp`'s `material` parameter).

use glam::Vec3;

/// Result of [`fresnel_dielectric`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DielectricFresnel {
    /// Unpolarised reflectance (1 on total internal reflection).
    pub r: f32,
    /// Cosine of the transmitted direction, with the sign opposite to `cos_theta_i`.
    pub cos_theta_t: f32,
    /// Relative index in the direction of travel.
    pub eta_it: f32,
    /// Its reciprocal: the scale of the tangential components of the refracted direction.
    pub eta_ti: f32,
}

impl DielectricFresnel {
    /// Refracts `wi` (pointing away from the surface) about the microfacet normal `m`, with the
    /// `cos_theta_t` and `eta_ti` of this result (Mitsuba's `refract(wi, m, cos_t, eta_ti)`).
    pub fn refract(&self, wi: Vec3, m: Vec3) -> Vec3 {
        m * (wi.dot(m) * self.eta_ti + self.cos_theta_t) - wi * self.eta_ti
    }
}

/// Unpolarised Fresnel reflectance at a dielectric interface with relative index `eta`
/// (inside over outside; the normal points outside). `cos_theta_i < 0` means the incident
/// direction is inside, so the relative index becomes `1 / eta`. Index-matched interfaces
/// reflect nothing and grazing incidence reflects everything, as in Mitsuba.
pub fn fresnel_dielectric(cos_theta_i: f32, eta: f32) -> DielectricFresnel {
    let outside = cos_theta_i >= 0.0;
    let rcp_eta = 1.0 / eta;
    let (eta_it, eta_ti) = if outside {
        (eta, rcp_eta)
    } else {
        (rcp_eta, eta)
    };
    // Snell's law for the squared cosine of the transmitted direction.
    let cos_theta_t_sqr = 1.0 - (1.0 - cos_theta_i * cos_theta_i) * (eta_ti * eta_ti);
    let cos_i = cos_theta_i.abs();
    let cos_t = cos_theta_t_sqr.max(0.0).sqrt();
    let index_matched = eta == 1.0;
    let r = if index_matched {
        0.0
    } else if cos_i == 0.0 {
        1.0
    } else {
        let a_s = (cos_i - eta_it * cos_t) / (cos_i + eta_it * cos_t);
        let a_p = (cos_t - eta_it * cos_i) / (cos_t + eta_it * cos_i);
        0.5 * (a_s * a_s + a_p * a_p)
    };
    // Total internal reflection: cos_t = 0 makes both amplitudes 1.
    DielectricFresnel {
        r,
        cos_theta_t: if cos_theta_i >= 0.0 { -cos_t } else { cos_t },
        eta_it,
        eta_ti,
    }
}

/// Unpolarised Fresnel reflectance of a conductor with complex relative index `eta + i k`, per
/// channel, for light arriving from outside (`cos_i >= 0`). Mitsuba's `fresnel_conductor`,
/// after K. D. Moeller, "Optics" (1988).
pub fn fresnel_conductor(cos_i: f32, eta: Vec3, k: Vec3) -> Vec3 {
    let one = |e: f32, k: f32| -> f32 {
        let cos_i_2 = cos_i * cos_i;
        let sin_i_2 = 1.0 - cos_i_2;
        let sin_i_4 = sin_i_2 * sin_i_2;
        let temp_1 = e * e - k * k - sin_i_2;
        let a_2_pb_2 = (temp_1 * temp_1 + 4.0 * k * k * e * e).max(0.0).sqrt();
        let a = (0.5 * (a_2_pb_2 + temp_1)).max(0.0).sqrt();
        let term_1 = a_2_pb_2 + cos_i_2;
        let term_2 = 2.0 * cos_i * a;
        let r_s = (term_1 - term_2) / (term_1 + term_2);
        let term_3 = a_2_pb_2 * cos_i_2 + sin_i_4;
        let term_4 = term_2 * sin_i_2;
        let r_p = r_s * (term_3 - term_4) / (term_3 + term_4);
        0.5 * (r_s + r_p)
    };
    Vec3::new(one(eta.x, k.x), one(eta.y, k.y), one(eta.z, k.z))
}

/// Mitsuba's fitted diffuse Fresnel reflectance `Fdr(eta)`: the cosine-weighted hemispherical
/// average of the dielectric reflectance (Egan and Hilgeman 1973 for `eta < 1`, d'Eon and
/// Irving 2011 otherwise).
pub fn fresnel_diffuse_reflectance(eta: f32) -> f32 {
    if eta < 1.0 {
        -1.4399 * (eta * eta) + 0.7099 * eta + 0.6681 + 0.0636 / eta
    } else {
        let inv = 1.0 / eta;
        let inv2 = inv * inv;
        let inv3 = inv2 * inv;
        let inv4 = inv3 * inv;
        let inv5 = inv4 * inv;
        0.919317 - 3.4793 * inv + 6.75335 * inv2 - 7.80989 * inv3 + 4.98554 * inv4 - 1.36881 * inv5
    }
}

/// The RGB `(eta, k)` that Mitsuba 3.9.1's RGB variants (`scalar_rgb`) use for a named conductor
/// `material`, or `None` for a name it does not ship. `"none"` is `eta = 0, k = 1`, a perfect
/// mirror (Fresnel reflectance 1 at every angle).
///
/// Every name with a `data/ior/<name>.eta.spd` file in Mitsuba 3.9.1 is accepted (71, the
/// `_palik` variants included). The numbers were generated from Mitsuba 3.9.1 itself (the
/// PyPI wheel: `mi.set_variant('scalar_rgb')`, then `mi.traverse(mi.load_dict({'type':
/// 'conductor', 'material': name}))['eta.value']` and `['k.value']`, printed as the shortest
/// decimal that round-trips the f32), which converts the spectral files to sRGB with
/// out-of-gamut parts clamped to 0 (hence the exact zeros of some `k`). Mitsuba's
/// documentation also lists `V`, `Ni` and `Na`, but 3.9.1 fails to load them (it ships only
/// `V_palik`, `Ni_palik`, `Na_palik`), so they give `None` here too.
pub fn conductor_preset(name: &str) -> Option<(Vec3, Vec3)> {
    let (eta, k): ([f32; 3], [f32; 3]) = match name {
        "none" => ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
        "Ag" => (
            [0.1552762, 0.116727956, 0.13838764],
            [4.8283544, 3.1222224, 2.1469011],
        ),
        "Al" => (
            [1.6575009, 0.8804047, 0.52124447],
            [9.223811, 6.269502, 4.837004],
        ),
        "AlAs" => (
            [3.605296, 3.2329378, 2.2163186],
            [0.0006794373, 0.0, 0.007512709],
        ),
        "AlAs_palik" => (
            [3.605296, 3.2329378, 2.2163186],
            [0.0006794373, 0.0, 0.007512709],
        ),
        "AlSb" => ([0.0, 4.1393747, 4.6692543], [0.0, 0.09400908, 1.30057]),
        "AlSb_palik" => ([0.0, 4.1393747, 4.6692543], [0.0, 0.09400908, 1.30057]),
        "Au" => (
            [0.14303598, 0.37530708, 1.4420453],
            [3.982997, 2.3855565, 1.6033592],
        ),
        "Be" => (
            [4.1850123, 3.1850293, 2.7840612],
            [3.835466, 3.0101223, 2.868994],
        ),
        "Be_palik" => (
            [4.1850123, 3.1850293, 2.7840612],
            [3.835466, 3.0101223, 2.868994],
        ),
        "Cr" => (
            [4.3696675, 2.9165053, 1.6549046],
            [5.206547, 4.231306, 3.7546988],
        ),
        "CsI" => ([2.1448996, 1.7023189, 1.6624272], [0.0, 0.0, 0.0]),
        "CsI_palik" => ([2.1448996, 1.7023189, 1.6624272], [0.0, 0.0, 0.0]),
        "Cu" => (
            [0.20100547, 0.9237495, 1.1022154],
            [3.9132621, 2.4530451, 2.1420898],
        ),
        "Cu2O" => (
            [3.5517726, 2.9498696, 2.7518754],
            [0.11420702, 0.19389686, 0.6061339],
        ),
        "Cu2O_palik" => (
            [3.5517726, 2.9498696, 2.7518754],
            [0.11420702, 0.19389686, 0.6061339],
        ),
        "CuO" => (
            [3.247541, 2.4478052, 2.2102196],
            [0.52108955, 0.57003075, 0.72217894],
        ),
        "CuO_palik" => (
            [3.247541, 2.4478052, 2.2102196],
            [0.52108955, 0.57003075, 0.72217894],
        ),
        "Cu_palik" => (
            [0.21322851, 0.9197154, 1.1024108],
            [3.9218733, 2.4573317, 2.136584],
        ),
        "Hg" => (
            [2.3989387, 1.440028, 0.9095704],
            [6.327587, 4.371925, 3.4217637],
        ),
        "HgTe" => (
            [4.77904, 3.2311962, 2.6599011],
            [1.6316127, 1.5808104, 1.7292874],
        ),
        "HgTe_palik" => (
            [4.77904, 3.2311962, 2.6599011],
            [1.6316127, 1.5808104, 1.7292874],
        ),
        "Hg_palik" => (
            [2.3989387, 1.440028, 0.9095704],
            [6.327587, 4.371925, 3.4217637],
        ),
        "Ir" => (
            [3.0863, 2.0821905, 1.6179146],
            [5.592153, 4.067088, 3.267312],
        ),
        "Ir_palik" => (
            [3.0863, 2.0821905, 1.6179146],
            [5.592153, 4.067088, 3.267312],
        ),
        "K" => (
            [0.06404319, 0.046409767, 0.038184915],
            [2.1041996, 1.34894, 0.9131259],
        ),
        "K_palik" => (
            [0.06404319, 0.046409767, 0.038184915],
            [2.1041996, 1.34894, 0.9131259],
        ),
        "Li" => (
            [0.26579094, 0.19561832, 0.22094862],
            [3.540155, 2.3111234, 1.6686072],
        ),
        "Li_palik" => (
            [0.26579094, 0.19561832, 0.22094862],
            [3.540155, 2.3111234, 1.6686072],
        ),
        "MgO" => (
            [2.0895839, 1.6507235, 1.594879],
            [4.3326952e-12, 0.0, 2.4986457e-11],
        ),
        "MgO_palik" => (
            [2.0895839, 1.6507235, 1.594879],
            [4.3326952e-12, 0.0, 2.4986457e-11],
        ),
        "Mo" => (
            [4.483974, 3.5251307, 2.7763104],
            [4.1114373, 3.420827, 3.1506073],
        ),
        "Mo_palik" => (
            [4.483974, 3.5251307, 2.7763104],
            [4.1114373, 3.420827, 3.1506073],
        ),
        "Na_palik" => (
            [0.060269356, 0.056140948, 0.061988432],
            [3.1792734, 2.1124904, 1.5790411],
        ),
        "Nb" => (
            [3.420074, 2.7900932, 2.3956294],
            [3.4413946, 2.7376661, 2.5797458],
        ),
        "Nb_palik" => (
            [3.420074, 2.7900932, 2.3956294],
            [3.4413946, 2.7376661, 2.5797458],
        ),
        "Ni_palik" => (
            [2.3673046, 1.6633731, 1.4670781],
            [4.4988117, 3.050153, 2.3454392],
        ),
        "Rh" => (
            [2.5857935, 1.8602164, 1.5542634],
            [6.7822604, 4.702987, 3.976073],
        ),
        "Rh_palik" => (
            [2.5857935, 1.8602164, 1.5542634],
            [6.7822604, 4.702987, 3.976073],
        ),
        "Se" => (
            [4.0583115, 2.842935, 2.8208535],
            [0.75404954, 0.6384435, 0.52180755],
        ),
        "Se-e" => (
            [5.722849, 4.165736, 4.0813384],
            [0.8711363, 1.1051575, 1.5653203],
        ),
        "Se-e_palik" => (
            [5.722849, 4.165736, 4.0813384],
            [0.8711363, 1.1051575, 1.5653203],
        ),
        "Se_palik" => (
            [4.0583115, 2.842935, 2.8208535],
            [0.75404954, 0.6384435, 0.52180755],
        ),
        "SiC" => (
            [3.1723416, 2.5259717, 2.4793706],
            [7.5376636e-07, 0.0, 1.0192531e-05],
        ),
        "SiC_palik" => (
            [3.1723416, 2.5259717, 2.4793706],
            [7.5376636e-07, 0.0, 1.0192531e-05],
        ),
        "SnTe" => ([4.5242496, 1.981645, 1.2815913], [0.0, 0.0, 0.0]),
        "SnTe_palik" => ([4.5242496, 1.981645, 1.2815913], [0.0, 0.0, 0.0]),
        "Ta" => (
            [2.062721, 2.3929389, 2.6279287],
            [2.4083598, 1.7414864, 1.9470278],
        ),
        "Ta_palik" => (
            [2.062721, 2.3929389, 2.6279287],
            [2.4083598, 1.7414864, 1.9470278],
        ),
        "Te" => (
            [7.3902335, 4.482105, 2.637106],
            [3.2560222, 3.5270588, 3.2920542],
        ),
        "Te-e" => (
            [7.508907, 4.2964287, 2.3699877],
            [5.5839286, 4.947205, 3.9975922],
        ),
        "Te-e_palik" => (
            [7.508907, 4.2964287, 2.3699877],
            [5.5839286, 4.947205, 3.9975922],
        ),
        "Te_palik" => (
            [7.3902335, 4.482105, 2.637106],
            [3.2560222, 3.5270588, 3.2920542],
        ),
        "ThF4" => ([1.8307136, 1.4422286, 1.3876476], [0.0, 0.0, 0.0]),
        "ThF4_palik" => ([1.8307136, 1.4422286, 1.3876476], [0.0, 0.0, 0.0]),
        "TiC" => (
            [3.7005284, 2.8374221, 2.582287],
            [3.265635, 2.3515892, 2.1727905],
        ),
        "TiC_palik" => (
            [3.7005284, 2.8374221, 2.582287],
            [3.265635, 2.3515892, 2.1727905],
        ),
        "TiN" => (
            [1.6484497, 1.150516, 1.3798234],
            [3.368328, 1.9434981, 1.1020677],
        ),
        "TiN_palik" => (
            [1.6484497, 1.150516, 1.3798234],
            [3.368328, 1.9434981, 1.1020677],
        ),
        "TiO2" => (
            [3.45661, 2.8017359, 2.905175],
            [0.00010526484, 0.0, 0.0006528865],
        ),
        "TiO2-e" => (
            [3.1065645, 2.5131683, 2.5824444],
            [2.9751605e-05, 0.0, 0.00018269809],
        ),
        "TiO2-e_palik" => (
            [3.1065645, 2.5131683, 2.5824444],
            [2.9751605e-05, 0.0, 0.00018269809],
        ),
        "TiO2_palik" => (
            [3.45661, 2.8017359, 2.905175],
            [0.00010526484, 0.0, 0.0006528865],
        ),
        "VC" => (
            [3.657566, 2.752736, 2.532672],
            [3.0683007, 2.1986873, 1.9631927],
        ),
        "VC_palik" => (
            [3.657566, 2.752736, 2.532672],
            [3.0683007, 2.1986873, 1.9631927],
        ),
        "VN" => (
            [2.8656023, 2.119189, 1.9400911],
            [3.0322425, 2.0561156, 1.6163063],
        ),
        "VN_palik" => (
            [2.8656023, 2.119189, 1.9400911],
            [3.0322425, 2.0561156, 1.6163063],
        ),
        "V_palik" => (
            [4.277582, 3.5129488, 2.7610714],
            [3.4913008, 2.8894548, 3.111522],
        ),
        "W" => (
            [4.3708167, 3.3002465, 2.9984074],
            [3.5006406, 2.604874, 2.2732332],
        ),
        "a-C" => (
            [2.9440458, 2.2271364, 1.9681617],
            [0.8874649, 0.7992985, 0.81529],
        ),
        "d-C" => ([2.7087197, 2.3188257, 2.2288976], [0.0, 0.0, 0.0]),
        "d-C_palik" => ([2.7087197, 2.3188257, 2.2288976], [0.0, 0.0, 0.0]),
        _ => return None,
    };
    Some((Vec3::from(eta), Vec3::from(k)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conductor_at_normal_incidence_is_the_textbook_value() {
        for name in ["Au", "Cu", "Al", "Ag", "Cr", "CsI", "TiN"] {
            let (eta, k) = conductor_preset(name).unwrap();
            let f = fresnel_conductor(1.0, eta, k);
            let expect = ((eta - 1.0) * (eta - 1.0) + k * k) / ((eta + 1.0) * (eta + 1.0) + k * k);
            assert!(
                (f - expect).abs().max_element() < 1e-6,
                "{name}: {f} vs {expect}"
            );
        }
    }

    #[test]
    fn conductor_with_zero_k_matches_the_dielectric_formula() {
        let eta = Vec3::new(1.5, 2.0, 3.0);
        for cos_i in [1.0f32, 0.8, 0.5, 0.2, 0.05] {
            let f = fresnel_conductor(cos_i, eta, Vec3::ZERO);
            for c in 0..3 {
                let d = fresnel_dielectric(cos_i, eta[c]).r;
                assert!(
                    (f[c] - d).abs() < 1e-5,
                    "cos {cos_i} eta {}: {} vs {d}",
                    eta[c],
                    f[c]
                );
            }
        }
    }

    #[test]
    #[allow(clippy::excessive_precision)] // Mitsuba's values as printed.
    fn conductor_and_diffuse_fits_match_mitsuba() {
        // Mitsuba 3.9.1 scalar_rgb: `mi.fresnel_conductor(cos, mi.ScalarComplex2f(eta, k))` per
        // channel with the Au preset, and `mi.fresnel_diffuse_reflectance(eta)`.
        let (eta, k) = conductor_preset("Au").unwrap();
        for (cos_i, r) in [
            (1.0f32, [0.966_679_3, 0.802_010_24, 0.324_121_45]),
            (0.7, [0.965_219_1, 0.800_897_8, 0.336_637_2]),
            (0.3, [0.959_024_67, 0.829_747_86, 0.462_677_54]),
            (0.05, [0.985_211_8, 0.957_128_2, 0.840_000_9]),
        ] {
            let f = fresnel_conductor(cos_i, eta, k);
            assert!(
                (f - Vec3::from(r)).abs().max_element() < 2e-6,
                "{cos_i}: {f} vs {r:?}"
            );
        }
        for (e, r) in [
            (0.5f32, 0.790_274_98),
            (0.8, 0.393_983_96),
            (1.33, 0.065_907_75),
            (1.5, 0.091_774_28),
            (2.0, 0.160_589_16),
        ] {
            let f = fresnel_diffuse_reflectance(e);
            assert!((f - r).abs() < 2e-6, "{e}: {f} vs {r}");
        }
    }

    #[test]
    fn none_preset_is_a_perfect_mirror() {
        let (eta, k) = conductor_preset("none").unwrap();
        for cos_i in [1.0f32, 0.7, 0.3, 0.01] {
            let f = fresnel_conductor(cos_i, eta, k);
            assert!((f - Vec3::ONE).abs().max_element() < 1e-6, "{cos_i}: {f}");
        }
    }

    #[test]
    fn gold_preset_is_mitsubas() {
        let (eta, k) = conductor_preset("Au").unwrap();
        // Mitsuba 3.9.1 scalar_rgb, traverse() of a conductor with material = 'Au'.
        assert_eq!(eta, Vec3::new(0.143_035_98, 0.375_307_08, 1.442_045_3));
        assert_eq!(k, Vec3::new(3.982_997, 2.385_556_5, 1.603_359_2));
        assert!(conductor_preset("V").is_none());
        assert!(conductor_preset("Unobtainium").is_none());
    }

    #[test]
    fn dielectric_fresnel_sign_conventions() {
        let outside = fresnel_dielectric(1.0, 1.5);
        assert!((outside.r - 0.04).abs() < 1e-6);
        assert_eq!(outside.cos_theta_t, -1.0);
        let inside = fresnel_dielectric(-1.0, 1.5);
        assert!((inside.r - 0.04).abs() < 1e-6);
        assert_eq!(inside.eta_it, 1.0 / 1.5);
        // Beyond the critical angle from inside: total internal reflection.
        let tir = fresnel_dielectric(-(60f32.to_radians().cos()), 1.5);
        assert_eq!(tir.r, 1.0);
        assert_eq!(fresnel_dielectric(0.3, 1.0).r, 0.0);
    }

    #[test]
    fn diffuse_reflectance_fit_matches_the_integral() {
        // 2 ∫ F(mu) mu dmu by Gauss–Legendre against the fit (0.1 % for 1 < eta < 2 by the
        // fit's own stated accuracy; 0.5 % leaves room for the quadrature).
        let (x, w) = super::super::microfacet::gauss_legendre(64);
        for eta in [1.2f32, 1.5, 1.9] {
            let mut s = 0.0f64;
            for (x, w) in x.iter().zip(&w) {
                let mu = 0.5 * x + 0.5;
                s += 0.5 * w * 2.0 * mu * fresnel_dielectric(mu as f32, eta).r as f64;
            }
            let fit = fresnel_diffuse_reflectance(eta) as f64;
            assert!((s - fit).abs() < 5e-3 * fit, "eta {eta}: {s} vs {fit}");
        }
    }
}
