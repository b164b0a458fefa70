//! Rough diffuse reflection: the full Oren–Nayar model (with its interreflection term, not the
//! "fast approximation"), Mitsuba 0.6's `roughdiffuse` (`src/bsdfs/roughdiffuse.cpp`).
//! `alpha` is a Beckmann-style RMS roughness, converted to Oren–Nayar's `sigma` as
//! `alpha / sqrt(2)` there. Sampled by the cosine-weighted hemisphere. One-sided.

use super::{Bsdf, BsdfSample};
use crate::sampling::{cosine_hemisphere, Frame};
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};

/// An Oren–Nayar reflector.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughDiffuse {
    pub reflectance: Vec3,
    /// RMS surface roughness (Mitsuba 0.6's `alpha`, default 0.2).
    pub alpha: f32,
}

/// Mitsuba 0.6's single-precision `Epsilon`: below this `sin θ` the azimuth is undefined.
const EPSILON: f32 = 1e-4;

impl RoughDiffuse {
    /// `f` in the local frame, both directions above.
    fn eval_local(&self, wi: Vec3, wo: Vec3) -> Vec3 {
        // Slope-area variance from the RMS roughness; Mitsuba found 1/sqrt(2) the best fit.
        let sigma = self.alpha * std::f32::consts::FRAC_1_SQRT_2;
        let sigma2 = sigma * sigma;
        let sin_i = (1.0 - wi.z * wi.z).max(0.0).sqrt();
        let sin_o = (1.0 - wo.z * wo.z).max(0.0).sqrt();
        let cos_phi_diff = if sin_i > EPSILON && sin_o > EPSILON {
            let (ci, si) = (
                (wi.x / sin_i).clamp(-1.0, 1.0),
                (wi.y / sin_i).clamp(-1.0, 1.0),
            );
            let (co, so) = (
                (wo.x / sin_o).clamp(-1.0, 1.0),
                (wo.y / sin_o).clamp(-1.0, 1.0),
            );
            ci * co + si * so
        } else {
            0.0
        };
        let theta_i = wi.z.clamp(-1.0, 1.0).acos();
        let theta_o = wo.z.clamp(-1.0, 1.0).acos();
        let alpha = theta_i.max(theta_o);
        let beta = theta_i.min(theta_o);
        // alpha is the larger polar angle, beta the smaller.
        let (sin_alpha, sin_beta, tan_beta) = if wi.z > wo.z {
            (sin_o, sin_i, sin_i / wi.z)
        } else {
            (sin_i, sin_o, sin_o / wo.z)
        };
        let tmp = sigma2 / (sigma2 + 0.09);
        let tmp2 = (4.0 * FRAC_1_PI * FRAC_1_PI) * alpha * beta;
        let tmp3 = 2.0 * beta * FRAC_1_PI;
        let c1 = 1.0 - 0.5 * sigma2 / (sigma2 + 0.33);
        let mut c2 = 0.45 * tmp;
        let c3 = 0.125 * tmp * tmp2 * tmp2;
        let c4 = 0.17 * sigma2 / (sigma2 + 0.13);
        if cos_phi_diff > 0.0 {
            c2 *= sin_alpha;
        } else {
            c2 *= sin_alpha - tmp3 * tmp3 * tmp3;
        }
        // tan((alpha + beta) / 2) by the half-angle formula.
        let tan_half = (sin_alpha + sin_beta)
            / ((1.0 - sin_alpha * sin_alpha).max(0.0).sqrt()
                + (1.0 - sin_beta * sin_beta).max(0.0).sqrt());
        let rho = self.reflectance;
        let single =
            rho * (c1 + cos_phi_diff * c2 * tan_beta + (1.0 - cos_phi_diff.abs()) * c3 * tan_half);
        let double = rho * rho * (c4 * (1.0 - cos_phi_diff * tmp3 * tmp3));
        (single + double) * FRAC_1_PI
    }
}

impl Bsdf for RoughDiffuse {
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        let frame = Frame::from_z(n);
        let (wi, wo) = (frame.to_local(wi), frame.to_local(wo));
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        self.eval_local(wi, wo)
    }

    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        let (cos_i, cos_o) = (n.dot(wi), n.dot(wo));
        if cos_i <= 0.0 || cos_o <= 0.0 {
            return 0.0;
        }
        cos_i * FRAC_1_PI
    }

    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, _u_lobe: f32) -> Option<BsdfSample> {
        let frame = Frame::from_z(n);
        let wo_l = frame.to_local(wo);
        if wo_l.z <= 0.0 {
            return None;
        }
        let wi_l = cosine_hemisphere(u);
        if wi_l.z <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi: frame.to_world(wi_l),
            // f cos / (cos / pi).
            weight: self.eval_local(wi_l, wo_l) * PI,
            pdf: wi_l.z * FRAC_1_PI,
            dirac: false,
        })
    }

    /// By a 24² Gauss–Legendre rule over the cosine-hemisphere warp (about 1e-4; the
    /// integrand is continuous).
    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        let wo = Frame::from_z(n).to_local(wo);
        if wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        let mut sum = Vec3::ZERO;
        for (u, w) in super::microfacet::unit_square_rule(24) {
            let wi = cosine_hemisphere(u);
            if wi.z > 0.0 {
                sum += self.eval_local(wi, wo) * (PI * w);
            }
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::testing::{self, Case, Expect};

    #[test]
    fn statistics() {
        let lobes: Vec<RoughDiffuse> = [0.05, 0.1, 0.3, 0.7]
            .iter()
            .map(|&alpha| RoughDiffuse {
                reflectance: Vec3::new(0.9, 0.5, 0.2),
                alpha,
            })
            .collect();
        let mut cases = Vec::new();
        for lobe in &lobes {
            for theta in testing::WO_THETAS {
                cases.push(Case {
                    name: format!("alpha {} wo {theta}", lobe.alpha),
                    bsdf: lobe,
                    n: Vec3::Z,
                    wo: testing::wo_at(Vec3::Z, theta),
                });
            }
        }
        let n = testing::tilted_normal();
        cases.push(Case {
            name: "tilted".into(),
            bsdf: &lobes[2],
            n,
            wo: testing::wo_at(n, 60.0),
        });
        testing::check_cases(
            &cases,
            Expect {
                reciprocal: true,
                energy_conserving: true,
                albedo_tol: 1e-3,
            },
        );
    }

    /// Oren and Nayar's qualitative model with interreflections (1994, eqs. 30-32, with
    /// `sigma = alpha / sqrt(2)` as Mitsuba 0.6), written out independently in f64 from
    /// polar angles and azimuths rather than from the half-angle and tangent identities the
    /// lobe uses.
    fn oren_nayar_reference(rho: f64, alpha: f64, wi: Vec3, wo: Vec3) -> f64 {
        use std::f64::consts::PI;
        let s2 = (alpha / 2f64.sqrt()).powi(2);
        let (ti, to) = ((wi.z as f64).acos(), (wo.z as f64).acos());
        let cos_dphi = if ti.sin() > 1e-4 && to.sin() > 1e-4 {
            ((wi.y as f64).atan2(wi.x as f64) - (wo.y as f64).atan2(wo.x as f64)).cos()
        } else {
            0.0
        };
        let (a, b) = (ti.max(to), ti.min(to));
        let c1 = 1.0 - 0.5 * s2 / (s2 + 0.33);
        let c2 = if cos_dphi >= 0.0 {
            0.45 * s2 / (s2 + 0.09) * a.sin()
        } else {
            0.45 * s2 / (s2 + 0.09) * (a.sin() - (2.0 * b / PI).powi(3))
        };
        let c3 = 0.125 * s2 / (s2 + 0.09) * (4.0 * a * b / (PI * PI)).powi(2);
        let l1 = c1 + cos_dphi * c2 * b.tan() + (1.0 - cos_dphi.abs()) * c3 * ((a + b) / 2.0).tan();
        let l2 = 0.17 * rho * s2 / (s2 + 0.13) * (1.0 - cos_dphi * (2.0 * b / PI).powi(2));
        rho / PI * (l1 + l2)
    }

    #[test]
    fn matches_the_oren_nayar_formulas() {
        let mut rng = crate::sampling::Rng::new(5, 0, 0, crate::sampling::Purpose::Test);
        for alpha in [0.1f32, 0.3, 0.7] {
            let lobe = RoughDiffuse {
                reflectance: Vec3::new(0.9, 0.5, 0.2),
                alpha,
            };
            for _ in 0..500 {
                let wi =
                    testing::dir_at(rng.uniform() * 1.55, rng.uniform() * std::f32::consts::TAU);
                let wo =
                    testing::dir_at(rng.uniform() * 1.55, rng.uniform() * std::f32::consts::TAU);
                let f = lobe.eval(Vec3::Z, wi, wo);
                for c in 0..3 {
                    let r = oren_nayar_reference(lobe.reflectance[c] as f64, alpha as f64, wi, wo);
                    assert!(
                        (f[c] as f64 - r).abs() <= 1e-4 * r,
                        "alpha {alpha} wi {wi} wo {wo}: {} vs {r}",
                        f[c]
                    );
                }
            }
        }
    }

    #[test]
    fn smooth_limit_is_lambert() {
        let lobe = RoughDiffuse {
            reflectance: Vec3::splat(0.6),
            alpha: 0.0,
        };
        let wo = testing::wo_at(Vec3::Z, 50.0);
        let wi = testing::dir_at(0.9, 2.5);
        let f = lobe.eval(Vec3::Z, wi, wo);
        assert!(
            (f - Vec3::splat(0.6 / PI)).abs().max_element() < 1e-6,
            "{f}"
        );
    }

    #[test]
    fn backscatter_exceeds_forward_scatter() {
        // Oren–Nayar's signature: retro-reflection brighter than forward at grazing angles.
        let lobe = RoughDiffuse {
            reflectance: Vec3::splat(0.8),
            alpha: 0.5,
        };
        let wo = testing::dir_at(1.2, 0.0);
        let back = lobe.eval(Vec3::Z, testing::dir_at(1.2, 0.0), wo);
        let fwd = lobe.eval(Vec3::Z, testing::dir_at(1.2, PI), wo);
        assert!(back.x > fwd.x * 1.2, "{back} {fwd}");
    }
}
