//! Checks that every scene reader applies alike (the TOML/OBJ loader and the Mitsuba reader):
//! the scene's extent, the `[render]` defaults, the numbers of OBJ lines and the sharpest
//! Phong lobe.

use super::{RenderDefaults, Scene};
use anyhow::{bail, Result};

/// Refuses a scene whose bounding box diagonal overflows f32 (clamping and ray offsets use it).
pub fn check_extent(scene: &Scene, label: &str) -> Result<()> {
    if !(scene.bounds_max - scene.bounds_min).length().is_finite() {
        bail!(
            "{label}: the scene's extent overflows f32 (bounding box {} to {})",
            scene.bounds_min,
            scene.bounds_max
        );
    }
    Ok(())
}

/// The sharpest modified Phong lobe accepted (docs/design.md section 9 tests up to here): its
/// angular width, about `1/sqrt(n)` = 1e-3 rad, is still far above f32 direction rounding.
pub const MAX_PHONG_EXPONENT: f32 = 1e6;

/// Refuses `[render]` defaults no render could honour (zero counts, non-positive times,
/// a compensation without the bound it compensates).
pub fn check_render_defaults(r: &RenderDefaults, label: &str) -> Result<()> {
    if r.passes == Some(0) {
        bail!("{label}: render.passes must be at least 1");
    }
    if r.light_paths == Some(0) {
        bail!("{label}: render.light_paths must be at least 1");
    }
    if let Some(t) = r.time {
        if !(t.is_finite() && t > 0.0) {
            bail!("{label}: render.time must be a positive number of seconds, got {t}");
        }
    }
    if r.samples == Some(0) {
        bail!("{label}: render.samples must be at least 1");
    }
    if r.oversample == Some(0) {
        bail!("{label}: render.oversample must be at least 1");
    }
    if let Some(c) = r.clamp {
        if !(c.is_finite() && c >= 0.0) {
            bail!("{label}: render.clamp must be a non-negative fraction of the diagonal, got {c}");
        }
    }
    if let Some(g) = r.glimit {
        if !(g.is_finite() && g >= 0.0) {
            bail!("{label}: render.glimit must be a non-negative bound (0: none), got {g}");
        }
    }
    if r.compensation_rays == Some(0) {
        bail!("{label}: render.compensation_rays must be at least 1");
    }
    if r.compensate == Some(true) && !r.glimit.is_some_and(|g| g > 0.0) {
        bail!("{label}: render.compensate recovers what render.glimit clips: set glimit too");
    }
    Ok(())
}

/// Checks the numbers of every `v` and `f` line, so that errors carry line numbers.
pub fn check_obj_lines(text: &str, label: &str) -> Result<()> {
    // Face indices are checked against the file's positions, texture coordinates and normals
    // (relative ones against those before the face), so that errors carry lines, and because
    // tobj's own range checks overflow on indices near i64::MAX (a panic where overflow is
    // checked). tobj reads texture and normal indices only if the file has any such lines.
    const KINDS: [(&str, &str); 3] = [
        ("v", "vertex"),
        ("vt", "texture coordinate"),
        ("vn", "normal"),
    ];
    let count = |key: &str| {
        text.lines()
            .filter(|l| l.split_whitespace().next() == Some(key))
            .count() as i64
    };
    let totals = KINDS.map(|(key, _)| count(key));
    let mut before = [0i64; 3];
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let line_no = i + 1;
        let key = words.next();
        if let Some(k) = KINDS.iter().position(|&(name, _)| Some(name) == key) {
            before[k] += 1;
        }
        match key {
            Some("v") => {
                let coords: Vec<&str> = words.collect();
                if coords.len() < 3 {
                    bail!("{label}:{line_no}: vertex needs three coordinates: '{line}'");
                }
                // A fourth number is a weight w that tobj divides x, y and z by (six are x y z
                // and a colour, which wisp ignores).
                let n = if coords.len() == 4 { 4 } else { 3 };
                let mut values = [1.0f32; 4];
                for (w, value) in coords[..n].iter().zip(&mut values) {
                    match w.parse::<f32>() {
                        Ok(x) if x.is_finite() => *value = x,
                        Ok(_) => {
                            bail!("{label}:{line_no}: vertex has a non-finite coordinate '{w}'")
                        }
                        Err(_) => {
                            bail!("{label}:{line_no}: vertex coordinate '{w}' is not a number")
                        }
                    }
                }
                let [x, y, z, w] = values;
                if !(w != 0.0 && [x / w, y / w, z / w].iter().all(|c| c.is_finite())) {
                    bail!("{label}:{line_no}: vertex weight w = {w} makes the position non-finite");
                }
            }
            Some("f") => {
                let corners: Vec<&str> = words.collect();
                if corners.len() < 3 {
                    bail!("{label}:{line_no}: face needs at least three vertices: '{line}'");
                }
                for w in corners {
                    for (k, index) in w.split('/').enumerate() {
                        // `v//vn` and `v/vt` leave parts out; a fourth part is tobj's error.
                        if k > 2 || (k > 0 && (index.is_empty() || totals[k] == 0)) {
                            continue;
                        }
                        let in_range = match index.parse::<i64>() {
                            Ok(j) if j > 0 => j <= totals[k],
                            Ok(j) if j < 0 => j >= -before[k],
                            _ => false,
                        };
                        if !in_range {
                            let (_, kind) = KINDS[k];
                            bail!("{label}:{line_no}: face vertex '{w}' has no {kind} '{index}'");
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}
