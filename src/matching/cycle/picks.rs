//! The cycle-consistent picks: each pair's candidate chosen, in rounds, to maximize the
//! agreement of the triangles `x -> c -> y` it closes (the rule: the module's docs).

use super::*;

/// Picks each pair's candidate by cycle consistency (see the module docs). `shapes`
/// give each shape's point distances and diameter; `pairs` name shapes by index into
/// it, each ordered pair at most once.
pub fn consistent_picks(
    shapes: &[PointSet],
    pairs: &[PairCandidates],
    params: &CycleParams,
) -> Result<Picks> {
    params.validate()?;
    for (i, s) in shapes.iter().enumerate() {
        s.validate(&format!("shape {i}"), true)?;
    }
    let points = |s: usize| shapes[s].len();
    let ends: Vec<(usize, usize)> = pairs.iter().map(|pc| (pc.from, pc.to)).collect();
    let index = pair_index(shapes.len(), &ends)?;
    // Per pair, per candidate: the image of every point of `from` (u32::MAX: none).
    let mut images: Vec<Vec<Vec<u32>>> = Vec::with_capacity(pairs.len());
    for (p, pc) in pairs.iter().enumerate() {
        let what = format!("pair {p} ({} -> {})", pc.from, pc.to);
        if pc.results.is_empty() || pc.eligible.len() != pc.results.len() {
            return Err(Error::InvalidArgument(format!(
                "{what}: {} candidates, {} eligibility flags (at least one candidate, one \
                 flag each)",
                pc.results.len(),
                pc.eligible.len()
            )));
        }
        if pc.pick >= pc.results.len() || !pc.eligible[pc.pick] {
            return Err(Error::InvalidArgument(format!(
                "{what}: the pick {} is not an eligible candidate",
                pc.pick
            )));
        }
        let (na, nb) = (points(pc.from), points(pc.to));
        let per = pc
            .results
            .iter()
            .enumerate()
            .map(|(k, matches)| images_of(matches, na, nb, &format!("{what}, candidate {k}")))
            .collect::<Result<Vec<_>>>()?;
        images.push(per);
    }
    let triangles = triangles_of(shapes.len(), &ends, &index);
    let mut member: Vec<Vec<usize>> = vec![Vec::new(); pairs.len()];
    for (t, tri) in triangles.iter().enumerate() {
        for &p in tri {
            member[p].push(t);
        }
    }
    // How many points of the triangle's first shape the direct map and the composed
    // one send within the tolerance of each other, with `(pair, candidate)` in place of
    // that pair's pick.
    let agreement = |tri: &[usize; 3], picks: &[usize], with: (usize, usize)| -> usize {
        let img = |q: usize| {
            let k = if q == with.0 { with.1 } else { picks[q] };
            &images[q][k]
        };
        let (direct, first, second) = (img(tri[0]), img(tri[1]), img(tri[2]));
        let end = &shapes[pairs[tri[0]].to];
        let (nb, within) = (end.len(), params.tolerance * end.diameter);
        direct
            .iter()
            .zip(first)
            .filter(|&(&t, &j)| {
                if t == u32::MAX || j == u32::MAX {
                    return false;
                }
                let l = second[j as usize];
                l != u32::MAX && end.distances[t as usize * nb + l as usize] <= within
            })
            .count()
    };
    let mut picks: Vec<usize> = pairs.iter().map(|pc| pc.pick).collect();
    let mut changed = Vec::new();
    for _ in 0..params.rounds {
        let mut n = 0;
        for p in 0..pairs.len() {
            if member[p].is_empty() {
                continue;
            }
            // The candidates' scores over every triangle the pair is in (in parallel:
            // each is a sum in a fixed order, so the same whatever the thread count).
            let score: Vec<usize> = (0..pairs[p].results.len())
                .into_par_iter()
                .map(|k| {
                    if !pairs[p].eligible[k] {
                        return 0;
                    }
                    member[p]
                        .iter()
                        .map(|&t| agreement(&triangles[t], &picks, (p, k)))
                        .sum()
                })
                .collect();
            let mut best = picks[p];
            for (k, &s) in score.iter().enumerate() {
                if pairs[p].eligible[k] && s > score[best] {
                    best = k;
                }
            }
            if best != picks[p] {
                picks[p] = best;
                n += 1;
            }
        }
        changed.push(n);
        if n == 0 {
            break;
        }
    }
    Ok(Picks { picks, changed })
}

#[cfg(test)]
mod tests {
    use crate::matching::cycle::testing::*;

    #[test]
    fn turned_picks_are_corrected_by_the_others() {
        // 5 of the 30 ordered pairs start on the turned map.
        let wrong = [(0, 1), (2, 4), (3, 0), (5, 2), (1, 5)];
        let (shapes, pairs) = collection(6, |x, y| wrong.contains(&(x, y)) as usize);
        let results = [map(0), map(N / 2)];
        let picks = run(&shapes, &pairs, &results, &[true, true]).unwrap();
        assert!(picks.picks.iter().all(|&p| p == 0), "{picks:?}");
        assert_eq!(picks.changed, vec![5, 0]);
    }

    #[test]
    fn an_ineligible_candidate_is_never_picked() {
        let (shapes, pairs) = collection(4, |x, _| (x == 0) as usize);
        let results = [map(0), map(N / 2), map(3)];
        // The right map ineligible: a start on it is refused, and from the turned map
        // no pair moves to it, however well it agrees.
        let picks = run(&shapes, &pairs, &results, &[false, true, true]);
        assert!(picks.is_err(), "picks start on an ineligible candidate");
        let (shapes, pairs) = collection(4, |_, _| 1);
        let picks = run(&shapes, &pairs, &results, &[false, true, true]).unwrap();
        assert!(picks.picks.iter().all(|&p| p != 0));
    }

    #[test]
    fn a_shape_turned_against_all_others_stays_turned() {
        // Every map into and out of shape 0 turned: the compositions agree with them
        // (turned twice is right), so nothing can tell; the documented limitation.
        let (shapes, pairs) = collection(5, |x, y| (x == 0 || y == 0) as usize);
        let results = [map(0), map(N / 2)];
        let picks = run(&shapes, &pairs, &results, &[true, true]).unwrap();
        let start: Vec<usize> = pairs.iter().map(|p| p.2).collect();
        assert_eq!(picks.picks, start);
        assert_eq!(picks.changed, vec![0]);
    }

    #[test]
    fn the_picks_do_not_depend_on_the_thread_count() {
        let wrong = [(0, 1), (2, 3), (3, 1), (1, 0), (4, 2), (0, 4)];
        let (shapes, pairs) = collection(5, |x, y| wrong.contains(&(x, y)) as usize);
        let results = [map(0), map(N / 2), map(1), map(N / 2 + 1)];
        let on = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| run(&shapes, &pairs, &results, &[true; 4]).unwrap())
        };
        let one = on(1);
        assert_eq!(one, on(3));
        // Shifted by one point: within the tolerance of the right map, so as good.
        assert!(one.picks.iter().all(|&p| p == 0 || p == 2), "{one:?}");
    }
}
