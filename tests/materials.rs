//! Integration tests of the materials in `src/material` (docs/design.md section 3).
//!
//! Conventions under test: directions point away from the surface, `wi` is on the light side and
//! `wo` on the eye side, materials are two-sided (the side of `wo` is the front), `pdf` is a
//! solid-angle density and `BsdfSample::weight = f cos / pdf`.
//!
//! # What "the pdf integrates to 1" means here
//!
//! `sample` draws a lobe (diffuse with probability `pd`, else the Phong lobe), draws a direction
//! from that lobe's *untruncated* density, and returns `None` when the direction lies below the
//! surface. The untruncated mixture `pd cos+/pi + (1-pd) (n+1)/(2pi) cos^n+(alpha)` integrates to
//! exactly 1 over the sphere, but `pdf()` returns 0 below the surface, so for a lobe that crosses
//! the horizon
//!
//! ```text
//! integral over the sphere of pdf() = P(sample is Some) = M = pd + (1 - pd) P_above(theta_r, n)
//! ```
//!
//! with `P_above` the share of the normalised lobe above the surface, and `P(None) = 1 - M`. So
//! "integrates to 1" is tested as: the integral of the returned pdf equals `M` (computed here by
//! an independent quadrature of the definition), and the share of `Some` samples is also `M`
//! (so pdf mass plus `None` mass is exactly 1). At normal incidence `M = 1`.
//!
//! # Statistics
//!
//! Every Monte Carlo check uses fixed seeds (one counter-based `Rng` stream per chunk of samples,
//! so results do not depend on the thread count) and allows `Z = 5` standard errors of the
//! estimator, the standard error estimated from the same samples, plus a small absolute floor
//! for f32 rounding of the compared quantities. The floors are stated where used; none is tuned
//! to the current output. The chi-square tests use significance 1e-3 for the whole family after
//! a Sidak correction, and an exact survival function (see `chi2_survival`).

use std::f64::consts::{FRAC_1_SQRT_2, PI};
use std::sync::OnceLock;

use glam::{DVec3, Vec2, Vec3};
use rayon::prelude::*;
use wisp::material::{BsdfSample, Dielectric, Lambert, Material, Mirror, Phong};
use wisp::sampling::{uniform_sphere, Purpose, Rng};
use wisp::stats::Guards;

/// Standard errors allowed in every Monte Carlo comparison.
const Z: f64 = 5.0;
/// f32 machine epsilon, for rounding-error bounds.
const EPS32: f64 = f32::EPSILON as f64;
/// Samples per random stream; each chunk has its own `Rng`, so chunks run in parallel.
const CHUNK: usize = 1 << 15;

// ---------------------------------------------------------------------------------------------
// Small f64 geometry, written independently of the crate.
// ---------------------------------------------------------------------------------------------

/// Two unit vectors completing unit `z` to an orthonormal basis (Gram-Schmidt against the axis
/// least aligned with `z`).
fn basis(z: DVec3) -> (DVec3, DVec3) {
    let a = z.abs();
    let axis = if a.x <= a.y && a.x <= a.z {
        DVec3::X
    } else if a.y <= a.z {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let t1 = axis.cross(z).normalize();
    (t1, z.cross(t1))
}

/// Mirror of `w` about the unit normal `n`.
fn mirror(w: DVec3, n: DVec3) -> DVec3 {
    2.0 * w.dot(n) * n - w
}

/// `1 - cos(angle)` between unit vectors, accurate near 0.
fn one_minus_cos(a: DVec3, b: DVec3) -> f64 {
    0.5 * (a - b).length_squared()
}

/// Angle between unit vectors, accurate everywhere.
fn angle(a: DVec3, b: DVec3) -> f64 {
    2.0 * (0.5 * (a - b).length()).min(1.0).asin()
}

/// `max(0, 1 - x)^e` for `x = 1 - cos`.
fn pow_one_minus(x: f64, e: f64) -> f64 {
    if x >= 1.0 {
        0.0
    } else {
        (e * (-x).ln_1p()).exp()
    }
}

fn unit64(v: Vec3) -> DVec3 {
    v.as_dvec3().normalize()
}

/// A random unit vector in f64 (uniform on the sphere).
fn random_dir(rng: &mut Rng) -> DVec3 {
    let z = 1.0 - 2.0 * rng.uniform_f64();
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * rng.uniform_f64();
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// A direction at `x = 1 - cos(alpha)` and azimuth `phi` around the unit axis `z` with basis
/// `(e1, e2)`.
fn around(z: DVec3, e1: DVec3, e2: DVec3, x: f64, phi: f64) -> DVec3 {
    let sin_a = (x * (2.0 - x)).max(0.0).sqrt();
    z * (1.0 - x) + sin_a * (phi.cos() * e1 + phi.sin() * e2)
}

/// Draws `x = 1 - cos(alpha)` from the lobe `(m+1)/(2pi) cos^m(alpha)`.
fn lobe_x(m: f64, u: f64) -> f64 {
    -((-u).ln_1p() / (m + 1.0)).exp_m1()
}

/// Runs `f(rng, count)` over `n` samples split into chunks, each with its own stream
/// `(seed, pass, chunk)`, in parallel; results come back in chunk order (deterministic).
fn par_chunks<T, F>(seed: u64, pass: u64, n: usize, f: F) -> Vec<T>
where
    T: Send,
    F: Fn(&mut Rng, usize) -> T + Sync,
{
    let chunks = n.div_ceil(CHUNK);
    (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut rng = Rng::new(seed, pass, c as u64, Purpose::Test);
            f(&mut rng, CHUNK.min(n - c * CHUNK))
        })
        .collect()
}

/// Running sums for the mean and standard error of a 3-channel estimator.
#[derive(Clone, Copy, Debug, Default)]
struct Moments {
    n: f64,
    s: DVec3,
    s2: DVec3,
}

impl Moments {
    fn add(&mut self, v: DVec3) {
        self.n += 1.0;
        self.s += v;
        self.s2 += v * v;
    }

    fn merge(mut self, o: Moments) -> Moments {
        self.n += o.n;
        self.s += o.s;
        self.s2 += o.s2;
        self
    }

    fn mean(&self) -> DVec3 {
        self.s / self.n
    }

    /// Standard error of the mean per channel.
    fn stderr(&self) -> DVec3 {
        let m = self.mean();
        let var = (self.s2 / self.n - m * m).max(DVec3::ZERO) * (self.n / (self.n - 1.0));
        (var / self.n).map(f64::sqrt)
    }
}

// ---------------------------------------------------------------------------------------------
// Independent reference quadratures of the Phong lobe.
// ---------------------------------------------------------------------------------------------

/// `integral_0^1 g(v) dv` by composite Simpson in `tau` with `v = (1 - cos(pi tau)) / 2`, which
/// clusters nodes at both ends and turns `sqrt` end-point singularities of `g` into smooth ones.
fn clustered_simpson(g: impl Fn(f64) -> f64, intervals: usize) -> f64 {
    let h = 1.0 / intervals as f64;
    let term = |tau: f64| {
        let v = 0.5 * (1.0 - (PI * tau).cos());
        g(v.clamp(0.0, 1.0)) * 0.5 * PI * (PI * tau).sin()
    };
    let mut sum = term(0.0) + term(1.0);
    for i in 1..intervals {
        sum += if i % 2 == 1 { 4.0 } else { 2.0 } * term(i as f64 * h);
    }
    sum * h / 3.0
}

/// `u = cos(alpha)` for `v = (u / s)^(n+1)`, the substitution that flattens `(n+1) u^n` on
/// `[0, s]`.
fn u_of_v(v: f64, s: f64, n: f64) -> f64 {
    if v <= 0.0 {
        0.0
    } else {
        s * (v.ln() / (n + 1.0)).exp()
    }
}

/// Share of the normalised lobe `(n+1)/(2pi) cos^n(alpha)` around a mirror direction at
/// `cos(theta_r) = c >= 0` that lies above the surface.
///
/// With `u = cos(alpha)`, `cos(theta_i) = u c + sqrt(1-u^2) s cos(phi)` (`s = sin(theta_r)`), so
/// the share of azimuths above the surface is 1 for `u >= s` and `acos(-u c / (sqrt(1-u^2) s))/pi`
/// below; `P = (1 - s^(n+1)) + s^(n+1) integral_0^1 share(u(v)) dv`.
fn lobe_mass_above(c: f64, n: f64) -> f64 {
    let s = (1.0 - c * c).max(0.0).sqrt();
    if s == 0.0 {
        return 1.0;
    }
    let sn1 = ((n + 1.0) * s.ln()).exp();
    let share = |v: f64| {
        let u = u_of_v(v, s, n);
        let a = u * c;
        let b = (1.0 - u * u).max(0.0).sqrt() * s;
        if a >= b {
            1.0
        } else {
            (-a / b).clamp(-1.0, 1.0).acos() / PI
        }
    };
    (1.0 - sn1) + sn1 * clustered_simpson(share, 20_000)
}

/// Directional albedo of the unit-`Ks` Phong lobe, `integral (n+2)/(2pi) cos^n+(alpha) cos+(theta_i)
/// dw`, at `cos(theta_r) = c`: `c (1 - s^(n+2))` from `u >= s` (where the whole azimuth circle is
/// above the surface) plus `(n+2)/(2pi(n+1)) s^(n+1) integral_0^1 G(u(v)) dv`, with
/// `G(u) = integral_0^2pi max(0, a + b cos phi) dphi = 2 (a phi0 + b sin phi0)`,
/// `phi0 = acos(-a/b)`.
fn lobe_energy_ref(c: f64, n: f64) -> f64 {
    let s = (1.0 - c * c).max(0.0).sqrt();
    if s == 0.0 {
        return 1.0;
    }
    let sn1 = ((n + 1.0) * s.ln()).exp();
    let big_g = |v: f64| {
        let u = u_of_v(v, s, n);
        let a = u * c;
        let b = (1.0 - u * u).max(0.0).sqrt() * s;
        if a >= b {
            2.0 * PI * a
        } else {
            let phi0 = (-a / b).clamp(-1.0, 1.0).acos();
            2.0 * (a * phi0 + b * phi0.sin())
        }
    };
    c * (1.0 - sn1 * s)
        + (n + 2.0) / (2.0 * PI * (n + 1.0)) * sn1 * clustered_simpson(big_g, 20_000)
}

// ---------------------------------------------------------------------------------------------
// Chi-square survival function.
// ---------------------------------------------------------------------------------------------

/// `ln Gamma(a)` for `a` a positive integer or half-integer (all a chi-square test needs), exact
/// up to rounding: `Gamma(k) = (k-1)!`, `Gamma(k + 1/2) = sqrt(pi) prod_{i=1..k} (i - 1/2)`.
fn ln_gamma_half_integer(a: f64) -> f64 {
    let twice = (2.0 * a).round() as i64;
    assert!(twice >= 1 && (2.0 * a - twice as f64).abs() < 1e-12);
    if twice % 2 == 0 {
        (1..twice / 2).map(|i| (i as f64).ln()).sum()
    } else {
        0.5 * PI.ln() + (1..=twice / 2).map(|i| (i as f64 - 0.5).ln()).sum::<f64>()
    }
}

/// Regularised upper incomplete gamma `Q(a, x)` (series for `x < a + 1`, Lentz continued fraction
/// otherwise; Numerical Recipes 6.2), to about 1e-14.
fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let prefix = (-x + a * x.ln() - ln_gamma_half_integer(a)).exp();
    if x < a + 1.0 {
        let (mut ap, mut term, mut sum) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (1.0 - sum * prefix).max(0.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        prefix * h
    }
}

/// `P(X >= chi2)` for `X` chi-square distributed with `dof` degrees of freedom, computed exactly
/// as `Q(dof/2, chi2/2)` (no Wilson-Hilferty approximation).
fn chi2_survival(chi2: f64, dof: usize) -> f64 {
    gamma_q(dof as f64 / 2.0, chi2 / 2.0)
}

/// Pearson's statistic with pbrt's pooling: cells sorted by expected count, cells expecting
/// fewer than 5 (and cells expecting 0) pooled together, pooling continuing into larger cells
/// until the pool expects at least 5. Returns `(chi2, dof, p-value)`.
fn chi_square(observed: &[u64], expected: &[f64]) -> (f64, usize, f64) {
    const MIN_EXPECTED: f64 = 5.0;
    let mut order: Vec<usize> = (0..observed.len()).collect();
    order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let (mut pool_obs, mut pool_exp, mut pooled) = (0.0, 0.0, false);
    let (mut chi2, mut cells) = (0.0, 0usize);
    for i in order {
        let (o, e) = (observed[i] as f64, expected[i].max(0.0));
        if e < MIN_EXPECTED || (pooled && pool_exp < MIN_EXPECTED) {
            pool_obs += o;
            pool_exp += e;
            pooled = true;
        } else {
            chi2 += (o - e) * (o - e) / e;
            cells += 1;
        }
    }
    if pooled {
        if pool_exp > 0.0 {
            chi2 += (pool_obs - pool_exp) * (pool_obs - pool_exp) / pool_exp;
        } else if pool_obs > 0.0 {
            chi2 = f64::INFINITY;
        }
        cells += 1;
    }
    let dof = cells.saturating_sub(1).max(1);
    (chi2, dof, chi2_survival(chi2, dof))
}

#[test]
fn chi2_survival_function_is_exact() {
    // dof 2 and 4 have closed forms; 99.3341 is the median of chi-square with 100 dof.
    for x in [0.1, 1.0, 3.0, 10.0, 40.0] {
        let q2 = (-x / 2.0f64).exp();
        assert!((chi2_survival(x, 2) - q2).abs() < 1e-12 * q2.max(1e-3));
        let q4 = (-x / 2.0f64).exp() * (1.0 + x / 2.0);
        assert!((chi2_survival(x, 4) - q4).abs() < 1e-12 * q4.max(1e-3));
    }
    assert!((chi2_survival(99.3341, 100) - 0.5).abs() < 1e-5);
    // Upper 1e-3 critical value of chi-square with 10 dof is 29.5883.
    assert!((chi2_survival(29.5883, 10) - 1e-3).abs() < 1e-7);
    let (_, dof, p) = chi_square(&[100, 100, 100], &[100.0, 100.0, 100.0]);
    assert_eq!(dof, 2);
    assert!((p - 1.0).abs() < 1e-12);
}

#[test]
fn reference_quadratures_have_known_values() {
    for n in [1.0, 50.0, 1e4, 1e6] {
        assert!((lobe_mass_above(1.0, n) - 1.0).abs() < 1e-14);
        assert!((lobe_energy_ref(1.0, n) - 1.0).abs() < 1e-14);
    }
    // A lobe around a horizontal mirror direction is cut in half by the surface.
    for n in [1.0, 50.0, 1e4] {
        assert!((lobe_mass_above(0.0, n) - 0.5).abs() < 1e-9, "{n}");
    }
    // n = 1, theta_r = 90 degrees: (3/2pi) int_0^1 u (2 sqrt(1-u^2)) du = 1/pi.
    assert!((lobe_energy_ref(0.0, 1.0) - 1.0 / PI).abs() < 1e-9);
    // n = 0 is the uniform hemisphere around r: E = (2/2pi) * int cos+ over the overlap of two
    // hemispheres at angle theta_r, which is pi (1 + c) / 2, so E = (1 + c) / 2.
    for c in [0.0, 0.3, FRAC_1_SQRT_2, 0.95] {
        assert!(
            (lobe_energy_ref(c, 0.0) - 0.5 * (1.0 + c)).abs() < 1e-9,
            "{c}"
        );
        // The overlap of two hemispheres at angle theta has area 2 (pi - theta).
        let mass = 2.0 * (PI - c.acos()) / (2.0 * PI);
        assert!((lobe_mass_above(c, 0.0) - mass).abs() < 1e-9, "{c}");
    }
}

// ---------------------------------------------------------------------------------------------
// The test cases: Lambert and Phong at three incidences.
// ---------------------------------------------------------------------------------------------

const LAMBERT_KD: Vec3 = Vec3::new(0.725, 0.71, 0.68);
const EXPONENTS: [f32; 4] = [1.0, 50.0, 1e4, 1e6];
/// `cos(theta_o)`: normal incidence, 45 degrees, grazing.
const INCIDENCES: [(&str, f64); 3] = [("normal", 1.0), ("45deg", FRAC_1_SQRT_2), ("grazing", 0.02)];

/// One material seen from one direction.
struct Case {
    label: String,
    mat: Material,
    /// The normal handed to the material (the back side for every other case).
    n_arg: Vec3,
    wo: Vec3,
    /// Unit normal on the side of `wo`, f64.
    nf: DVec3,
    /// `wo` in f64, normalised.
    wo64: DVec3,
    /// Phong exponent; `None` for Lambert.
    exponent: Option<f64>,
    /// Probability of the diffuse lobe, as the material chooses it.
    pd: f64,
}

impl Case {
    fn cos_o(&self) -> f64 {
        self.nf.dot(self.wo64)
    }

    /// Mirror direction of `wo`, f64.
    fn r(&self) -> DVec3 {
        mirror(self.wo64, self.nf).normalize()
    }

    /// `P(sample is Some)` = integral of the returned pdf over the sphere (module docs).
    fn mass(&self) -> f64 {
        match self.exponent {
            None => 1.0,
            Some(n) => self.pd + (1.0 - self.pd) * lobe_mass_above(self.cos_o(), n),
        }
    }

    fn pdf(&self, w: DVec3) -> f64 {
        self.mat.pdf(self.n_arg, w.as_vec3(), self.wo) as f64
    }

    fn sample(&self, rng: &mut Rng) -> Option<BsdfSample> {
        let u = rng.uniform2();
        let u_lobe = rng.uniform();
        self.mat
            .sample(self.n_arg, self.wo, u, u_lobe, &mut Guards::default())
    }
}

fn geometric_normal() -> Vec3 {
    Vec3::new(0.3, -0.5, 0.8).normalize()
}

/// `wo` at `cos(theta) = c` from the unit normal `n`, azimuth fixed.
fn direction_at(n: DVec3, c: f64) -> Vec3 {
    let (t1, t2) = basis(n);
    let s = (1.0 - c * c).max(0.0).sqrt();
    let phi = 0.7f64;
    (c * n + s * (phi.cos() * t1 + phi.sin() * t2))
        .as_vec3()
        .normalize()
}

fn phong_configs() -> Vec<(Vec3, Vec3)> {
    vec![
        (Vec3::splat(0.3), Vec3::splat(0.4)),
        (Vec3::ZERO, Vec3::ONE),
    ]
}

fn cases() -> Vec<Case> {
    let ng = geometric_normal();
    let nf = unit64(ng);
    let mut mats: Vec<(String, Material)> = vec![(
        "lambert".into(),
        Material::Lambert(Lambert { kd: LAMBERT_KD }),
    )];
    for (kd, ks) in phong_configs() {
        for e in EXPONENTS {
            mats.push((
                format!("phong kd={} ks={} n={e:e}", kd.x, ks.x),
                Material::Phong(Phong {
                    kd,
                    ks,
                    exponent: e,
                }),
            ));
        }
    }
    let mut out = Vec::new();
    for (name, mat) in mats {
        for (iname, c) in INCIDENCES {
            let flip = out.len() % 2 == 1;
            let wo = direction_at(nf, c);
            let (exponent, pd) = match &mat {
                Material::Lambert(_) => (None, 1.0),
                Material::Phong(p) => (Some(p.exponent as f64), p.diffuse_probability() as f64),
                _ => unreachable!("only non-Dirac materials here"),
            };
            out.push(Case {
                label: format!("{name} {iname}{}", if flip { " (back side)" } else { "" }),
                mat: mat.clone(),
                n_arg: if flip { -ng } else { ng },
                wo,
                nf,
                wo64: unit64(wo),
                exponent,
                pd,
            });
        }
    }
    out
}

/// Panics listing every failure.
fn report(failures: Vec<String>) {
    assert!(
        failures.is_empty(),
        "{} failure(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// One shared pass of sample() per case.
// ---------------------------------------------------------------------------------------------

/// Samples drawn per case by the shared pass.
const N_SAMPLES: usize = 1 << 20;

/// What the shared pass records for one case.
struct CaseRun {
    case: Case,
    binning: Binning,
    /// Number of `Some` samples.
    some: u64,
    /// Moments of `weight`, `None` counting as 0.
    weight: Moments,
    /// Histogram over `binning`'s bins; the last entry counts `None`.
    hist: Vec<u64>,
    /// `Some` samples below the surface (must be 0).
    below: u64,
}

/// One pass of `N_SAMPLES` calls of `sample()` per case, computed once and shared by the tests
/// of the `Some` share, of `E[weight] = albedo` and of the chi-square fit. Each test is valid on
/// its own; sharing samples only correlates their outcomes, which the family-wise error bound
/// (a union bound) does not need to be independent.
fn shared_runs() -> &'static [CaseRun] {
    static RUNS: OnceLock<Vec<CaseRun>> = OnceLock::new();
    RUNS.get_or_init(|| {
        cases()
            .into_par_iter()
            .enumerate()
            .map(|(k, case)| {
                let binning = Binning::new(&case);
                let empty = || {
                    (
                        0u64,
                        Moments::default(),
                        vec![0u64; Binning::N_BINS + 1],
                        0u64,
                    )
                };
                let (some, weight, hist, below) =
                    par_chunks(21, k as u64, N_SAMPLES, |rng, count| {
                        let (mut some, mut m, mut h, mut below) = empty();
                        for _ in 0..count {
                            match case.sample(rng) {
                                None => {
                                    m.add(DVec3::ZERO);
                                    h[Binning::N_BINS] += 1;
                                }
                                Some(s) => {
                                    some += 1;
                                    m.add(s.weight.as_dvec3());
                                    if case.n_arg.dot(s.wi) * case.n_arg.dot(case.wo) <= 0.0 {
                                        below += 1;
                                    }
                                    h[binning.classify(unit64(s.wi))] += 1;
                                }
                            }
                        }
                        (some, m, h, below)
                    })
                    .into_iter()
                    .fold(empty(), |mut a, b| {
                        a.2.iter_mut().zip(b.2).for_each(|(x, y)| *x += y);
                        (a.0 + b.0, a.1.merge(b.1), a.2, a.3 + b.3)
                    });
                CaseRun {
                    case,
                    binning,
                    some,
                    weight,
                    hist,
                    below,
                }
            })
            .collect()
    })
}

// ---------------------------------------------------------------------------------------------
// 1a. The pdf integrates to the sampled mass.
// ---------------------------------------------------------------------------------------------

/// An importance-sampling proposal for integrating a case's pdf over the sphere, coded here
/// independently: uniform sphere + cosine around the normal + a Phong-like lobe around the
/// mirror direction with exponent `m = n/2` (wider than the material's, so `pdf / q` stays
/// bounded by about `2 / w_lobe`).
struct Proposal {
    nf: DVec3,
    t1: DVec3,
    t2: DVec3,
    r: DVec3,
    e1: DVec3,
    e2: DVec3,
    w_uni: f64,
    w_cos: f64,
    m: f64,
}

impl Proposal {
    fn new(case: &Case) -> Proposal {
        let (t1, t2) = basis(case.nf);
        let r = case.r();
        let (e1, e2) = basis(r);
        let w_uni = 0.05;
        let w_cos = match case.exponent {
            None => 1.0 - w_uni,
            Some(_) => (1.0 - w_uni) * case.pd,
        };
        Proposal {
            nf: case.nf,
            t1,
            t2,
            r,
            e1,
            e2,
            w_uni,
            w_cos,
            m: case.exponent.unwrap_or(0.0) * 0.5,
        }
    }

    fn w_lobe(&self) -> f64 {
        1.0 - self.w_uni - self.w_cos
    }

    fn sample(&self, rng: &mut Rng) -> DVec3 {
        let sel = rng.uniform_f64();
        let (u1, u2) = (rng.uniform_f64(), rng.uniform_f64());
        let phi = 2.0 * PI * u2;
        if sel < self.w_uni {
            let z = 1.0 - 2.0 * u1;
            let s = (1.0 - z * z).max(0.0).sqrt();
            DVec3::new(s * phi.cos(), s * phi.sin(), z)
        } else if sel < self.w_uni + self.w_cos {
            // Cosine-weighted: sin^2(theta) uniform.
            around(self.nf, self.t1, self.t2, 1.0 - (1.0 - u1).sqrt(), phi)
        } else {
            around(self.r, self.e1, self.e2, lobe_x(self.m, u1), phi)
        }
    }

    fn pdf(&self, w: DVec3) -> f64 {
        let lobe = if self.w_lobe() > 0.0 {
            (self.m + 1.0) / (2.0 * PI) * pow_one_minus(one_minus_cos(w, self.r), self.m)
        } else {
            0.0
        };
        self.w_uni / (4.0 * PI) + self.w_cos * self.nf.dot(w).max(0.0) / PI + self.w_lobe() * lobe
    }
}

#[test]
fn pdf_integrates_to_sampled_mass() {
    const N_IS: usize = 1 << 20;
    let failures: Vec<String> = shared_runs()
        .par_iter()
        .enumerate()
        .flat_map_iter(|(k, run)| {
            let case = &run.case;
            let mut fails = Vec::new();
            let mass = case.mass();
            // Importance-sampled integral of pdf() over the sphere.
            let q = Proposal::new(case);
            let est = par_chunks(11, k as u64, N_IS, |rng, count| {
                let mut m = Moments::default();
                for _ in 0..count {
                    let w = q.sample(rng);
                    m.add(DVec3::splat(case.pdf(w) / q.pdf(w)));
                }
                m
            })
            .into_iter()
            .fold(Moments::default(), Moments::merge);
            // pdf() is f32 (a few ulp per evaluation, not all of random sign): floor 1e-5.
            let (mean, se) = (est.mean().x, est.stderr().x);
            if (mean - mass).abs() > Z * se + 1e-5 {
                fails.push(format!(
                    "{}: integral of pdf = {mean:.6} +- {se:.2e}, expected mass {mass:.6}",
                    case.label
                ));
            }
            // Share of Some samples: binomial, standard error sqrt(M(1-M)/N); floor one sample
            // in N per standard error (M may be 1 to within 1e-80).
            let share = run.some as f64 / N_SAMPLES as f64;
            let se_b = (mass * (1.0 - mass) / N_SAMPLES as f64).sqrt();
            if (share - mass).abs() > Z * se_b + Z / N_SAMPLES as f64 {
                fails.push(format!(
                    "{}: share of Some samples {share:.6}, expected mass {mass:.6} (se {se_b:.1e})",
                    case.label
                ));
            }
            fails
        })
        .collect();
    report(failures);
}

// ---------------------------------------------------------------------------------------------
// 1b. E[f cos / pdf] = albedo.
// ---------------------------------------------------------------------------------------------

#[test]
fn sample_weight_mean_equals_albedo() {
    let failures: Vec<String> = shared_runs()
        .par_iter()
        .flat_map_iter(|run| {
            let (case, est) = (&run.case, &run.weight);
            let albedo = case.mat.albedo(case.n_arg, case.wo).as_dvec3();
            let (mean, se) = (est.mean(), est.stderr());
            // Floor 1e-5: albedo is f32 and lobe_energy is documented exact to about 1e-6.
            (0..3)
                .filter(|&i| (mean[i] - albedo[i]).abs() > Z * se[i] + 1e-5)
                .map(|i| {
                    format!(
                        "{} channel {i}: E[weight] = {:.6} +- {:.1e}, albedo {:.6}",
                        case.label, mean[i], se[i], albedo[i]
                    )
                })
                .collect::<Vec<_>>()
        })
        .collect();
    report(failures);
}

/// `albedo()` against the definition `Kd + Ks E(theta_o, n)` with `E` from the independent
/// quadrature above, at many incidences (deterministic).
#[test]
fn albedo_matches_definition() {
    let n = geometric_normal();
    let mut failures = Vec::new();
    for (kd, ks) in phong_configs() {
        for e in [1.0, 2.0, 10.0, 50.0, 1e3, 1e4, 1e5, 1e6] {
            let mat = Material::Phong(Phong {
                kd,
                ks,
                exponent: e,
            });
            for c in [1.0, 0.99, 0.9, FRAC_1_SQRT_2, 0.3, 0.1, 0.02, 1e-3] {
                let wo = direction_at(unit64(n), c);
                let c64 = unit64(n).dot(unit64(wo));
                let reference = kd.as_dvec3() + ks.as_dvec3() * lobe_energy_ref(c64, e as f64);
                for side in [n, -n] {
                    let got = mat.albedo(side, wo).as_dvec3();
                    // lobe_energy documents about 1e-6; the result is rounded to f32.
                    if (got - reference).abs().max_element() > 2e-6 {
                        failures.push(format!(
                            "kd {kd} ks {ks} n {e} cos {c}: albedo {got}, definition {reference}"
                        ));
                    }
                }
                let direct = Phong::lobe_energy(wo.dot(n), e);
                if (direct - lobe_energy_ref(c64, e as f64)).abs() > 2e-6 {
                    failures.push(format!("lobe_energy({c}, {e}) = {direct}"));
                }
            }
        }
    }
    let lambert = Material::Lambert(Lambert { kd: LAMBERT_KD });
    for c in [1.0, 0.5, 0.02] {
        assert_eq!(lambert.albedo(n, direction_at(unit64(n), c)), LAMBERT_KD);
    }
    report(failures);
}

// ---------------------------------------------------------------------------------------------
// 1c, 1d. eval against its definition, reciprocity, sample's own pdf and weight.
// ---------------------------------------------------------------------------------------------

/// The non-Dirac materials of the tests, with their `(kd, ks, exponent)`.
fn glossy_materials() -> Vec<(Material, DVec3, DVec3, Option<f64>)> {
    let mut v = vec![(
        Material::Lambert(Lambert { kd: LAMBERT_KD }),
        LAMBERT_KD.as_dvec3(),
        DVec3::ZERO,
        None,
    )];
    for (kd, ks) in phong_configs() {
        for e in EXPONENTS {
            v.push((
                Material::Phong(Phong {
                    kd,
                    ks,
                    exponent: e,
                }),
                kd.as_dvec3(),
                ks.as_dvec3(),
                Some(e as f64),
            ));
        }
    }
    v
}

/// Relative f32 rounding bound of `cos^n(alpha)` evaluated from f32 unit vectors at
/// `d = 1 - cos(alpha)`: the mirror vector and the chord `wi - r` carry about 8 ulp of absolute
/// error per component, so `d` is off by `8 eps sqrt(2d)`, plus `4 eps d` from the inputs'
/// lengths (f32 unit vectors are unit to about 2 ulp); `ln cos^n` changes by `n/(1-d)` times that.
fn cos_pow_rounding(n: f64, d: f64) -> f64 {
    if d >= 1.0 {
        return 0.0;
    }
    (8.0 * (2.0 * d).sqrt() + 4.0 * d) * EPS32 * n / (1.0 - d)
}

/// A random `(wi, wo)` pair: `wo` uniform; `wi` uniform (kind 0) or drawn from a lobe of
/// exponent `n` around the mirror of `wo` (kind 1, so sharp lobes are actually exercised).
fn random_pair(rng: &mut Rng, n_geom: DVec3, exponent: Option<f64>, kind: usize) -> (Vec3, Vec3) {
    let wo = random_dir(rng);
    let wi = match (kind, exponent) {
        (1, Some(e)) => {
            let r = mirror(wo, n_geom);
            let (e1, e2) = basis(r);
            let x = lobe_x(e, rng.uniform_f64());
            around(r, e1, e2, x, 2.0 * PI * rng.uniform_f64())
        }
        _ => random_dir(rng),
    };
    (wi.as_vec3().normalize(), wo.as_vec3().normalize())
}

#[test]
fn eval_and_pdf_match_definition() {
    const N: usize = 1 << 17;
    let ng = geometric_normal();
    let n64 = unit64(ng);
    let failures: Vec<String> = glossy_materials()
        .par_iter()
        .enumerate()
        .flat_map_iter(|(k, (mat, kd, ks, exponent))| {
            let pd = match mat {
                Material::Phong(p) => p.diffuse_probability() as f64,
                _ => 1.0,
            };
            let e = exponent.unwrap_or(0.0);
            par_chunks(31, k as u64, N, |rng, count| {
                let mut fails = Vec::new();
                for j in 0..count {
                    let (wi, wo) = random_pair(rng, n64, *exponent, j % 2);
                    let (wi64, wo64) = (unit64(wi), unit64(wo));
                    let (ci, co) = (n64.dot(wi64), n64.dot(wo64));
                    let same_side = ci * co > 0.0;
                    let d = one_minus_cos(wi64, mirror(wo64, n64));
                    let lobe = pow_one_minus(d, e);
                    let f_ref = if same_side {
                        *kd / PI + *ks * ((e + 2.0) / (2.0 * PI) * lobe)
                    } else {
                        DVec3::ZERO
                    };
                    let pdf_ref = if same_side {
                        pd * ci.abs() / PI + (1.0 - pd) * (e + 1.0) / (2.0 * PI) * lobe
                    } else {
                        0.0
                    };
                    // Near the horizon the side test itself is decided by rounding.
                    if ci.abs() < 1e-6 || co.abs() < 1e-6 {
                        continue;
                    }
                    let tol = 1e-5 + cos_pow_rounding(e, d);
                    // The diffuse pdf uses the f32 cosine, off by a few ulp absolute.
                    let pdf_abs = 4.0 * EPS32 * pd / PI + 1e-35;
                    let f = mat.eval(ng, wi, wo).as_dvec3();
                    if ((f - f_ref).abs() - (tol * f_ref + 1e-35)).max_element() > 0.0 {
                        fails.push(format!(
                            "{mat:?}: eval({wi}, {wo}) = {f}, definition {f_ref}"
                        ));
                    }
                    let p = mat.pdf(ng, wi, wo) as f64;
                    if (p - pdf_ref).abs() > tol * pdf_ref + pdf_abs {
                        fails.push(format!(
                            "{mat:?}: pdf({wi}, {wo}) = {p}, definition {pdf_ref}"
                        ));
                    }
                }
                fails
            })
            .into_iter()
            .flatten()
            .take(5)
        })
        .collect();
    report(failures);
}

#[test]
fn eval_is_reciprocal() {
    const N: usize = 1 << 17;
    let ng = geometric_normal();
    let n64 = unit64(ng);
    let failures: Vec<String> = glossy_materials()
        .par_iter()
        .enumerate()
        .flat_map_iter(|(k, (mat, _, _, exponent))| {
            let e = exponent.unwrap_or(0.0);
            par_chunks(41, k as u64, N, |rng, count| {
                let mut fails = Vec::new();
                for j in 0..count {
                    let (wi, wo) = random_pair(rng, n64, *exponent, j % 2);
                    let d = one_minus_cos(unit64(wi), mirror(unit64(wo), n64));
                    let a = mat.eval(ng, wi, wo).as_dvec3();
                    let b = mat.eval(ng, wo, wi).as_dvec3();
                    // 1e-5 relative, plus the rounding bound of both evaluations.
                    let tol = 1e-5 + 2.0 * cos_pow_rounding(e, d);
                    if ((a - b).abs() - (tol * a.max(b) + 1e-35)).max_element() > 0.0 {
                        fails.push(format!("{mat:?}: eval({wi}, {wo}) = {a}, swapped {b}"));
                    }
                }
                fails
            })
            .into_iter()
            .flatten()
            .take(5)
        })
        .collect();
    report(failures);
}

#[test]
fn sample_reports_its_pdf_and_weight() {
    const N: usize = 1 << 17;
    let failures: Vec<String> = cases()
        .par_iter()
        .enumerate()
        .flat_map_iter(|(k, case)| {
            par_chunks(51, k as u64, N, |rng, count| {
                let mut fails = Vec::new();
                for _ in 0..count {
                    let Some(s) = case.sample(rng) else { continue };
                    let pdf = case.mat.pdf(case.n_arg, s.wi, case.wo);
                    let f = case.mat.eval(case.n_arg, s.wi, case.wo);
                    let cos_i = case.n_arg.dot(s.wi).abs();
                    let weight = f * cos_i / pdf;
                    let front = case.nf.dot(s.wi.as_dvec3());
                    // The reported pdf may use the cosine before the rotation to world space,
                    // pdf() the one after: a few ulp absolute in the cosine.
                    let pdf_abs = 4.0 * f32::EPSILON * case.pd as f32 / std::f32::consts::PI;
                    let ok = !s.dirac
                        && (s.wi.length() - 1.0).abs() < 1e-5
                        && front > 0.0
                        && s.pdf > 0.0
                        && (s.pdf - pdf).abs() <= 1e-6 * pdf + pdf_abs
                        && ((s.weight - weight).abs() - 1e-5 * weight).max_element() <= 0.0;
                    if !ok {
                        fails.push(format!(
                            "{}: sample {s:?}, but pdf() {pdf}, eval*cos/pdf {weight}",
                            case.label
                        ));
                    }
                }
                fails
            })
            .into_iter()
            .flatten()
            .take(5)
        })
        .collect();
    report(failures);
}

#[test]
fn materials_are_two_sided() {
    let ng = geometric_normal();
    let mut mats: Vec<Material> = glossy_materials().into_iter().map(|m| m.0).collect();
    mats.push(Material::Mirror(Mirror {
        ks: Vec3::new(0.9, 0.5, 0.2),
    }));
    let mut rng = Rng::new(61, 0, 0, Purpose::Test);
    for mat in &mats {
        for i in 0..20_000 {
            let wi = uniform_sphere(rng.uniform2());
            let wo = uniform_sphere(rng.uniform2());
            let (u, u_lobe) = (rng.uniform2(), rng.uniform());
            assert_eq!(mat.eval(ng, wi, wo), mat.eval(-ng, wi, wo), "{mat:?}");
            assert_eq!(mat.pdf(ng, wi, wo), mat.pdf(-ng, wi, wo), "{mat:?}");
            // Phong's albedo runs a 2049-node quadrature per call: check a subset.
            if i % 100 == 0 {
                assert_eq!(mat.albedo(ng, wo), mat.albedo(-ng, wo), "{mat:?}");
            }
            let a = mat.sample(ng, wo, u, u_lobe, &mut Guards::default());
            let b = mat.sample(-ng, wo, u, u_lobe, &mut Guards::default());
            match (a, b) {
                (None, None) => {}
                (Some(a), Some(b)) => {
                    assert!((a.wi - b.wi).length() < 1e-6, "{mat:?}: {a:?} {b:?}");
                    assert!(
                        (a.weight - b.weight).abs().max_element() <= 1e-6 * a.weight.max_element()
                    );
                    assert!(
                        (a.pdf - b.pdf).abs() <= 1e-6 * a.pdf,
                        "{mat:?}: {a:?} {b:?}"
                    );
                    // The sampled direction is on the side of wo.
                    assert!(a.wi.dot(ng) * wo.dot(ng) > 0.0, "{mat:?}: {a:?} from {wo}");
                }
                _ => panic!("{mat:?}: sample differs between sides: {a:?} {b:?}"),
            }
            if wi.dot(ng) * wo.dot(ng) < 0.0 {
                assert_eq!(mat.eval(ng, wi, wo), Vec3::ZERO, "{mat:?}: transmits");
                assert_eq!(mat.pdf(ng, wi, wo), 0.0, "{mat:?}: pdf below the surface");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Chi-square goodness of fit of sample() against pdf().
// ---------------------------------------------------------------------------------------------

/// Bins of the cap around the mirror direction: in `x = 1 - cos(alpha)` and in azimuth.
const CAP_X: usize = 16;
const CAP_PHI: usize = 16;
/// Bins of the hemisphere around the front normal outside the cap: in `cos(theta)`, azimuth.
const HEM_C: usize = 16;
const HEM_PHI: usize = 16;
/// Depth down to which cells near a discontinuity (horizon, cap rim) are always split.
const FLAG_DEPTH: u32 = 7;
/// Depth limit of the error-driven refinement.
const MAX_DEPTH: u32 = 10;

/// The partition of the sphere used by the chi-square test of one case:
/// - a cap of half-angle `acos(1 - x_max)` around the mirror direction `r` (Phong only) with
///   `x_max = min(1, 30/(n+1))`, which holds all but `(1-x_max)^(n+1) <= e^-30` of the lobe,
///   binned in `x` with edges at equal lobe mass and in azimuth around `r`;
/// - the rest of the front hemisphere, binned in `cos(theta)` and azimuth around the normal;
/// - `None` samples.
///
/// Directions below the surface are not a bin: `sample` must never return one.
struct Binning {
    nf: DVec3,
    t1: DVec3,
    t2: DVec3,
    cap: Option<Cap>,
}

struct Cap {
    r: DVec3,
    e1: DVec3,
    e2: DVec3,
    x_max: f64,
    edges: Vec<f64>,
}

impl Binning {
    fn new(case: &Case) -> Binning {
        let (t1, t2) = basis(case.nf);
        let cap = case.exponent.map(|n| {
            let r = case.r();
            let (e1, e2) = basis(r);
            let x_max = (30.0 / (n + 1.0)).min(1.0);
            let z = -((n + 1.0) * (-x_max).ln_1p()).exp_m1();
            let mut edges: Vec<f64> = (0..=CAP_X)
                .map(|k| lobe_x(n, k as f64 / CAP_X as f64 * z))
                .collect();
            edges[0] = 0.0;
            edges[CAP_X] = x_max;
            Cap {
                r,
                e1,
                e2,
                x_max,
                edges,
            }
        });
        Binning {
            nf: case.nf,
            t1,
            t2,
            cap,
        }
    }

    const N_CAP: usize = CAP_X * CAP_PHI;
    const N_BINS: usize = Self::N_CAP + HEM_C * HEM_PHI;

    fn phi_bin(y: f64, x: f64, k: usize) -> usize {
        let phi = y.atan2(x).rem_euclid(2.0 * PI);
        ((phi / (2.0 * PI) * k as f64) as usize).min(k - 1)
    }

    /// The bin of a direction on the front side.
    fn classify(&self, w: DVec3) -> usize {
        if let Some(cap) = &self.cap {
            let x = one_minus_cos(w, cap.r);
            if x < cap.x_max {
                let i = cap.edges.partition_point(|&e| e <= x).clamp(1, CAP_X) - 1;
                let j = Self::phi_bin(w.dot(cap.e2), w.dot(cap.e1), CAP_PHI);
                return i * CAP_PHI + j;
            }
        }
        let c = self.nf.dot(w).clamp(0.0, 1.0);
        let i = ((c * HEM_C as f64) as usize).min(HEM_C - 1);
        let j = Self::phi_bin(w.dot(self.t2), w.dot(self.t1), HEM_PHI);
        Self::N_CAP + i * HEM_PHI + j
    }

    /// Probability of every bin: the case's pdf integrated over it. Returns the probabilities
    /// and a bound on their total integration error.
    fn probabilities(&self, case: &Case) -> (Vec<f64>, f64) {
        let tau = 2.0 * PI;
        let mut cells: Vec<(usize, [f64; 4])> = Vec::new();
        if let Some(cap) = &self.cap {
            for i in 0..CAP_X {
                for j in 0..CAP_PHI {
                    let (p0, p1) = (
                        tau * j as f64 / CAP_PHI as f64,
                        tau * (j + 1) as f64 / CAP_PHI as f64,
                    );
                    cells.push((i * CAP_PHI + j, [cap.edges[i], cap.edges[i + 1], p0, p1]));
                }
            }
        }
        for i in 0..HEM_C {
            for j in 0..HEM_PHI {
                let (c0, c1) = (i as f64 / HEM_C as f64, (i + 1) as f64 / HEM_C as f64);
                let (p0, p1) = (
                    tau * j as f64 / HEM_PHI as f64,
                    tau * (j + 1) as f64 / HEM_PHI as f64,
                );
                cells.push((Self::N_CAP + i * HEM_PHI + j, [c0, c1, p0, p1]));
            }
        }
        let results: Vec<(usize, f64, f64)> = cells
            .par_iter()
            .map(|&(bin, rect)| {
                let (v, err) = if bin < Self::N_CAP {
                    let cap = self.cap.as_ref().expect("cap bins exist only with a cap");
                    let dir = |x: f64, phi: f64| around(cap.r, cap.e1, cap.e2, x, phi);
                    // The horizon (pdf drops to 0) is the discontinuity inside cap cells.
                    let dist = |w: DVec3| self.nf.dot(w).abs().min(1.0).asin();
                    integrate(&|x, phi| case.pdf(dir(x, phi)), &dir, &dist, rect)
                } else {
                    let dir = |c: f64, phi: f64| around(self.nf, self.t1, self.t2, 1.0 - c, phi);
                    match &self.cap {
                        None => {
                            let none = |_: DVec3| f64::INFINITY;
                            integrate(&|c, phi| case.pdf(dir(c, phi)), &dir, &none, rect)
                        }
                        Some(cap) => {
                            let alpha_max = (1.0 - cap.x_max).acos();
                            let f = |c: f64, phi: f64| {
                                let w = dir(c, phi);
                                if one_minus_cos(w, cap.r) < cap.x_max {
                                    0.0
                                } else {
                                    case.pdf(w)
                                }
                            };
                            // The rim of the cap is the discontinuity inside hemisphere cells.
                            let dist = |w: DVec3| (angle(w, cap.r) - alpha_max).abs();
                            integrate(&f, &dir, &dist, rect)
                        }
                    }
                };
                (bin, v, err)
            })
            .collect();
        let mut probs = vec![0.0; Self::N_BINS];
        let mut err = 0.0;
        for (bin, v, e) in results {
            probs[bin] += v;
            err += e;
        }
        (probs, err)
    }
}

/// 4-point Gauss-Legendre nodes and weights on [-1, 1].
const GL_X: [f64; 4] = [
    -0.861_136_311_594_052_6,
    -0.339_981_043_584_856_3,
    0.339_981_043_584_856_3,
    0.861_136_311_594_052_6,
];
const GL_W: [f64; 4] = [
    0.347_854_845_137_453_9,
    0.652_145_154_862_546_1,
    0.652_145_154_862_546_1,
    0.347_854_845_137_453_9,
];

fn gauss_legendre(f: &dyn Fn(f64, f64) -> f64, [u0, u1, v0, v1]: [f64; 4]) -> f64 {
    let (hu, hv) = (0.5 * (u1 - u0), 0.5 * (v1 - v0));
    let (cu, cv) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
    let mut sum = 0.0;
    for (xa, wa) in GL_X.iter().zip(GL_W) {
        for (xb, wb) in GL_X.iter().zip(GL_W) {
            sum += wa * wb * f(cu + hu * xa, cv + hv * xb);
        }
    }
    sum * hu * hv
}

/// Integrates `f` over the parameter rectangle (the parametrisations used have Jacobian 1 with
/// respect to solid angle). A cell is split into four while the 4x4 Gauss-Legendre estimate of
/// the cell and the sum over its children differ by more than `1e-9 + 1e-5 |value|` (down to
/// `MAX_DEPTH`), and always, down to `FLAG_DEPTH`, when a discontinuity may cross it: `dist(w)`
/// is the angular distance from `w` to the discontinuity, compared with 1.5 times the angular
/// radius of the cell. Returns the value and an error bound: the sum of `|fine - coarse|` over
/// accepted cells, plus the whole value of cells that still straddle a discontinuity.
fn integrate(
    f: &dyn Fn(f64, f64) -> f64,
    dir: &dyn Fn(f64, f64) -> DVec3,
    dist: &dyn Fn(DVec3) -> f64,
    rect: [f64; 4],
) -> (f64, f64) {
    fn children([u0, u1, v0, v1]: [f64; 4]) -> [[f64; 4]; 4] {
        let (um, vm) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
        [
            [u0, um, v0, vm],
            [um, u1, v0, vm],
            [u0, um, vm, v1],
            [um, u1, vm, v1],
        ]
    }
    fn straddles(
        dir: &dyn Fn(f64, f64) -> DVec3,
        dist: &dyn Fn(DVec3) -> f64,
        [u0, u1, v0, v1]: [f64; 4],
    ) -> bool {
        let (um, vm) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
        let c = dir(um, vm);
        let radius = [u0, um, u1]
            .iter()
            .flat_map(|&u| [v0, vm, v1].map(|v| (u, v)))
            .map(|(u, v)| angle(c, dir(u, v)))
            .fold(0.0, f64::max);
        dist(c) <= 1.5 * radius
    }
    #[allow(clippy::too_many_arguments)]
    fn rec(
        f: &dyn Fn(f64, f64) -> f64,
        dir: &dyn Fn(f64, f64) -> DVec3,
        dist: &dyn Fn(DVec3) -> f64,
        rect: [f64; 4],
        coarse: f64,
        depth: u32,
    ) -> (f64, f64) {
        let kids = children(rect);
        let parts = kids.map(|k| gauss_legendre(f, k));
        let fine: f64 = parts.iter().sum();
        let err = (fine - coarse).abs();
        let flagged = straddles(dir, dist, rect);
        // Cells on a discontinuity would not converge: they stop at FLAG_DEPTH and count whole
        // in the error bound.
        let refine = if flagged {
            depth < FLAG_DEPTH
        } else {
            err > 1e-9 + 1e-5 * fine.abs() && depth < MAX_DEPTH
        };
        if refine {
            kids.iter()
                .zip(parts)
                .map(|(&k, p)| rec(f, dir, dist, k, p, depth + 1))
                .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
        } else if flagged {
            (fine, err + fine.abs())
        } else {
            (fine, err)
        }
    }
    rec(f, dir, dist, rect, gauss_legendre(f, rect), 0)
}

#[test]
fn chi_square_sample_matches_pdf() {
    let runs = shared_runs();
    // Sidak: family-wise significance 1e-3 over all cases.
    let alpha = 1.0 - (1.0 - 1e-3f64).powf(1.0 / runs.len() as f64);
    let failures: Vec<String> = runs
        .par_iter()
        .flat_map_iter(|run| {
            let (case, binning) = (&run.case, &run.binning);
            let mut fails = Vec::new();
            let (probs, int_err) = binning.probabilities(case);
            let mass = case.mass();
            // The integral of pdf over the partition is the mass M (module docs), up to the
            // integration error bound and f32 rounding of pdf().
            let total: f64 = probs.iter().sum();
            if (total - mass).abs() > int_err + 1e-5 * mass {
                fails.push(format!(
                    "{}: pdf integrates to {total:.7} (error bound {int_err:.1e}), mass {mass:.7}",
                    case.label
                ));
            }
            if run.below > 0 {
                fails.push(format!(
                    "{}: {} samples below the surface",
                    case.label, run.below
                ));
            }
            let observed = &run.hist;
            const N: usize = N_SAMPLES;
            let mut expected: Vec<f64> = probs.iter().map(|p| p * N as f64).collect();
            expected.push((1.0 - mass) * N as f64);
            let (chi2, dof, p) = chi_square(observed, &expected);
            if p.is_nan() || p < alpha {
                fails.push(format!(
                    "{}: chi2 = {chi2:.1} with {dof} dof, p = {p:.2e} < {alpha:.1e}",
                    case.label
                ));
            }
            fails
        })
        .collect();
    report(failures);
}

// ---------------------------------------------------------------------------------------------
// 3. Mirror and dielectric.
// ---------------------------------------------------------------------------------------------

#[test]
fn mirror_reflects_about_the_normal_with_weight_ks() {
    let ks = Vec3::new(0.9, 0.6, 0.3);
    let mat = Material::Mirror(Mirror { ks });
    assert!(mat.is_dirac());
    let mut rng = Rng::new(81, 0, 0, Purpose::Test);
    for _ in 0..10_000 {
        let n = uniform_sphere(rng.uniform2());
        let wo = uniform_sphere(rng.uniform2());
        let (u, u_lobe) = (rng.uniform2(), rng.uniform());
        let s = mat
            .sample(n, wo, u, u_lobe, &mut Guards::default())
            .expect("a mirror always reflects");
        let expected = mirror(unit64(wo), unit64(n));
        assert!(
            (s.wi.as_dvec3() - expected).length() < 1e-5,
            "{s:?} vs {expected}"
        );
        assert!(s.dirac && s.pdf == 1.0, "{s:?}");
        assert_eq!(s.weight, ks);
        assert_eq!(mat.eval(n, s.wi, wo), Vec3::ZERO);
        assert_eq!(mat.pdf(n, s.wi, wo), 0.0);
        assert_eq!(mat.albedo(n, wo), ks);
    }
}

/// Unpolarised Fresnel reflectance from index `eta_i` into `eta_t` at `cos_i`, f64.
fn fresnel_ref(cos_i: f64, eta_i: f64, eta_t: f64) -> f64 {
    let sin_t = eta_i / eta_t * (1.0 - cos_i * cos_i).max(0.0).sqrt();
    if sin_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin_t * sin_t).sqrt();
    let rs = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    let rp = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    0.5 * (rs * rs + rp * rp)
}

const IOR: f32 = 1.5;
/// The largest f32 below 1: the last `u_lobe` that `Rng::uniform` can return.
const U_MAX: f32 = 1.0 - 1.0 / 16_777_216.0;

/// `wo` at `theta` degrees from the normal, outside (`inside = false`, on the side of `n`) or
/// inside; returns `(wo, eta_i, eta_t)`.
fn glass_setup(n: DVec3, theta_deg: f64, inside: bool) -> (Vec3, f64, f64) {
    let side = if inside { -n } else { n };
    let wo = direction_at(side, theta_deg.to_radians().cos());
    if inside {
        (wo, IOR as f64, 1.0)
    } else {
        (wo, 1.0, IOR as f64)
    }
}

#[test]
fn dielectric_fresnel_at_normal_incidence() {
    let ng = geometric_normal();
    let glass = Material::Dielectric(Dielectric { ior: IOR });
    assert!(glass.is_dirac());
    // ((1.5 - 1) / (1.5 + 1))^2 = 0.04 from both sides.
    for wo in [ng, -ng] {
        let r = glass
            .sample(ng, wo, Vec2::ZERO, 0.0, &mut Guards::default())
            .expect("reflection");
        assert!((r.pdf - 0.04).abs() < 1e-6, "{r:?}");
        assert!((r.wi - wo).length() < 1e-6, "{r:?}");
        assert!(glass
            .sample(ng, wo, Vec2::ZERO, 0.0399, &mut Guards::default())
            .is_some_and(|s| (s.wi - wo).length() < 1e-6));
        let t = glass
            .sample(ng, wo, Vec2::ZERO, 0.0401, &mut Guards::default())
            .expect("refraction");
        assert!((t.wi + wo).length() < 1e-6, "straight through: {t:?}");
        assert!((t.pdf - 0.96).abs() < 1e-6, "{t:?}");
    }
}

#[test]
fn dielectric_probabilities_sum_to_one_and_match_fresnel() {
    let ng = geometric_normal();
    let n64 = unit64(ng);
    let glass = Material::Dielectric(Dielectric { ior: IOR });
    for inside in [false, true] {
        for theta in [0.0, 10.0, 30.0, 41.0, 45.0, 60.0, 80.0, 89.0] {
            let (wo, eta_i, eta_t) = glass_setup(n64, theta, inside);
            let cos_i = n64.dot(unit64(wo)).abs();
            let f_ref = fresnel_ref(cos_i, eta_i, eta_t);
            let r = glass
                .sample(ng, wo, Vec2::ZERO, 0.0, &mut Guards::default())
                .expect("reflection");
            let t = glass
                .sample(ng, wo, Vec2::ZERO, U_MAX, &mut Guards::default())
                .expect("a sample");
            let label = format!("theta {theta} inside {inside}");
            assert!(
                (r.pdf as f64 - f_ref).abs() < 1e-5,
                "{label}: {r:?} vs F {f_ref}"
            );
            assert!(
                (r.wi.as_dvec3() - mirror(unit64(wo), n64)).length() < 1e-5,
                "{label}: {r:?}"
            );
            assert!(r.dirac && t.dirac);
            let reflected_again = t.wi.dot(ng) * wo.dot(ng) > 0.0;
            if f_ref < 1.0 {
                assert!(!reflected_again, "{label}: {t:?}");
                assert!(
                    (r.pdf + t.pdf - 1.0).abs() < 1e-6,
                    "{label}: {} + {}",
                    r.pdf,
                    t.pdf
                );
                // The branch switches exactly at u_lobe = F.
                let below = glass
                    .sample(ng, wo, Vec2::ZERO, r.pdf * 0.999, &mut Guards::default())
                    .expect("sample");
                assert!(below.wi.dot(ng) * wo.dot(ng) > 0.0, "{label}");
                if r.pdf * 1.001 < 1.0 {
                    let above = glass
                        .sample(ng, wo, Vec2::ZERO, r.pdf * 1.001, &mut Guards::default())
                        .expect("sample");
                    assert!(above.wi.dot(ng) * wo.dot(ng) < 0.0, "{label}");
                }
            } else {
                assert!(reflected_again && t.pdf == 1.0, "{label}: {t:?}");
            }
        }
    }
}

#[test]
fn dielectric_total_internal_reflection() {
    let ng = geometric_normal();
    let n64 = unit64(ng);
    let glass = Material::Dielectric(Dielectric { ior: IOR });
    let critical = (1.0 / IOR as f64).asin().to_degrees();
    for theta in [critical + 0.5, 50.0, 60.0, 75.0, 89.5] {
        let (wo, _, _) = glass_setup(n64, theta, true);
        for k in 0..=1000 {
            let u_lobe = (k as f32 / 1000.0).min(U_MAX);
            let s = glass
                .sample(ng, wo, Vec2::ZERO, u_lobe, &mut Guards::default())
                .expect("reflection");
            assert!(
                s.pdf == 1.0 && s.weight == Vec3::ONE,
                "theta {theta}: {s:?}"
            );
            assert!(
                (s.wi.as_dvec3() - mirror(unit64(wo), n64)).length() < 1e-5,
                "{s:?}"
            );
        }
    }
    // Just below the critical angle light gets out.
    let (wo, _, _) = glass_setup(n64, critical - 0.5, true);
    let s = glass
        .sample(ng, wo, Vec2::ZERO, U_MAX, &mut Guards::default())
        .expect("refraction");
    assert!(s.wi.dot(ng) > 0.0 && s.pdf > 0.0 && s.pdf < 1.0, "{s:?}");
}

#[test]
fn dielectric_refraction_obeys_snell() {
    let ng = geometric_normal();
    let n64 = unit64(ng);
    let glass = Material::Dielectric(Dielectric { ior: IOR });
    let critical = (1.0 / IOR as f64).asin().to_degrees();
    for inside in [false, true] {
        for theta in [5.0, 20.0, 35.0, 41.0, 60.0, 85.0] {
            if inside && theta >= critical {
                continue;
            }
            let (wo, eta_i, eta_t) = glass_setup(n64, theta, inside);
            let s = glass
                .sample(ng, wo, Vec2::ZERO, U_MAX, &mut Guards::default())
                .expect("refraction");
            let (wo64, wi64) = (unit64(wo), s.wi.as_dvec3());
            let label = format!("theta {theta} inside {inside}: {s:?}");
            assert!((wi64.length() - 1.0).abs() < 1e-5, "{label}");
            assert!(
                n64.dot(wo64) * n64.dot(wi64) < 0.0,
                "{label}: not transmitted"
            );
            let sin_i = n64.cross(wo64).length();
            let sin_t = n64.cross(wi64).length();
            assert!(
                (eta_i * sin_i - eta_t * sin_t).abs() < 1e-5,
                "{label}: Snell"
            );
            // In the plane of incidence, continuing to the other side of the normal.
            assert!(
                n64.cross(wo64).dot(wi64).abs() < 1e-5,
                "{label}: out of plane"
            );
            let tangent = |w: DVec3| w - n64.dot(w) * n64;
            assert!(
                tangent(wo64).dot(tangent(wi64)) < 0.0,
                "{label}: bent backwards"
            );
            // Reversibility: seen from wi, the refracted direction is wo again.
            let back = glass
                .sample(ng, s.wi, Vec2::ZERO, U_MAX, &mut Guards::default())
                .expect("refraction back");
            assert!((back.wi - wo).length() < 1e-4, "{label}: back {back:?}");
        }
    }
}

#[test]
fn dielectric_expected_weight_is_one() {
    const N: usize = 1 << 18;
    let ng = geometric_normal();
    let n64 = unit64(ng);
    let glass = Material::Dielectric(Dielectric { ior: IOR });
    let mut failures = Vec::new();
    for inside in [false, true] {
        for theta in [0.0, 30.0, 60.0, 85.0] {
            let (wo, eta_i, eta_t) = glass_setup(n64, theta, inside);
            let f_ref = fresnel_ref(n64.dot(unit64(wo)).abs(), eta_i, eta_t);
            let pass = (theta as u64) * 2 + inside as u64;
            let (total, reflected) = par_chunks(91, pass, N, |rng, count| {
                let (mut t, mut r) = (Moments::default(), Moments::default());
                for _ in 0..count {
                    let s = glass
                        .sample(
                            ng,
                            wo,
                            rng.uniform2(),
                            rng.uniform(),
                            &mut Guards::default(),
                        )
                        .expect("glass always scatters");
                    let w = s.weight.as_dvec3();
                    t.add(w);
                    let refl = s.wi.dot(ng) * wo.dot(ng) > 0.0;
                    r.add(if refl { w } else { DVec3::ZERO });
                }
                (t, r)
            })
            .into_iter()
            .fold((Moments::default(), Moments::default()), |a, b| {
                (a.0.merge(b.0), a.1.merge(b.1))
            });
            // Energy: E[weight] = 1 (no absorption, no eta^2 scaling by design).
            let (m, se) = (total.mean(), total.stderr());
            if ((m - DVec3::ONE).abs() - (Z * se + DVec3::splat(1e-6))).max_element() > 0.0 {
                failures.push(format!(
                    "theta {theta} inside {inside}: E[weight] = {m} +- {se}"
                ));
            }
            // The reflected share of energy is Fresnel's F (binomial standard error).
            let r = reflected.mean().x;
            let se_r = (f_ref * (1.0 - f_ref) / N as f64).sqrt();
            if (r - f_ref).abs() > Z * se_r + 1e-5 {
                failures.push(format!(
                    "theta {theta} inside {inside}: reflected {r}, F {f_ref}"
                ));
            }
        }
    }
    report(failures);
}

// ---------------------------------------------------------------------------------------------
// 4. Russian-roulette continuation.
// ---------------------------------------------------------------------------------------------

#[test]
fn continuation_is_max_channel_albedo() {
    let n = geometric_normal();
    let mut rng = Rng::new(101, 0, 0, Purpose::Test);
    let check = |mat: Material, expected: f32| {
        let q = mat.continuation();
        assert!((0.0..=1.0).contains(&q), "{mat:?}: {q}");
        assert!((q - expected).abs() <= 1e-7, "{mat:?}: {q} vs {expected}");
        if !mat.is_dirac() {
            // "the largest albedo over channels at normal incidence"
            let a = mat.albedo(n, n).max_element();
            assert!((q - a).abs() <= 2e-6, "{mat:?}: {q} vs albedo {a}");
        }
    };
    // Channels peak in different places: max(Kd + Ks) = 0.5, not max Kd + max Ks = 1.
    check(
        Material::Phong(Phong {
            kd: Vec3::new(0.5, 0.0, 0.0),
            ks: Vec3::new(0.0, 0.5, 0.3),
            exponent: 20.0,
        }),
        0.5,
    );
    check(Material::Lambert(Lambert { kd: LAMBERT_KD }), 0.725);
    check(Material::Lambert(Lambert { kd: Vec3::ZERO }), 0.0);
    check(Material::Dielectric(Dielectric { ior: IOR }), 1.0);
    for _ in 0..1000 {
        let kd = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform());
        let ks = (Vec3::ONE - kd) * Vec3::new(rng.uniform(), rng.uniform(), rng.uniform());
        let e = 10f32.powf(6.0 * rng.uniform());
        check(Material::Lambert(Lambert { kd }), kd.max_element());
        check(
            Material::Phong(Phong {
                kd,
                ks,
                exponent: e,
            }),
            (kd + ks).max_element(),
        );
        check(Material::Mirror(Mirror { ks }), ks.max_element());
    }
    for m in glossy_materials() {
        assert!(!m.0.is_dirac());
    }
}
