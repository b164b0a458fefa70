//! The VPL density of single-step weighting (DESIGN.md section 6.1): for every VPL `y`, the
//! distance `r_k` to its `k`-th nearest VPL of the same pass whose normal agrees
//! (`n_y . n_y' > 0.9`), found with a kd-tree; `A_y = pi r_k^2` and `p1(y) = k / (A_y N)`.
//! The set stores `A_y / k`, the factor the denominator `D1` needs.

use super::vpl::VplSet;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use std::num::NonZeroUsize;

/// Normals agree when their dot product exceeds this (section 6.1).
pub const NORMAL_AGREEMENT: f32 = 0.9;

/// Fills `set.area` with `A_y / k` for every VPL.
pub fn estimate_areas(set: &mut VplSet, k: usize) {
    let n = set.len();
    if n == 0 {
        set.area.clear();
        return;
    }
    let points: Vec<[f32; 3]> = set.position.iter().map(|p| p.to_array()).collect();
    let tree = match ImmutableKdTree::new_from_slice(&points) {
        Ok(tree) => tree,
        Err(_) => {
            set.area = vec![0.0; n];
            return;
        }
    };
    let normals = &set.normal;
    set.area = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut want = (4 * k + 1).min(n);
            loop {
                let Some(m) = NonZeroUsize::new(want) else { return 0.0 };
                let found = tree.query(&points[i]).nearest_n::<SquaredEuclidean<f32>>(m).execute();
                let mut agreeing = found
                    .iter()
                    .filter(|r| r.item as usize != i && normals[r.item as usize].dot(normals[i]) > NORMAL_AGREEMENT);
                if let Some(kth) = agreeing.nth(k - 1) {
                    return std::f32::consts::PI * kth.distance / k as f32;
                }
                if want == n {
                    // Fewer than k agreeing VPLs in the whole pass: use all there are.
                    let all: Vec<f32> = found
                        .iter()
                        .filter(|r| {
                            r.item as usize != i && normals[r.item as usize].dot(normals[i]) > NORMAL_AGREEMENT
                        })
                        .map(|r| r.distance)
                        .collect();
                    return match all.last() {
                        Some(&d2) => std::f32::consts::PI * d2 / all.len() as f32,
                        None => 0.0,
                    };
                }
                want = (want * 4).min(n);
            }
        })
        .collect();
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn grid_density_gives_the_cell_area() {
        // VPLs on a unit grid in the plane z = 0: the 4 nearest lie at distance 1, so
        // A/k = pi * 1 / 4 for an interior point; VPLs facing the other way are ignored.
        let mut set = VplSet::default();
        for x in 0..9 {
            for y in 0..9 {
                set.position.push(Vec3::new(x as f32, y as f32, 0.0));
                set.normal.push(Vec3::Z);
                set.position.push(Vec3::new(x as f32 + 0.5, y as f32 + 0.5, 0.0));
                set.normal.push(-Vec3::Z);
            }
        }
        estimate_areas(&mut set, 4);
        let centre = (4 * 9 + 4) * 2;
        assert!((set.area[centre] - std::f32::consts::PI / 4.0).abs() < 1e-5, "{}", set.area[centre]);
    }
}
