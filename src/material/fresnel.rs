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
        0.919317 - 3.4793 * inv + 6.75335 * inv2 - 7.80989 * inv3 + 4.98554 * inv4
            - 1.36881 * inv5
    }
}

/// The RGB `(eta, k)` that Mitsuba 3.9.1's RGB variants (`scalar_rgb`) use for a named conductor
/// `material`, or `None` for a name it does not ship. `"none"` is `eta = 0, k = 1`, a perfect
/// mirror (Fresnel reflectance 1 at every angle).
///
/// The numbers were read from Mitsuba 3.9.1 itself (`mi.set_variant('scalar_rgb')`,
/// `mi.traverse(mi.load_dict({'type': 'conductor', 'material': name}))`), which converts the
/// spectral `data/ior/<name>.eta.spd` / `.k.spd` files to sRGB with out-of-gamut parts clamped
/// to 0 (hence the exact zeros of some `k`). Mitsuba's documentation lists `V`, but 3.9.1 ships
/// only `V_palik` (loading `V` fails there), so only `V_palik` is accepted here.
pub fn conductor_preset(name: &str) -> Option<(Vec3, Vec3)> {
    let (eta, k): ([f32; 3], [f32; 3]) = match name {
        "none" => ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
        "a-C" => ([2.944_045_8, 2.227_136_4, 1.968_161_7], [0.887_464_9, 0.799_298_5, 0.815_29]),
        "Ag" => ([0.155_276_19, 0.116_727_956, 0.138_387_64], [4.828_354_4, 3.122_222_4, 2.146_901_1]),
        "Al" => ([1.657_500_9, 0.880_404_7, 0.521_244_47], [9.223_811, 6.269_502_2, 4.837_004]),
        "AlAs" => ([3.605_296, 3.232_937_8, 2.216_318_6], [0.000_679_437_3, 0.0, 0.007_512_709]),
        "AlSb" => ([0.0, 4.139_375, 4.669_254_3], [0.0, 0.094_009_08, 1.300_57]),
        "Au" => ([0.143_035_98, 0.375_307_08, 1.442_045_3], [3.982_997, 2.385_556_5, 1.603_359_2]),
        "Be" => ([4.185_012_3, 3.185_029_3, 2.784_061_2], [3.835_466, 3.010_122_3, 2.868_994]),
        "Cr" => ([4.369_667_5, 2.916_505_3, 1.654_904_6], [5.206_547, 4.231_306, 3.754_698_8]),
        "CsI" => ([2.144_899_6, 1.702_319, 1.662_427_2], [0.0, 0.0, 0.0]),
        "Cu" => ([0.201_005_47, 0.923_749_5, 1.102_215_4], [3.913_262_1, 2.453_045_1, 2.142_09]),
        "Cu2O" => ([3.551_772_6, 2.949_869_6, 2.751_875_4], [0.114_207_02, 0.193_896_86, 0.606_133_9]),
        "CuO" => ([3.247_541, 2.447_805_2, 2.210_219_6], [0.521_089_55, 0.570_030_75, 0.722_178_9]),
        "d-C" => ([2.708_719_7, 2.318_825_7, 2.228_897_6], [0.0, 0.0, 0.0]),
        "Hg" => ([2.398_938_7, 1.440_028, 0.909_570_4], [6.327_587, 4.371_925, 3.421_763_7]),
        "HgTe" => ([4.779_04, 3.231_196_2, 2.659_901_1], [1.631_612_7, 1.580_810_4, 1.729_287_4]),
        "Ir" => ([3.086_3, 2.082_190_5, 1.617_914_6], [5.592_153, 4.067_088, 3.267_312]),
        "K" => ([0.064_043_19, 0.046_409_767, 0.038_184_915], [2.104_199_6, 1.348_94, 0.913_125_9]),
        "Li" => ([0.265_790_94, 0.195_618_32, 0.220_948_62], [3.540_155, 2.311_123_4, 1.668_607_2]),
        "MgO" => ([2.089_583_9, 1.650_723_5, 1.594_879], [4.332_695e-12, 0.0, 2.498_645_7e-11]),
        "Mo" => ([4.483_974, 3.525_130_7, 2.776_310_4], [4.111_437_3, 3.420_827, 3.150_607_3]),
        "Na_palik" => ([0.060_269_356, 0.056_140_948, 0.061_988_432], [3.179_273_4, 2.112_490_4, 1.579_041_1]),
        "Nb" => ([3.420_074, 2.790_093_2, 2.395_629_4], [3.441_394_6, 2.737_666_1, 2.579_745_8]),
        "Ni_palik" => ([2.367_304_6, 1.663_373_1, 1.467_078_1], [4.498_812, 3.050_153, 2.345_439_2]),
        "Rh" => ([2.585_793_5, 1.860_216_4, 1.554_263_4], [6.782_260_4, 4.702_987, 3.976_073]),
        "Se" => ([4.058_311_5, 2.842_935, 2.820_853_5], [0.754_049_5, 0.638_443_5, 0.521_807_55]),
        "SiC" => ([3.172_341_6, 2.525_971_7, 2.479_370_6], [7.537_663_6e-7, 0.0, 1.019_253_1e-5]),
        "SnTe" => ([4.524_249_6, 1.981_645, 1.281_591_3], [0.0, 0.0, 0.0]),
        "Ta" => ([2.062_721, 2.392_938_9, 2.627_928_7], [2.408_359_8, 1.741_486_4, 1.947_027_8]),
        "Te" => ([7.390_233_5, 4.482_105, 2.637_106], [3.256_022_2, 3.527_058_8, 3.292_054_2]),
        "ThF4" => ([1.830_713_6, 1.442_228_6, 1.387_647_6], [0.0, 0.0, 0.0]),
        "TiC" => ([3.700_528_4, 2.837_422, 2.582_287], [3.265_635, 2.351_589_2, 2.172_790_5]),
        "TiN" => ([1.648_449_7, 1.150_516, 1.379_823_4], [3.368_328, 1.943_498_1, 1.102_067_7]),
        "TiO2" => ([3.456_61, 2.801_735_9, 2.905_175], [0.000_105_264_84, 0.0, 0.000_652_886_5]),
        "VC" => ([3.657_566, 2.752_736, 2.532_672], [3.068_300_7, 2.198_687_3, 1.963_192_7]),
        "V_palik" => ([4.277_58, 3.512_95, 2.761_07], [3.491_3, 2.889_45, 3.111_52]),
        "VN" => ([2.865_602_2, 2.119_189, 1.940_091_1], [3.032_242_5, 2.056_115_6, 1.616_306_3]),
        "W" => ([4.370_816_7, 3.300_246_5, 2.998_407_4], [3.500_640_6, 2.604_873_9, 2.273_233_2]),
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
                assert!((f[c] - d).abs() < 1e-5, "cos {cos_i} eta {}: {} vs {d}", eta[c], f[c]);
            }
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
