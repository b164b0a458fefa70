//! Walker's alias method (Vose's construction): a draw from a discrete distribution in
//! constant time, one slot read, where a cumulative table needs a binary search.

/// One slot of an alias table over `n` outcomes: outcome `i` itself with probability `keep`,
/// else `alias`, once slot `i` is chosen uniformly. The slot also carries the weights of both
/// its outcomes, so that a draw knows its outcome's probability without reading anything else.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AliasSlot {
    pub keep: f32,
    /// Index of the other outcome, relative to the table's start.
    pub alias: u32,
    /// The weights (as given to [`build`]) of outcome `i` and of `alias`.
    pub weight: f32,
    pub alias_weight: f32,
}

/// Fills `slots` (one per weight) with the alias table of `weights` (non-negative, not all 0;
/// all-0 weights give a table that draws uniformly, which callers must not use).
pub fn build(weights: &[f32], slots: &mut [AliasSlot]) {
    build_with(weights, slots, &mut Scratch::default());
}

/// The working lists of [`build_with`], kept by a caller that builds many small tables.
#[derive(Default)]
pub struct Scratch {
    scaled: Vec<f64>,
    small: Vec<usize>,
    large: Vec<usize>,
}

/// [`build`] with its working lists in `scratch`.
pub fn build_with(weights: &[f32], slots: &mut [AliasSlot], scratch: &mut Scratch) {
    let n = weights.len();
    debug_assert_eq!(slots.len(), n);
    let total: f64 = weights.iter().map(|&w| w.max(0.0) as f64).sum();
    // Each weight scaled so that the mean is 1: slots above 1 give their excess to those below.
    let Scratch {
        scaled,
        small,
        large,
    } = scratch;
    scaled.clear();
    scaled.extend(weights.iter().map(|&w| {
        if total > 0.0 {
            w.max(0.0) as f64 * n as f64 / total
        } else {
            1.0
        }
    }));
    small.clear();
    large.clear();
    for (i, &v) in scaled.iter().enumerate() {
        if v < 1.0 {
            small.push(i);
        } else {
            large.push(i);
        }
    }
    while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
        small.pop();
        slots[s] = AliasSlot {
            keep: scaled[s] as f32,
            alias: l as u32,
            weight: weights[s],
            alias_weight: weights[l],
        };
        scaled[l] -= 1.0 - scaled[s];
        if scaled[l] < 1.0 {
            large.pop();
            small.push(l);
        }
    }
    // What remains is 1 up to rounding: kept whole.
    for &i in small.iter().chain(large.iter()) {
        slots[i] = AliasSlot {
            keep: 1.0,
            alias: i as u32,
            weight: weights[i],
            alias_weight: weights[i],
        };
    }
}

/// The outcome of `slots` for the uniform number `u` and its weight: slot `floor(u n)`, then
/// the fraction of `u n` left decides between the slot and its alias.
#[inline]
pub fn draw(slots: &[AliasSlot], u: f64) -> (usize, f32) {
    let n = slots.len();
    let x = u * n as f64;
    let i = slot_index(n, u);
    let slot = slots[i];
    if ((x - i as f64) as f32) < slot.keep {
        (i, slot.weight)
    } else {
        (slot.alias as usize, slot.alias_weight)
    }
}

/// The slot that [`draw`] reads for the uniform number `u` in a table of `n` slots.
#[inline]
pub fn slot_index(n: usize, u: f64) -> usize {
    ((u * n as f64) as usize).min(n - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The probability of each outcome, summed exactly over the slots.
    fn probabilities(slots: &[AliasSlot]) -> Vec<f64> {
        let n = slots.len() as f64;
        let mut p = vec![0.0; slots.len()];
        for (i, s) in slots.iter().enumerate() {
            p[i] += s.keep as f64 / n;
            p[s.alias as usize] += (1.0 - s.keep as f64) / n;
        }
        p
    }

    #[test]
    fn tables_reproduce_their_weights() {
        let cases: [&[f32]; 5] = [
            &[1.0],
            &[1.0, 3.0],
            &[0.0, 2.0, 0.0, 1.0],
            &[5.0, 1e-6, 1.0, 1.0, 0.25, 7.0, 0.0],
            &[1.0; 13],
        ];
        for w in cases {
            let mut slots = vec![AliasSlot::default(); w.len()];
            build(w, &mut slots);
            let total: f64 = w.iter().map(|&v| v as f64).sum();
            for (i, p) in probabilities(&slots).into_iter().enumerate() {
                let expected = w[i] as f64 / total;
                assert!((p - expected).abs() < 1e-6, "{w:?}: {i}: {p} vs {expected}");
            }
        }
    }

    /// Draws over a fine grid of `u` land on each outcome as often as its probability says,
    /// and never on an outcome of weight 0.
    #[test]
    fn draws_follow_the_table() {
        let w = [3.0f32, 0.0, 1.0, 0.5, 2.5];
        let mut slots = vec![AliasSlot::default(); w.len()];
        build(&w, &mut slots);
        let steps = 100_000;
        let mut counts = [0usize; 5];
        for j in 0..steps {
            let (i, weight) = draw(&slots, (j as f64 + 0.5) / steps as f64);
            assert_eq!(weight, w[i]);
            counts[i] += 1;
        }
        assert_eq!(counts[1], 0);
        for (i, &c) in counts.iter().enumerate() {
            let expected = w[i] as f64 / 7.0;
            assert!(
                (c as f64 / steps as f64 - expected).abs() < 1e-4,
                "{counts:?}"
            );
        }
    }
}
