//! Beckmann and GGX (Trowbridge–Reitz) microfacet distributions with Smith's separable
//! shadowing–masking and visible-normal sampling, as Mitsuba 3 defines them in
//! `include/mitsuba/render/microfacet.h` (Walter et al. 2007; Heitz and d'Eon 2014; Jakob's
//! improved Beckmann inversion; Heitz's exact GGX routine).
//!
//! Everything here works in a LOCAL frame: `z` is the macro-surface normal, `x` the tangent
//! along which `alpha_u` applies, `y` the bitangent (`alpha_v`). Also here: Mitsuba's
//! `eval_reflectance` / `eval_transmittance`, the quadratures of a rough dielectric interface's
//! reflectance and transmittance over visible normals that `roughplastic` tabulates.

use super::fresnel::fresnel_dielectric;
use crate::sampling::Frame;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;
use std::sync::OnceLock;

/// Which normal distribution function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MicrofacetKind {
    /// Beckmann distribution of Gaussian random surfaces (Mitsuba's default).
    Beckmann,
    /// GGX / Trowbridge–Reitz: longer tails.
    Ggx,
}

/// A microfacet normal distribution in the local frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Microfacet {
    pub kind: MicrofacetKind,
    /// Roughness along the tangent (local `x`).
    pub alpha_u: f32,
    /// Roughness along the bitangent (local `y`).
    pub alpha_v: f32,
}

/// Smallest roughness: Mitsuba clamps `alpha` to `1e-4` (`configure()`), since `D` is a Dirac
/// in the limit and the smooth models should be used instead.
pub const MIN_ALPHA: f32 = 1e-4;

impl Microfacet {
    /// A distribution with roughness clamped to [`MIN_ALPHA`] as Mitsuba does.
    pub fn new(kind: MicrofacetKind, alpha_u: f32, alpha_v: f32) -> Microfacet {
        Microfacet {
            kind,
            alpha_u: alpha_u.max(MIN_ALPHA),
            alpha_v: alpha_v.max(MIN_ALPHA),
        }
    }

    /// Whether the roughness differs between the tangent and the bitangent.
    pub fn is_anisotropic(&self) -> bool {
        self.alpha_u != self.alpha_v
    }

    /// An isotropic distribution.
    pub fn isotropic(kind: MicrofacetKind, alpha: f32) -> Microfacet {
        Microfacet::new(kind, alpha, alpha)
    }

    /// The normal distribution `D(m)` (per unit solid angle of `m`; `∫ D(m) cos θm dm = 1`).
    pub fn d(&self, m: Vec3) -> f32 {
        let cos_theta = m.z;
        let cos_theta_2 = cos_theta * cos_theta;
        let alpha_uv = self.alpha_u * self.alpha_v;
        let xu = m.x / self.alpha_u;
        let yv = m.y / self.alpha_v;
        let result = match self.kind {
            MicrofacetKind::Beckmann => {
                (-(xu * xu + yv * yv) / cos_theta_2).exp()
                    / (PI * alpha_uv * cos_theta_2 * cos_theta_2)
            }
            MicrofacetKind::Ggx => {
                let t = xu * xu + yv * yv + m.z * m.z;
                1.0 / (PI * alpha_uv * t * t)
            }
        };
        // As Mitsuba: tiny values (and the lower hemisphere) are cut to keep later stages finite.
        if result * cos_theta > 1e-20 {
            result
        } else {
            0.0
        }
    }

    /// Smith's shadowing–masking for one direction `v` and microfacet normal `m`. Beckmann uses
    /// Mitsuba's rational approximation (< 0.35 % relative error), GGX the exact expression.
    pub fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        // A microfacet seen from its back (or from the other side of the macro-surface) neither
        // masks nor is visible.
        if v.dot(m) * v.z <= 0.0 {
            return 0.0;
        }
        let au = self.alpha_u * v.x;
        let av = self.alpha_v * v.y;
        let xy_alpha_2 = au * au + av * av;
        if xy_alpha_2 == 0.0 {
            return 1.0;
        }
        let tan_theta_alpha_2 = xy_alpha_2 / (v.z * v.z);
        match self.kind {
            MicrofacetKind::Beckmann => {
                let a = 1.0 / tan_theta_alpha_2.sqrt();
                if a >= 1.6 {
                    1.0
                } else {
                    let a2 = a * a;
                    (3.535 * a + 2.181 * a2) / (1.0 + 2.276 * a + 2.577 * a2)
                }
            }
            MicrofacetKind::Ggx => 2.0 / (1.0 + (1.0 + tan_theta_alpha_2).sqrt()),
        }
    }

    /// Separable Smith `G(wi, wo, m) = G1(wi, m) G1(wo, m)`, as Mitsuba.
    pub fn g(&self, wi: Vec3, wo: Vec3, m: Vec3) -> f32 {
        self.g1(wi, m) * self.g1(wo, m)
    }

    /// Density of [`Microfacet::sample_visible`]: the distribution of normals visible from `wi`,
    /// `D(m) G1(wi, m) max(0, wi·m) / cos θi` (per solid angle of `m`).
    pub fn pdf_visible(&self, wi: Vec3, m: Vec3) -> f32 {
        if wi.z == 0.0 {
            return 0.0;
        }
        self.d(m) * self.g1(wi, m) * wi.dot(m).abs() / wi.z
    }

    /// Samples a normal visible from `wi` (`wi.z > 0`): stretch `wi` to the alpha = 1
    /// configuration, sample the slope distribution there, rotate and unstretch (Heitz and
    /// d'Eon 2014). Returns `(m, pdf_visible(wi, m))`.
    pub fn sample_visible(&self, wi: Vec3, u: Vec2) -> (Vec3, f32) {
        // Step 1: stretch wi.
        let wi_p = Vec3::new(self.alpha_u * wi.x, self.alpha_v * wi.y, wi.z).normalize();
        let (sin_phi, cos_phi) = sincos_phi(wi_p);
        let cos_theta = wi_p.z;
        // Step 2: slopes of the alpha = 1 distribution of visible normals.
        let slope = self.sample_visible_11(cos_theta, u);
        // Step 3: rotate and unstretch.
        let sx = (cos_phi * slope.x - sin_phi * slope.y) * self.alpha_u;
        let sy = (sin_phi * slope.x + cos_phi * slope.y) * self.alpha_v;
        // Step 4: the normal of that slope.
        let m = Vec3::new(-sx, -sy, 1.0).normalize();
        (m, self.pdf_visible(wi, m))
    }

    /// Slopes of visible normals for unit roughness, given `cos θi` of the stretched direction.
    fn sample_visible_11(&self, cos_theta_i: f32, u: Vec2) -> Vec2 {
        match self.kind {
            MicrofacetKind::Beckmann => {
                // Jakob's numerical inversion (continuous in u, unlike the original routine),
                // in f64 so that the three Newton steps are not limited by rounding.
                let cos_i = cos_theta_i as f64;
                let tan_theta_i = (1.0 - cos_i * cos_i).max(0.0).sqrt() / cos_i;
                let cot_theta_i = 1.0 / tan_theta_i;
                // The search runs in the erf() domain.
                let maxval = erf(cot_theta_i);
                let ux = (u.x as f64).clamp(1e-6, 1.0 - 1e-6);
                let uy = (u.y as f64).clamp(1e-6, 1.0 - 1e-6);
                // Initial guess: the analytic solution for theta_i = pi/2 (most nonlinear case).
                let mut x = maxval - (maxval + 1.0) * erf((-ux.ln()).sqrt());
                let inv_sqrt_pi = 1.0 / std::f64::consts::PI.sqrt();
                // Normalise the CDF.
                let target = ux
                    * (1.0
                        + maxval
                        + inv_sqrt_pi * tan_theta_i * (-cot_theta_i * cot_theta_i).exp());
                for _ in 0..3 {
                    let slope = erfinv(x);
                    let value =
                        1.0 + x + inv_sqrt_pi * tan_theta_i * (-slope * slope).exp() - target;
                    let derivative = 1.0 - slope * tan_theta_i;
                    x -= value / derivative;
                }
                Vec2::new(erfinv(x) as f32, erfinv(2.0 * uy - 1.0) as f32)
            }
            MicrofacetKind::Ggx => {
                // Heitz 2018: choose a projection direction, rescale the sample onto the
                // visible half of the disk, lift to the hemisphere, convert to a slope.
                let mut p = square_to_uniform_disk_concentric(u);
                let s = 0.5 * (1.0 + cos_theta_i);
                p.y = (1.0 - p.x * p.x).max(0.0).sqrt() * (1.0 - s) + p.y * s;
                let x = p.x;
                let y = p.y;
                let z = (1.0 - p.length_squared()).max(0.0).sqrt();
                let sin_theta_i = (1.0 - cos_theta_i * cos_theta_i).max(0.0).sqrt();
                // Positive on the visible half-disk; at its rim it can round to zero or
                // below, where the slope would be infinite (NaN after the product).
                let norm = 1.0 / (sin_theta_i * y + cos_theta_i * z).max(1e-7);
                Vec2::new(cos_theta_i * y - sin_theta_i * z, x) * norm
            }
        }
    }
}

/// The local frame of a microfacet lobe about `n`: `x` along `tangent` (Mitsuba's shading
/// frame), or, with no tangent (zero), `Frame::from_z(n)`, whose axes an isotropic lobe is
/// indifferent to.
#[inline]
pub fn local_frame(n: Vec3, tangent: Vec3) -> Frame {
    if tangent == Vec3::ZERO {
        Frame::from_z(n)
    } else {
        Frame::from_z_tangent(n, tangent)
    }
}

/// `(sin φ, cos φ)` of a direction; `(0, 1)` on the pole (Mitsuba's `Frame3f::sincos_phi`).
fn sincos_phi(v: Vec3) -> (f32, f32) {
    let sin_theta_2 = v.x * v.x + v.y * v.y;
    if sin_theta_2 <= 4.0 * f32::EPSILON {
        return (0.0, 1.0);
    }
    let inv = 1.0 / sin_theta_2.sqrt();
    ((v.y * inv).clamp(-1.0, 1.0), (v.x * inv).clamp(-1.0, 1.0))
}

/// Shirley and Chiu's concentric map of the square to the unit disk (Mitsuba's variant).
pub fn square_to_uniform_disk_concentric(u: Vec2) -> Vec2 {
    let x = 2.0 * u.x - 1.0;
    let y = 2.0 * u.y - 1.0;
    if x == 0.0 && y == 0.0 {
        return Vec2::ZERO;
    }
    let (r, phi) = if x.abs() < y.abs() {
        (y, 0.5 * PI - 0.25 * PI * x / y)
    } else {
        (x, 0.25 * PI * y / x)
    };
    Vec2::new(phi.cos(), phi.sin()) * r
}

/// The error function in f64: its Maclaurin series for `|x| < 2.5`, `1 - erfc` by a continued
/// fraction beyond (both accurate to about 1e-15).
pub fn erf(x: f64) -> f64 {
    let ax = x.abs();
    let r = if ax < 2.5 {
        // Maclaurin series: converges fast for |x| < 2.5 in f64 (terms fall below 1e-17).
        let mut term = ax;
        let mut sum = ax;
        let x2 = ax * ax;
        // At most 120 terms: the last is below 2.5^241 / 120! / 241, about 1e-105 of the
        // first. `<=` ends the loop at once for x = 0, where every term is zero.
        for n in 1..=120 {
            let n = n as f64;
            term *= -x2 / n;
            let t = term / (2.0 * n + 1.0);
            sum += t;
            if t.abs() <= 1e-17 * sum.abs() {
                break;
            }
        }
        sum * 2.0 / std::f64::consts::PI.sqrt()
    } else {
        // erfc by Lentz's continued fraction, accurate for |x| >= 2.5.
        1.0 - erfc_cf(ax)
    };
    r.copysign(x)
}

/// `erfc(x)` for `x >= 2.5` by the continued fraction `exp(-x^2)/sqrt(pi) / (x + 1/2/(x + 1/(x + ...)))`.
fn erfc_cf(x: f64) -> f64 {
    // Evaluate K = x + (1/2)/(x + 1/(x + (3/2)/(x + ...))) bottom-up with 60 terms.
    let mut f = x;
    for k in (1..60).rev() {
        f = x + (k as f64 * 0.5) / f;
    }
    (-x * x).exp() / std::f64::consts::PI.sqrt() / f
}

/// Inverse error function: Giles' single-precision approximation ("Approximating the erfinv
/// function", GPU Computing Gems, 2011) polished by two Newton steps on [`erf`].
pub fn erfinv(x: f64) -> f64 {
    if x <= -1.0 {
        return f64::NEG_INFINITY;
    }
    if x >= 1.0 {
        return f64::INFINITY;
    }
    let mut w = -((1.0 - x) * (1.0 + x)).ln();
    let p = if w < 5.0 {
        w -= 2.5;
        let mut p = 2.810_226_36e-08;
        for c in [
            3.432_739_39e-07,
            -3.523_387_7e-06,
            -4.391_506_54e-06,
            0.000_218_580_87,
            -0.001_253_725_03,
            -0.004_177_681_64,
            0.246_640_727,
            1.501_409_41,
        ] {
            p = c + p * w;
        }
        p
    } else {
        w = w.sqrt() - 3.0;
        let mut p = -0.000_200_214_257;
        for c in [
            0.000_100_950_558,
            0.001_349_343_22,
            -0.003_673_428_44,
            0.005_739_507_73,
            -0.007_622_461_3,
            0.009_438_870_47,
            1.001_674_06,
            2.832_976_82,
        ] {
            p = c + p * w;
        }
        p
    };
    let mut y = p * x;
    let two_over_sqrt_pi = 2.0 / std::f64::consts::PI.sqrt();
    for _ in 0..2 {
        let e = erf(y) - x;
        y -= e / (two_over_sqrt_pi * (-y * y).exp());
    }
    y
}

/// Gauss–Legendre nodes and weights on `[-1, 1]` (Newton on the Legendre recurrence, f64), as
/// Mitsuba's `quad::gauss_legendre`.
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    for i in 0..n {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            // P_n(x) and its derivative by the three-term recurrence.
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let k = k as f64;
                let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pn_1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * pn - pn_1) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        nodes[n - 1 - i] = x;
        weights[n - 1 - i] = 2.0 / ((1.0 - x * x) * dp * dp);
    }
    (nodes, weights)
}

/// Nodes of the 2D Gauss–Legendre product rule on `[0, 1]^2` with weights summing to 1, the
/// grid Mitsuba's `eval_reflectance` runs the visible-normal sampler over.
pub fn unit_square_rule(res: usize) -> Vec<(Vec2, f32)> {
    let (nodes, weights) = gauss_legendre(res);
    let mut out = Vec::with_capacity(res * res);
    for (y, wy) in nodes.iter().zip(&weights) {
        for (x, wx) in nodes.iter().zip(&weights) {
            let u = Vec2::new((0.5 * x + 0.5) as f32, (0.5 * y + 0.5) as f32);
            out.push((u, (0.25 * wx * wy) as f32));
        }
    }
    out
}

/// Mitsuba's quadrature rule for the interface integrals: 128² nodes from the dense side
/// (`eta < 1`, with total internal reflection), 32² otherwise. Computed once: a rough
/// plastic's tables evaluate it 128 times.
fn interface_rule(eta: f32) -> &'static [(Vec2, f32)] {
    static COARSE: OnceLock<Vec<(Vec2, f32)>> = OnceLock::new();
    static FINE: OnceLock<Vec<(Vec2, f32)>> = OnceLock::new();
    if eta > 1.0 {
        COARSE.get_or_init(|| unit_square_rule(32))
    } else {
        FINE.get_or_init(|| unit_square_rule(128))
    }
}

/// Directional reflectance of a rough dielectric interface with relative index `eta` seen from
/// `wi` (local, `wi.z > 0`): `∫ F(wi·m) G1(wo, m) dP_vis(m)` over visible normals, Mitsuba's
/// `eval_reflectance`.
pub fn eval_reflectance(distr: &Microfacet, wi: Vec3, eta: f32) -> f32 {
    if wi.z <= 0.0 {
        return 0.0;
    }
    let mut sum = 0.0f64;
    for &(u, w) in interface_rule(eta) {
        let (m, _) = distr.sample_visible(wi, u);
        let wo = 2.0 * wi.dot(m) * m - wi;
        if wo.z <= 0.0 {
            continue;
        }
        let f = fresnel_dielectric(wi.dot(m), eta).r;
        sum += (distr.g1(wo, m) * f * w) as f64;
    }
    sum as f32
}

/// Directional transmittance of a rough dielectric interface seen from `wi` (local, `wi.z >
/// 0`): `∫ (1 - F(wi·m)) G1(wt, m) dP_vis(m)`, `wt` the refracted direction; Mitsuba's
/// `eval_transmittance`.
pub fn eval_transmittance(distr: &Microfacet, wi: Vec3, eta: f32) -> f32 {
    if wi.z <= 0.0 {
        return 0.0;
    }
    let mut sum = 0.0f64;
    for &(u, w) in interface_rule(eta) {
        let (m, _) = distr.sample_visible(wi, u);
        let fr = fresnel_dielectric(wi.dot(m), eta);
        let wt = fr.refract(wi, m);
        if wt.z * wi.z >= 0.0 {
            continue;
        }
        sum += (distr.g1(wt, m) * (1.0 - fr.r) * w) as f64;
    }
    sum as f32
}

/// Albedo of a microfacet reflector seen from `wo` (local, `wo.z > 0`) with Fresnel factor
/// `fresnel(cos θ between wo and m)`: `∫ F(wo·m) G1(wi, m) [wi.z > 0] dP_vis(m)`, the mean
/// weight of visible-normal sampling, by the same 32² Gauss–Legendre rule over the sample
/// square as Mitsuba's `eval_reflectance` (about 1e-3 absolute: the integrand jumps where `wi`
/// crosses the horizon). 1024 normal samples per call.
pub fn reflection_albedo(distr: &Microfacet, wo: Vec3, fresnel: &dyn Fn(f32) -> Vec3) -> Vec3 {
    if wo.z <= 0.0 {
        return Vec3::ZERO;
    }
    let mut sum = Vec3::ZERO;
    for (u, w) in unit_square_rule(32) {
        let (m, pdf) = distr.sample_visible(wo, u);
        let wi = 2.0 * wo.dot(m) * m - wo;
        if pdf <= 0.0 || wi.z <= 0.0 {
            continue;
        }
        sum += fresnel(wo.dot(m)) * (distr.g1(wi, m) * w);
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::testing::{self, ChiSquare};

    fn dists() -> Vec<Microfacet> {
        let mut v = Vec::new();
        for kind in [MicrofacetKind::Beckmann, MicrofacetKind::Ggx] {
            for a in [0.05, 0.1, 0.3, 0.7] {
                v.push(Microfacet::isotropic(kind, a));
            }
            v.push(Microfacet::new(kind, 0.05, 0.3));
            v.push(Microfacet::new(kind, 0.6, 0.15));
        }
        v
    }

    #[test]
    fn erf_and_erfinv_agree_with_known_values() {
        // erf(0.5), erf(1), erf(2), erf(3) from tables.
        for (x, e) in [
            (0.5, 0.520_499_877_813_046_5),
            (1.0, 0.842_700_792_949_714_9),
            (2.0, 0.995_322_265_018_952_7),
            (3.0, 0.999_977_909_503_001_4),
        ] {
            assert!((erf(x) - e).abs() < 1e-14, "erf({x}) = {}", erf(x));
            assert!((erf(-x) + e).abs() < 1e-14);
            assert!((erfinv(e) - x).abs() < 1e-9 * x.max(1.0), "erfinv({e})");
        }
        // Zero, where every term of the series vanishes, and the tails.
        assert_eq!(erf(0.0), 0.0);
        assert_eq!(erf(-0.0), 0.0);
        for x in [1e-300, 1e-20, 2.4999, 2.5, 6.0, 30.0] {
            assert!(erf(x) > 0.0 && erf(x) <= 1.0, "erf({x}) = {}", erf(x));
        }
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let (x, w) = gauss_legendre(8);
        // Degree 15 is exact for 8 nodes: ∫ x^14 = 2/15.
        let s: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(14)).sum();
        assert!((s - 2.0 / 15.0).abs() < 1e-13, "{s}");
        assert!((w.iter().sum::<f64>() - 2.0).abs() < 1e-13);
    }

    #[test]
    fn d_integrates_to_one_over_projected_area() {
        for distr in dists() {
            let integral = testing::integrate_sphere(&|w: Vec3| {
                [(distr.d(w) * w.z.max(0.0)) as f64, 0.0, 0.0, 0.0]
            });
            // The quadrature's tolerance (1e-6 per cell over 200 cells) and the f32 D.
            assert!(
                (integral[0] - 1.0).abs() < 1e-3,
                "{distr:?}: ∫ D cos = {}",
                integral[0]
            );
        }
    }

    /// `∫ f(m) dω_m` over the upper hemisphere by the slope-plane rule of
    /// `visible_normal_density_integrates_to_one`.
    fn slope_plane_integral(distr: &Microfacet, f: &dyn Fn(Vec3) -> f32) -> f64 {
        const N: usize = 600;
        let half_pi = std::f64::consts::FRAC_PI_2;
        let mut sum = 0.0;
        for i in 0..N {
            let vx = -1.0 + (i as f64 + 0.5) * 2.0 / N as f64;
            let sx = distr.alpha_u as f64 * (half_pi * vx).tan();
            let dsx =
                distr.alpha_u as f64 * half_pi / (half_pi * vx).cos().powi(2) * 2.0 / N as f64;
            for j in 0..N {
                let vy = -1.0 + (j as f64 + 0.5) * 2.0 / N as f64;
                let sy = distr.alpha_v as f64 * (half_pi * vy).tan();
                let dsy =
                    distr.alpha_v as f64 * half_pi / (half_pi * vy).cos().powi(2) * 2.0 / N as f64;
                let inv = 1.0 / (1.0 + sx * sx + sy * sy).sqrt();
                let m = Vec3::new((-sx * inv) as f32, (-sy * inv) as f32, inv as f32);
                sum += f(m) as f64 * inv.powi(3) * dsx * dsy;
            }
        }
        sum
    }

    #[test]
    fn visible_normal_density_integrates_to_one() {
        for distr in dists() {
            for theta in [0.0f32, 30.0, 60.0, 80.0, 89.0] {
                let wi = testing::dir_at(theta.to_radians(), 0.4);
                // Over the slope plane, `s = alpha tan(pi v / 2)` per axis with `v` on a
                // 600² midpoint grid (every slope reached, GGX's tails included), with
                // `dω = m_z³ d²s`: the sphere grid's Simpson rule is fooled at grazing
                // incidence and alpha 0.05, where the kink of max(0, wi·m) crosses the narrow
                // peak of D near the pole (0.5 % off there, at any depth).
                let integral = [slope_plane_integral(&distr, &|m| distr.pdf_visible(wi, m))];
                // Beckmann's G1 is an approximation (< 0.35 % error), so its visible-normal
                // density is normalised only to that accuracy.
                let tol = match distr.kind {
                    MicrofacetKind::Beckmann => 5e-3,
                    MicrofacetKind::Ggx => 1e-3,
                };
                assert!(
                    (integral[0] - 1.0).abs() < tol,
                    "{distr:?} theta {theta}: {}",
                    integral[0]
                );
            }
        }
    }

    #[test]
    fn sample_visible_matches_pdf_visible_chi_square() {
        let thetas = [0.0f32, 45.0, 75.0, 88.0];
        let list = dists();
        let mut chi = ChiSquare::new(list.len() * thetas.len());
        for (k, distr) in list.iter().enumerate() {
            for (j, theta) in thetas.iter().enumerate() {
                let wi = testing::dir_at(theta.to_radians(), 1.1);
                chi.run(
                    &format!("{distr:?} theta_i {theta}"),
                    (k * 16 + j) as u64,
                    &|u: Vec2, _| Some(distr.sample_visible(wi, u).0),
                    &|m: Vec3| distr.pdf_visible(wi, m) as f64,
                );
            }
        }
        chi.finish();
    }

    #[test]
    fn sample_visible_returns_its_density() {
        let mut rng = crate::sampling::Rng::new(7, 0, 0, crate::sampling::Purpose::Test);
        for distr in dists() {
            for _ in 0..2000 {
                let wi =
                    testing::dir_at(rng.uniform() * 1.55, rng.uniform() * std::f32::consts::TAU);
                let (m, pdf) = distr.sample_visible(wi, rng.uniform2());
                let direct = distr.pdf_visible(wi, m);
                assert!(
                    (pdf - direct).abs() <= 1e-5 * direct.max(1.0),
                    "{pdf} {direct}"
                );
                assert!((m.length() - 1.0).abs() < 1e-5);
            }
        }
    }
}
