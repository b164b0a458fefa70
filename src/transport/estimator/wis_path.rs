//! `wis-path`: full-path weighting (DESIGN.md section 6.2, paper section 3.2).
//!
//! `D2(x) = (1/N_L) sum_paths sum_{y on path} V(x,y) r_y(x)` with `r_y(x) = P_g / P_s`, the
//! density of the reversed path under the gathering walk over its shooting density. The
//! shooting-time part of `r_y` comes from [`crate::transport::path_ratio`]; this file adds the
//! two factors that depend on `x`: `t_k = pdf_x(w_x zk | wo) J(x->zk)` and, for glossy VPLs,
//! the reverse pdf at `zk`.

/// One VPL's term of `D2`: `t_k * ratio * pdf_rev / N_L`.
#[inline]
pub fn path_term(
    pdf_x: f32,
    cos_y: f32,
    dist2: f32,
    ratio: f64,
    pdf_rev: f32,
    light_paths: u32,
) -> f64 {
    let t_k = pdf_x as f64 * (cos_y as f64 / dist2 as f64);
    t_k * ratio * pdf_rev as f64 / light_paths as f64
}
