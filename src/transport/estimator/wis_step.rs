//! `wis-step`: single-step weighting (DESIGN.md section 6.1, paper section 3.1).
//!
//! `D1(x) = (1/N) sum_y g1(y) / p1(y) = sum_y V(x,y) pdf_x(w_xy | wo) J(x->y) A_y / k`, with
//! `g1(y) = V pdf_x(w_xy | wo) J(x->y)` the gathering-step density and `p1(y) = k / (A_y N)`
//! the kNN density of the VPLs. The sum runs over every visible VPL, also those whose `c_y` is 0.

/// One VPL's term of `D1`: `pdf_x(w_xy | wo) * J(x->y) * A_y / k`, `J = cos_y / |x-y|^2`.
#[inline]
pub fn step_term(pdf_x: f32, cos_y: f32, dist2: f32, area_over_k: f32) -> f64 {
    pdf_x as f64 * (cos_y as f64 / dist2 as f64) * area_over_k as f64
}
