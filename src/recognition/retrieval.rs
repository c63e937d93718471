//! Retrieval scores over a collection, as the Princeton Shape Benchmark defines them
//! (Shilane et al. 2004): every shape is a query against all the others (itself left
//! out), ranked by increasing distance (ties: lower index first); `C` is the size of the
//! query's class, so `C - 1` shapes are relevant.
//!
//! - nearest neighbour: the fraction of queries whose first result is of their class;
//! - first tier: the recall in the first `C - 1` results; second tier: in the first
//!   `2 (C - 1)`;
//! - e-measure: `2 / (1/P + 1/R)` of the precision and recall in the first 32 results
//!   (0 when both are 0);
//! - DCG: `sum_i G_i / log2(i)` (`G_1` undiscounted) over the ranked list, `G_i = 1` for
//!   a relevant result, divided by the ideal list's (all relevant ones first);
//! - precision-recall: per query, the interpolated precision `max_{r' >= r} P(r')` at
//!   the recall levels `0, 0.05, .., 1`, averaged.
//!
//! Queries alone in their class have no relevant result and are left out (counted in
//! [`RetrievalScores::skipped`]). Each score is the mean over the queries.

/// Recall levels of the precision-recall curve.
pub const RECALL_LEVELS: usize = 21;

/// Results taken for the e-measure.
pub const E_MEASURE_DEPTH: usize = 32;

/// Mean retrieval scores over the queries.
#[derive(Clone, Debug, PartialEq)]
pub struct RetrievalScores {
    /// Fraction of queries whose first result is of their class, in `[0, 1]`.
    pub nearest_neighbour: f64,
    /// Mean recall in the first `C - 1` results, in `[0, 1]`.
    pub first_tier: f64,
    /// Mean recall in the first `2 (C - 1)` results, in `[0, 1]`.
    pub second_tier: f64,
    /// Mean e-measure over the first [`E_MEASURE_DEPTH`] results, in `[0, 1]`.
    pub e_measure: f64,
    /// Mean normalized discounted cumulative gain, in `[0, 1]`.
    pub dcg: f64,
    /// `(recall, interpolated precision)` at [`RECALL_LEVELS`] levels.
    pub precision_recall: Vec<(f64, f64)>,
    /// Queries scored.
    pub queries: usize,
    /// Queries left out (alone in their class).
    pub skipped: usize,
}

/// Scores of the `n x n` row-major `distances` (only off-diagonal entries are read)
/// with one label per shape. Panics if the sizes disagree.
pub fn retrieval_scores(distances: &[f64], labels: &[u32]) -> RetrievalScores {
    let n = labels.len();
    assert_eq!(distances.len(), n * n, "distances must be n x n");
    let mut sums = [0.0f64; 5];
    let mut pr = [0.0f64; RECALL_LEVELS];
    let mut queries = 0;
    let mut skipped = 0;
    for q in 0..n {
        let relevant = labels.iter().filter(|&&l| l == labels[q]).count() - 1;
        if relevant == 0 {
            skipped += 1;
            continue;
        }
        queries += 1;
        let mut order: Vec<usize> = (0..n).filter(|&j| j != q).collect();
        let row = &distances[q * n..(q + 1) * n];
        order.sort_by(|&a, &b| row[a].total_cmp(&row[b]).then(a.cmp(&b)));
        let hit: Vec<bool> = order.iter().map(|&j| labels[j] == labels[q]).collect();
        let in_first = |k: usize| hit.iter().take(k).filter(|&&h| h).count() as f64;
        sums[0] += f64::from(u8::from(hit[0]));
        sums[1] += in_first(relevant) / relevant as f64;
        sums[2] += in_first(2 * relevant) / relevant as f64;
        let found = in_first(E_MEASURE_DEPTH);
        let depth = E_MEASURE_DEPTH.min(hit.len()) as f64;
        let (p, r) = (found / depth, found / relevant as f64);
        sums[3] += if p + r > 0.0 {
            2.0 * p * r / (p + r)
        } else {
            0.0
        };
        let gain = |i: usize| {
            if i == 0 {
                1.0
            } else {
                1.0 / ((i + 1) as f64).log2()
            }
        };
        let dcg: f64 = hit
            .iter()
            .enumerate()
            .filter(|(_, &h)| h)
            .map(|(i, _)| gain(i))
            .sum();
        let ideal: f64 = (0..relevant).map(gain).sum();
        sums[4] += dcg / ideal;
        // Precision at each relevant result, then interpolated.
        let mut points = Vec::with_capacity(relevant);
        let mut seen = 0;
        for (i, &h) in hit.iter().enumerate() {
            if h {
                seen += 1;
                points.push((seen as f64 / relevant as f64, seen as f64 / (i + 1) as f64));
            }
        }
        for (level, acc) in pr.iter_mut().enumerate() {
            let r = level as f64 / (RECALL_LEVELS - 1) as f64;
            let best = points
                .iter()
                .filter(|(rec, _)| *rec >= r - 1e-12)
                .map(|&(_, p)| p)
                .fold(0.0, f64::max);
            *acc += best;
        }
    }
    let m = queries.max(1) as f64;
    RetrievalScores {
        nearest_neighbour: sums[0] / m,
        first_tier: sums[1] / m,
        second_tier: sums[2] / m,
        e_measure: sums[3] / m,
        dcg: sums[4] / m,
        precision_recall: pr
            .iter()
            .enumerate()
            .map(|(i, p)| (i as f64 / (RECALL_LEVELS - 1) as f64, p / m))
            .collect(),
        queries,
        skipped,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_distances(x: &[f64]) -> Vec<f64> {
        x.iter()
            .flat_map(|a| x.iter().map(move |b| (a - b).abs()))
            .collect()
    }

    #[test]
    fn perfectly_separated_classes_score_one() {
        let d = line_distances(&[0.0, 0.1, 0.2, 10.0, 10.1, 10.2]);
        let s = retrieval_scores(&d, &[0, 0, 0, 1, 1, 1]);
        assert_eq!(s.nearest_neighbour, 1.0);
        assert_eq!(s.first_tier, 1.0);
        assert_eq!(s.second_tier, 1.0);
        assert!((s.dcg - 1.0).abs() < 1e-12);
        assert!(s
            .precision_recall
            .iter()
            .all(|&(_, p)| (p - 1.0).abs() < 1e-12));
        // 2 relevant of 5 results: P = 0.4, R = 1.
        assert!((s.e_measure - 2.0 * 0.4 / 1.4).abs() < 1e-12);
        assert_eq!((s.queries, s.skipped), (6, 0));
    }

    #[test]
    fn a_worked_ranking() {
        // Query 0: results in order 1 (other class), 2 (same), 3 (same).
        let x = [0.0, 1.0, 2.0, 3.0];
        let d = line_distances(&x);
        let s = retrieval_scores(&d, &[0, 1, 0, 0]);
        // Query 1 is alone in its class: skipped.
        assert_eq!((s.queries, s.skipped), (3, 1));
        // Query 0: results 1, 2, 3 (miss, hit, hit). Query 2: 1 and 3 at distance 1
        // (tie: 1 first), then 0 (miss, hit, hit). Query 3: 2, 1, 0 (hit, miss, hit).
        assert!((s.nearest_neighbour - 1.0 / 3.0).abs() < 1e-12);
        assert!((s.first_tier - 0.5).abs() < 1e-12);
        assert!((s.second_tier - 1.0).abs() < 1e-12);
        // Every query: DCG 1 + 1/log2(3) (positions 2 and 3, or 1 and 3), ideal 2.
        assert!((s.dcg - (1.0 + 1.0 / 3f64.log2()) / 2.0).abs() < 1e-12);
        // Precision at recall 1 is 2/3 for every query.
        assert!((s.precision_recall[20].1 - 2.0 / 3.0).abs() < 1e-12);
    }
}
