//! The path-ratio terms of full-path weighting (docs/design.md section 6.2), updated by a recurrence
//! along each light path, in the manner of SmallVCM's MIS state.
//!
//! For the VPL `y = z_k` ending the shooting path `z0 ... zk`,
//!
//! `r_y(x) = P_g / P_s = t_k * [ prod_{j=2..k} t_{j-1} / s_j ] * E / s_1`
//!
//! with `s_1 = pdf_e(z0->z1) J(z0->z1)`, `s_j = q(z_{j-1}) pdf_fwd(z_{j-1}) J(z_{j-1}->z_j)`,
//! `t_{j-1} = qg(z_j) pdf_rev(z_j) J(z_j->z_{j-1})`, `t_k = pdf_x(w_x zk | wo) J(x->zk)` and the
//! gathering walk's end term `E` (divided by `pL(z0)`, which cancels). `qg` is the gathering
//! walk's continuation probability, which depends on the gathering model (section 6.3). The
//! `1/d^2` of every inner segment cancels in `t_{j-1}/s_j`; only the ends carry distances.
//!
//! [`PathRatio`] keeps the product of every factor known so far; the one factor that depends on
//! `x` besides `t_k` (the reverse pdf at `zk`, towards `z_{k-1}` given the direction to `x`) is
//! left to the gather loop when the VPL's material is glossy and folded in here otherwise.

use crate::options::GatherModel;

impl GatherModel {
    /// `qg(z)`: the gathering walk's continuation probability at a vertex with roulette
    /// probability `q` and light visibility `v`.
    #[inline]
    pub fn continuation(self, q: f64, v: f64) -> f64 {
        match self {
            GatherModel::RrConnect => q,
            GatherModel::ContinueOccluded => q + (1.0 - q) * (1.0 - v),
            GatherModel::NoRr => 1.0,
        }
    }

    /// Whether the last factor of `r_y` at a VPL of bounce `k` needs `pdf_rev(zk)`: the segment
    /// factors of bounces `k >= 2` do, and the end term of `no-rr` does (its walk samples the
    /// direction from `z1` to the light).
    #[inline]
    pub fn needs_reverse_pdf(self, bounce: u16) -> bool {
        bounce >= 2 || self == GatherModel::NoRr
    }
}

/// How the light path left its emitter.
#[derive(Clone, Copy, Debug)]
pub struct PathStart {
    /// `pL(z0)`: selection probability times area density (pmf for a point light).
    pub pdf_position: f64,
    /// `pdf_e(z0 -> z1)`, solid angle.
    pub pdf_direction: f64,
    /// `cos` at `z0` of the emitted direction; `None` for a point light.
    pub cos_light: Option<f64>,
}

/// The recurrence state of one light path.
#[derive(Clone, Copy, Debug)]
pub struct PathRatio {
    model: GatherModel,
    start: PathStart,
    /// Product of all resolved factors of the segments before the current one.
    prefix: f64,
    /// Index of the next stored vertex (1 for the first hit).
    bounce: u16,
    /// The current segment's departure: pdf_fwd, cos and shooting `q` at its start vertex.
    depart_pdf: f64,
    depart_cos: f64,
    depart_q: f64,
    /// Whether the current segment passed a Dirac vertex.
    through_dirac: bool,
    /// The value stored at the last stored vertex (before any reverse pdf).
    last: f64,
}

impl PathRatio {
    /// The state at the emitter.
    pub fn new(model: GatherModel, start: PathStart) -> PathRatio {
        PathRatio {
            model,
            start,
            prefix: 1.0,
            bounce: 1,
            depart_pdf: start.pdf_direction,
            depart_cos: start.cos_light.unwrap_or(1.0),
            depart_q: 1.0,
            through_dirac: false,
            last: 0.0,
        }
    }

    /// The current segment passes a Dirac vertex (mirror, glass): a Dirac chain counts as one
    /// segment between its end vertices.
    pub fn pass_dirac(&mut self) {
        self.through_dirac = true;
    }

    /// Arrives at the stored vertex `z_j` (`j` = [`PathRatio::bounce`]): `cos_here` is the cosine
    /// at `z_j` of the arriving segment, `dist2` its squared length (used for `j = 1` only),
    /// `q` and `v` the vertex's roulette probability and light visibility. Returns the value
    /// to store: `r_y(x) / (t_k * pdf_rev(zk))`, or `None` if it is not finite (the ratio is
    /// then 0 from here on, and the caller counts the guard).
    pub fn arrive(&mut self, cos_here: f64, dist2: f64, q: f64, v: f64) -> Option<f64> {
        let value = if !(cos_here > 0.0) {
            0.0
        } else if self.bounce == 1 {
            // A first segment through a Dirac vertex cannot be made by the deterministic
            // connection: the ratio of this path is 0.
            if self.through_dirac {
                0.0
            } else {
                // s_1 = pdf_e(z0->z1) cos_{z1} / d01^2.
                let s1 = self.start.pdf_direction * cos_here / dist2;
                let end = match (self.model, self.start.cos_light) {
                    // E = (1 - q(z1)) pL(z0); pL cancels against P_s.
                    (GatherModel::RrConnect, _) => 1.0 - q,
                    (GatherModel::ContinueOccluded, _) => (1.0 - q) * v,
                    // E = pdf_{z1}(-> z0) J(z1 -> z0); pdf_rev follows later. Point lights are
                    // never hit by BSDF sampling.
                    (GatherModel::NoRr, Some(cos0)) => cos0 / (dist2 * self.start.pdf_position),
                    (GatherModel::NoRr, None) => 0.0,
                };
                end / s1
            }
        } else {
            // t_{j-1} / s_j without pdf_rev(z_j): qg(z_j) cos_{z_{j-1}} / (q(z_{j-1}) pdf_fwd cos_{z_j}).
            let qg = self.model.continuation(q, v);
            self.prefix * qg * self.depart_cos / (self.depart_q * self.depart_pdf * cos_here)
        };
        self.last = if value.is_finite() { value } else { 0.0 };
        value.is_finite().then_some(value)
    }

    /// Leaves the last stored vertex with a BSDF sample: `pdf_fwd` of the new direction given
    /// `w_in`, `cos_depart` of it, the vertex's shooting `q`, and `pdf_rev`, the pdf of `w_in`
    /// given the new direction.
    pub fn depart(&mut self, pdf_fwd: f64, cos_depart: f64, q: f64, pdf_rev: f64) {
        let rev = if self.model.needs_reverse_pdf(self.bounce) {
            pdf_rev
        } else {
            1.0
        };
        self.prefix = self.last * rev;
        self.bounce += 1;
        self.depart_pdf = pdf_fwd;
        self.depart_cos = cos_depart;
        self.depart_q = q;
        self.through_dirac = false;
    }

    /// Bounce index of the next stored vertex.
    pub fn bounce(&self) -> u16 {
        self.bounce
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A Lambert path: every inner factor is `q(z_j)/q(z_{j-1})`, so the product telescopes to
    /// `q(zk)/q(z1) * (1 - q(z1)) / s_1` (times `pdf_rev(zk) = cos/pi`, folded by the caller).
    #[test]
    fn lambert_paths_reduce_to_roulette_ratios() {
        let start = PathStart {
            pdf_position: 1.0 / 100.0,
            pdf_direction: 0.8 / PI,
            cos_light: Some(0.8),
        };
        let mut r = PathRatio::new(GatherModel::RrConnect, start);
        let (cos1, d2) = (0.6, 4.0);
        let q = [0.7, 0.5, 0.9, 0.3];
        let v1 = r.arrive(cos1, d2, q[0], 1.0).unwrap();
        let s1 = start.pdf_direction * cos1 / d2;
        assert!((v1 - (1.0 - q[0]) / s1).abs() < 1e-12 * v1);
        let mut cos_in = cos1;
        for j in 1..q.len() {
            // Lambert at z_{j-1}: pdf_fwd = cos_out / pi, pdf_rev = cos_in / pi.
            let cos_out = 0.3 + 0.1 * j as f64;
            r.depart(cos_out / PI, cos_out, q[j - 1], cos_in / PI);
            cos_in = 0.45 + 0.05 * j as f64;
            let v = r.arrive(cos_in, 1e6, q[j], 1.0).unwrap();
            // Folding pdf_rev(zk) = cos_in/pi, the product is the end terms times q(zk)/q(z1).
            let expected = (1.0 - q[0]) / s1 * q[j] / q[0] / cos_in * PI;
            assert!(
                (v - expected).abs() < 1e-12 * expected,
                "j={j}: {v} vs {expected}"
            );
        }
    }

    #[test]
    fn first_segment_through_dirac_gives_zero() {
        let start = PathStart {
            pdf_position: 1.0,
            pdf_direction: 1.0 / PI,
            cos_light: Some(1.0),
        };
        let mut r = PathRatio::new(GatherModel::RrConnect, start);
        r.pass_dirac();
        assert_eq!(r.arrive(0.5, 1.0, 0.5, 1.0).unwrap(), 0.0);
        r.depart(0.5 / PI, 0.5, 0.5, 0.5 / PI);
        assert_eq!(r.arrive(0.5, 1.0, 0.5, 1.0).unwrap(), 0.0);
    }

    #[test]
    fn continue_occluded_changes_only_the_gathering_side() {
        let start = PathStart {
            pdf_position: 1.0,
            pdf_direction: 1.0 / PI,
            cos_light: Some(1.0),
        };
        let (q, v) = (0.6, 0.25);
        let mut a = PathRatio::new(GatherModel::RrConnect, start);
        let mut b = PathRatio::new(GatherModel::ContinueOccluded, start);
        let (va, vb) = (
            a.arrive(0.5, 2.0, q, v).unwrap(),
            b.arrive(0.5, 2.0, q, v).unwrap(),
        );
        // Termination (1 - q) becomes (1 - q) v.
        assert!((vb - va * v).abs() < 1e-12);
        a.depart(0.5 / PI, 0.5, q, 0.5 / PI);
        b.depart(0.5 / PI, 0.5, q, 0.5 / PI);
        let (wa, wb) = (
            a.arrive(0.5, 2.0, q, v).unwrap(),
            b.arrive(0.5, 2.0, q, v).unwrap(),
        );
        // Continuation q becomes q + (1 - q)(1 - v) at the new vertex.
        let ratio = (q + (1.0 - q) * (1.0 - v)) / q;
        assert!((wb / wa - v * ratio).abs() < 1e-12);
    }
}
