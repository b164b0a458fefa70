//! `vpl` and `vpl --clamp c` (DESIGN.md section 6.0): the plain VPL sum, optionally with the
//! biased clamping of common VPL renderers, `|x-y|^2 -> max(|x-y|^2, (c diag)^2)` in `G`.

/// The squared distance used in `G(x, y)`: `max(d2, clamp2)` (`clamp2 = 0` for no clamping).
#[inline]
pub fn g_distance2(dist2: f32, clamp2: f32) -> f32 {
    dist2.max(clamp2)
}

/// `(c * diag)^2`, or 0 without clamping.
pub fn clamp_distance2(clamp: Option<f32>, diagonal: f32) -> f32 {
    clamp.map_or(0.0, |c| (c * diagonal).powi(2))
}
