//! How many pairs of rails have overlapping bounding boxes, counted before the rail map
//! is built.
//!
//! Building the map runs rapier's broad phase once, which keeps every pair of colliders
//! whose boxes overlap (about 9 bytes a pair, measured: 4.7 million pairs took 43 MB), so
//! rails that overlap heavily — 100,000 long rails crossing each other make 5·10⁹ pairs —
//! would take gigabytes. A road's rails touch only their neighbours, so a track whose
//! rails' boxes overlap in more than [`MAX_OVERLAPS`] pairs is refused
//! ([`crate::track::Track::new`]). The count is a sweep along x with two Fenwick trees over
//! the boxes' y ends: O(n log n) for any overlap.

/// Most pairs of rails whose bounding boxes overlap (about 90 MB of broad-phase pairs); a
/// generated road of the most tiles has about twice as many pairs as rails.
pub const MAX_OVERLAPS: u64 = 10_000_000;

/// The number of pairs of `rails` (segments `x1, y1, x2, y2`) whose bounding boxes overlap,
/// touching included.
pub fn overlapping_pairs(rails: &[[f64; 4]]) -> u64 {
    let n = rails.len();
    let boxes: Vec<[f64; 4]> = rails
        .iter()
        .map(|r| {
            [
                r[0].min(r[2]),
                r[1].min(r[3]),
                r[0].max(r[2]),
                r[1].max(r[3]),
            ]
        })
        .collect();
    // Each box's place among the boxes sorted by their low and by their high y.
    let by = |end: usize| {
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| boxes[i][end].total_cmp(&boxes[j][end]));
        let mut place = vec![0; n];
        for (k, &i) in order.iter().enumerate() {
            place[i] = k;
        }
        let values: Vec<f64> = order.iter().map(|&i| boxes[i][end]).collect();
        (place, values)
    };
    let (low_place, lows) = by(1);
    let (high_place, highs) = by(3);
    // Starts before ends at the same x: boxes that touch overlap.
    let mut events: Vec<(f64, bool, usize)> = (0..n)
        .flat_map(|i| [(boxes[i][0], false, i), (boxes[i][2], true, i)])
        .collect();
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let (mut active_lows, mut active_highs) = (Fenwick::new(n), Fenwick::new(n));
    let (mut active, mut pairs) = (0u64, 0u64);
    for (_, is_end, i) in events {
        if is_end {
            active_lows.add(low_place[i], -1);
            active_highs.add(high_place[i], -1);
            active -= 1;
            continue;
        }
        let [_, y_low, _, y_high] = boxes[i];
        let below = active_highs.prefix(highs.partition_point(|&v| v < y_low));
        let not_above = active_lows.prefix(lows.partition_point(|&v| v <= y_high));
        pairs += not_above - below;
        active_lows.add(low_place[i], 1);
        active_highs.add(high_place[i], 1);
        active += 1;
    }
    debug_assert_eq!(active, 0);
    pairs
}

/// Counts at places `0..n`, with sums of the first `k` in O(log n).
struct Fenwick(Vec<i64>);

impl Fenwick {
    fn new(n: usize) -> Self {
        Self(vec![0; n + 1])
    }

    fn add(&mut self, place: usize, delta: i64) {
        let mut k = place + 1;
        while k < self.0.len() {
            self.0[k] += delta;
            k += k & k.wrapping_neg();
        }
    }

    /// The sum of the counts at places `0..k`.
    fn prefix(&self, mut k: usize) -> u64 {
        let mut sum = 0;
        while k > 0 {
            sum += self.0[k];
            k &= k - 1;
        }
        sum as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::TestRng;

    fn brute(rails: &[[f64; 4]]) -> u64 {
        let b = |r: &[f64; 4]| {
            [
                r[0].min(r[2]),
                r[1].min(r[3]),
                r[0].max(r[2]),
                r[1].max(r[3]),
            ]
        };
        let mut pairs = 0;
        for i in 0..rails.len() {
            for j in i + 1..rails.len() {
                let (p, q) = (b(&rails[i]), b(&rails[j]));
                if p[0] <= q[2] && q[0] <= p[2] && p[1] <= q[3] && q[1] <= p[3] {
                    pairs += 1;
                }
            }
        }
        pairs
    }

    #[test]
    fn the_sweep_counts_what_every_pair_tested_counts() {
        // A small generator of its own: coordinates on a coarse grid, so that boxes touch,
        // repeat and stand on one line (zero width or height) often.
        let mut rng = TestRng(0x2545_f491_4f6c_dd1d);
        let mut next = |m: u64| (rng.next_u64() % m) as f64;
        for size in [0, 1, 2, 7, 40, 300] {
            for _ in 0..20 {
                let rails: Vec<[f64; 4]> = (0..size)
                    .map(|_| [next(12), next(12), next(12), next(12)])
                    .collect();
                assert_eq!(overlapping_pairs(&rails), brute(&rails), "{rails:?}");
            }
        }
    }

    #[test]
    fn crossing_rails_overlap_in_every_pair_and_a_chain_only_with_neighbours() {
        let star: Vec<[f64; 4]> = (0..50)
            .map(|k| {
                let a = k as f64 * 0.06;
                [-a.cos(), -a.sin(), a.cos(), a.sin()]
            })
            .collect();
        assert_eq!(overlapping_pairs(&star), 50 * 49 / 2);
        let chain: Vec<[f64; 4]> = (0..100)
            .map(|k| [k as f64, 0.0, k as f64 + 1.0, 0.5])
            .collect();
        assert_eq!(overlapping_pairs(&chain), 99);
    }
}
