//! The pointwise vote: each point takes, among its direct image and its images through
//! the other shapes, the one most of them agree with.

use super::*;

/// Corrects the maps of a collection point by point: each point of `x` in the map
/// `x -> y` takes, among its direct image and its images through every other shape
/// whose maps close a triangle (`x -> c -> y`), the one most of them agree with
/// (within `params.tolerance` of `y`'s diameter; the direct image counting as
/// [`DIRECT_VOTES`] and winning ties, and kept where fewer than three images are
/// known). `params.vote_rounds` rounds (0: the maps as given), each from the previous
/// round's maps (all pairs at once, so the same whatever the order and thread count).
/// A voted match's confidence becomes the share of images, so weighted, that agree
/// with it (the others keep theirs). `maps[i]` is pair `pairs[i]`'s map, each point of
/// its first shape at most once; the result may send two points to one.
///
/// Why: after [`consistent_picks`] a pair's map can still be wrong on a part (a limb
/// taken for its mirror, an error just above the tolerance) where most maps composed
/// through the others are right there.
pub fn vote_maps(
    shapes: &[PointSet],
    pairs: &[(usize, usize)],
    maps: &[Vec<Match>],
    params: &CycleParams,
) -> Result<Vec<Vec<Match>>> {
    params.validate()?;
    for (i, s) in shapes.iter().enumerate() {
        s.validate(&format!("shape {i}"), true)?;
    }
    let index = pair_index(shapes.len(), pairs)?;
    if maps.len() != pairs.len() {
        return Err(Error::InvalidArgument(format!(
            "map voting: {} maps for {} pairs (one each)",
            maps.len(),
            pairs.len()
        )));
    }
    let mut images = pairs
        .iter()
        .zip(maps)
        .enumerate()
        .map(|(p, (&(x, y), m))| {
            images_of(
                m,
                shapes[x].len(),
                shapes[y].len(),
                &format!("pair {p} ({x} -> {y})"),
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let triangles = triangles_of(shapes.len(), pairs, &index);
    let mut through: Vec<Vec<(usize, usize)>> = vec![Vec::new(); pairs.len()];
    for t in &triangles {
        through[t[0]].push((t[1], t[2]));
    }
    // The given confidences, for the points the votes leave alone.
    let mut confidence: Vec<Vec<f64>> = images
        .iter()
        .zip(maps)
        .map(|(img, m)| {
            let mut c = vec![0.0; img.len()];
            for x in m {
                c[x.source as usize] = x.confidence;
            }
            c
        })
        .collect();
    for _ in 0..params.vote_rounds {
        let next: Vec<(Vec<u32>, Vec<f64>)> = (0..pairs.len())
            .into_par_iter()
            .map(|d| {
                let end = &shapes[pairs[d].1];
                let (nb, within) = (end.len(), params.tolerance * end.diameter);
                let mut img = images[d].clone();
                let mut conf = confidence[d].clone();
                let mut votes = Vec::with_capacity(through[d].len() + 1);
                for (p, slot) in img.iter_mut().enumerate() {
                    votes.clear();
                    votes.push(*slot);
                    for &(f, s) in &through[d] {
                        let j = images[f][p];
                        votes.push(if j == u32::MAX {
                            j
                        } else {
                            images[s][j as usize]
                        });
                    }
                    let direct = *slot != u32::MAX;
                    votes.retain(|&v| v != u32::MAX);
                    if votes.len() < 3 {
                        continue;
                    }
                    let weight = |i: usize| if i == 0 && direct { DIRECT_VOTES } else { 1 };
                    let support = |v: u32| -> usize {
                        votes
                            .iter()
                            .enumerate()
                            .filter(|&(_, &u)| {
                                end.distances[v as usize * nb + u as usize] <= within
                            })
                            .map(|(i, _)| weight(i))
                            .sum()
                    };
                    let total: usize = (0..votes.len()).map(weight).sum();
                    // The direct image first, so that it wins ties.
                    let (mut best, mut most) = (votes[0], 0);
                    if !direct {
                        most = 1; // a point the map left out: taken only when two agree
                    }
                    for &v in &votes {
                        let n = support(v);
                        if n > most {
                            (best, most) = (v, n);
                        }
                    }
                    if most >= 2 || direct {
                        *slot = best;
                        conf[p] = most as f64 / total as f64;
                    }
                }
                (img, conf)
            })
            .collect();
        (images, confidence) = next.into_iter().unzip();
    }
    Ok(images
        .iter()
        .zip(&confidence)
        .map(|(img, conf)| {
            img.iter()
                .zip(conf)
                .enumerate()
                .filter(|(_, (&t, _))| t != u32::MAX)
                .map(|(s, (&t, &c))| Match {
                    source: s as u32,
                    target: t,
                    confidence: c,
                })
                .collect()
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::cycle::testing::*;

    #[test]
    fn a_part_wrong_in_one_map_is_voted_right() {
        // Points 0..6 of 0 -> 1 sent half a ring away (a limb taken for its mirror);
        // point 9 left out.
        let (shapes, pairs, maps) = right_maps(5, |x, y, m| {
            if (x, y) == (0, 1) {
                for t in &mut m[..6] {
                    t.target = (t.target + N as u32 / 2) % N as u32;
                }
                m.remove(9);
            }
        });
        let on = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| vote_maps(&shapes, &pairs, &maps, &CycleParams::default()))
                .unwrap()
        };
        let voted = on(1);
        assert_eq!(voted, on(3));
        let wrong = pairs.iter().position(|&p| p == (0, 1)).unwrap();
        for (p, m) in voted.iter().enumerate() {
            assert_eq!(m.len(), N, "pair {:?}", pairs[p]);
            for s in 0..N as u32 {
                assert_eq!(target_of(m, s), Some(s), "pair {:?}, point {s}", pairs[p]);
            }
        }
        // The corrected points: the 3 shapes between against the direct image (which
        // counts twice: 3 of 5); the filled one: the 3 images through them.
        let conf = |s: u32| {
            voted[wrong]
                .iter()
                .find(|x| x.source == s)
                .unwrap()
                .confidence
        };
        assert_eq!(conf(0), 0.6);
        assert_eq!(conf(9), 1.0);
        assert_eq!(conf(12), 1.0);
        // More rounds change no image once every map is right (only the confidences,
        // every image now agreeing); none gives the maps back.
        let targets = |maps: &[Vec<Match>]| -> Vec<Vec<(u32, u32)>> {
            maps.iter()
                .map(|m| m.iter().map(|x| (x.source, x.target)).collect())
                .collect()
        };
        let three = vote_maps(
            &shapes,
            &pairs,
            &maps,
            &CycleParams {
                vote_rounds: 3,
                ..CycleParams::default()
            },
        )
        .unwrap();
        assert_eq!(targets(&three), targets(&voted));
        assert!(three.iter().flatten().all(|x| x.confidence == 1.0));
        let none = vote_maps(
            &shapes,
            &pairs,
            &maps,
            &CycleParams {
                vote_rounds: 0,
                ..CycleParams::default()
            },
        )
        .unwrap();
        assert_eq!(none[wrong].len(), N - 1);
        assert_eq!(target_of(&none[wrong], 0), Some(N as u32 / 2));
    }

    #[test]
    fn ties_too_few_images_and_two_against_one_keep_the_direct_one() {
        // Four rings: 0 -> 1's point 0 has three images (direct, through 2, through 3),
        // all different: a tie, the direct one stays.
        let (shapes, pairs, maps) = right_maps(4, |x, y, m| match (x, y) {
            (0, 1) => m[0].target = 5,
            (0, 2) => m[0].target = 10,
            _ => {}
        });
        let voted = vote_maps(&shapes, &pairs, &maps, &CycleParams::default()).unwrap();
        let p01 = pairs.iter().position(|&p| p == (0, 1)).unwrap();
        assert_eq!(target_of(&voted[p01], 0), Some(5));
        // Four rings, 0 -> 1's point 3 sent elsewhere, both compositions agreeing on the
        // right image: two against the direct one, which counts twice, so it stays.
        let (shapes, pairs, maps) = right_maps(4, |x, y, m| {
            if (x, y) == (0, 1) {
                m[3].target = 15;
            }
        });
        let voted = vote_maps(&shapes, &pairs, &maps, &CycleParams::default()).unwrap();
        assert_eq!(target_of(&voted[p01], 3), Some(15));
        // Three rings: one image through the other shape, two in all: nothing changes.
        let (shapes, pairs, maps) = right_maps(3, |x, y, m| {
            if (x, y) == (0, 1) {
                m[0].target = 5;
            }
        });
        let voted = vote_maps(&shapes, &pairs, &maps, &CycleParams::default()).unwrap();
        assert_eq!(voted, maps);
    }
}
