//! Geodesic balls: the vertices within a radius of a centre, their distance fields
//! restricted to the ball, their all-pairs distances, and the parallel maps over many
//! balls.

use super::*;

/// A geodesic ball: the vertices within `radius` of `centre`, nearest first, with
/// their fast-marching distances from the centre.
#[derive(Clone, Debug, PartialEq)]
pub struct Ball {
    /// The centre (working vertex id).
    pub centre: u32,
    /// The radius the ball was cut at.
    pub radius: f64,
    /// The vertices within `radius` (working ids), nearest first.
    pub vertices: Vec<u32>,
    /// Their fast-marching distances from the centre.
    pub distances: Vec<f64>,
}

/// A ball with the geodesic distances between all pairs of its nodes: all its vertices,
/// or a well-spread subsample of them (see [`LocalGeodesics::ball_pairwise`]).
#[derive(Clone, Debug, PartialEq)]
pub struct BallDistances {
    /// The ball.
    pub ball: Ball,
    /// The nodes, as indices into `ball.vertices`: `0..m` when every vertex is a node,
    /// else the in-ball farthest point samples, centre first.
    pub nodes: Vec<u32>,
    /// Per node, the area it stands for: its lumped vertex area when every vertex is a
    /// node, else the summed areas of the ball vertices nearest to it (its in-ball
    /// geodesic Voronoi cell), so the areas always sum to the ball's area — the weights
    /// of an area-weighted LGA-BoF.
    pub node_areas: Vec<f64>,
    /// `k x k` row-major, `k = nodes.len()`, in `nodes` order; symmetric with zero
    /// diagonal: entry `(a, b)` is `(d_ab + d_ba) / 2` of the marches from the two
    /// nodes, each restricted to the ball.
    pub pairwise: Vec<f64>,
}

/// The marches inside a ball from its nodes (all its vertices, or a well-spread
/// subsample; see [`LocalGeodesics::ball_fields`]).
#[derive(Clone, Debug, PartialEq)]
pub struct BallFields {
    /// The ball.
    pub ball: Ball,
    /// The nodes, as indices into `ball.vertices`: `0..m` when every vertex is a node,
    /// else the in-ball farthest point samples, centre first.
    pub nodes: Vec<u32>,
    /// Per ball vertex, the index into `nodes` of its nearest node (its in-ball geodesic
    /// Voronoi cell; itself when every vertex is a node).
    pub owner: Vec<u32>,
    /// `k x m` row-major, `k = nodes.len()`, `m = ball.vertices.len()`: row `a` is the
    /// in-ball distance from node `a` to every ball vertex (not symmetrized).
    pub rows: Vec<f64>,
}

impl LocalGeodesics {
    /// The geodesic ball of `radius` around `centre`.
    pub fn ball(&self, ws: &mut Workspace, centre: u32, radius: f64) -> Result<Ball> {
        self.march(ws, &[(centre, 0.0)], radius)?;
        // Acceptance order follows f32-rounded keys; sort by the exact values.
        let mut pairs: Vec<(f64, u32)> = ws
            .accepted
            .iter()
            .map(|&v| (ws.dist[v as usize], v))
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let (distances, vertices) = pairs.into_iter().unzip();
        Ok(Ball {
            centre,
            radius,
            vertices,
            distances,
        })
    }

    /// The marches from the nodes of `ball` to all its vertices: every vertex is a node
    /// when `max_nodes` is `None` or at least the ball's size, else `max_nodes` of them
    /// are chosen by farthest point sampling inside the ball (centre first, each next
    /// the ball vertex farthest from the chosen ones, ties to the nearer-to-the-centre
    /// vertex).
    ///
    /// One march from each node, restricted to the ball (only triangles and unfolded
    /// strips whose vertices all lie in the ball take part), run on a local copy of the
    /// ball's stencils; the in-ball sampling reuses those marches, so it costs nothing
    /// extra. A shortest path that leaves the ball is not seen: a value is then an upper
    /// bound (rare for radii small against the curvature radius). Cost: `k` marches of
    /// `m` vertices, `O(k m)` memory.
    pub fn ball_fields(
        &self,
        bws: &mut BallWorkspace,
        ball: &Ball,
        max_nodes: Option<usize>,
    ) -> BallFields {
        let m = ball.vertices.len();
        self.localize(bws, &ball.vertices);
        let k = max_nodes.map_or(m, |k| k.clamp(1, m));
        let mut rows = vec![0.0; k * m];
        let (nodes, owner) = if k == m {
            for i in 0..m {
                bws.march_local(i as u32, &mut rows[i * m..(i + 1) * m]);
            }
            ((0..m as u32).collect(), (0..m as u32).collect())
        } else {
            let mut nodes = Vec::with_capacity(k);
            let mut near = vec![f64::INFINITY; m];
            let mut owner = vec![0u32; m];
            let mut chosen = vec![false; m];
            let mut next = 0u32;
            for a in 0..k {
                nodes.push(next);
                chosen[next as usize] = true;
                let row = &mut rows[a * m..(a + 1) * m];
                bws.march_local(next, row);
                let mut best: Option<(u32, f64)> = None;
                for j in 0..m {
                    if row[j] < near[j] {
                        near[j] = row[j];
                        owner[j] = a as u32;
                    }
                    if !chosen[j] && best.is_none_or(|(_, b)| near[j] > b) {
                        best = Some((j as u32, near[j]));
                    }
                }
                if let Some((j, _)) = best {
                    next = j;
                }
            }
            (nodes, owner)
        };
        BallFields {
            ball: ball.clone(),
            nodes,
            owner,
            rows,
        }
    }

    /// Distances between the nodes of `ball` (see [`LocalGeodesics::ball_fields`] for
    /// the nodes and the marches), each node weighted by its in-ball Voronoi area.
    /// Marches from `a` and from `b` differ slightly (first-order scheme), so the result
    /// is symmetrized as `(d_ab + d_ba) / 2`; the diagonal is 0.
    pub fn ball_pairwise(
        &self,
        bws: &mut BallWorkspace,
        ball: &Ball,
        max_nodes: Option<usize>,
    ) -> BallDistances {
        self.pairwise_of(self.ball_fields(bws, ball, max_nodes))
    }
}

impl LocalGeodesics {
    /// The balls of `radius` around `centres` with their in-ball marches
    /// ([`LocalGeodesics::ball_fields`] with `max_nodes`), in parallel over balls, each
    /// passed to `f` as it is made (so the marches need not all be held at once); `f`'s
    /// results come back in `centres` order, and are the same whatever the thread
    /// count. `f` gets the ball's index and a reusable scratch of its own thread.
    pub fn map_ball_fields<T, S, F>(
        &self,
        centres: &[u32],
        radius: f64,
        max_nodes: Option<usize>,
        f: F,
    ) -> Result<Vec<T>>
    where
        T: Send,
        S: Default,
        F: Fn(usize, BallFields, &mut S) -> T + Sync,
    {
        for &c in centres {
            self.check_vertex(c)?;
        }
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(Error::InvalidArgument(format!(
                "ball radius {radius} is not finite and non-negative"
            )));
        }
        if max_nodes == Some(0) {
            return Err(Error::InvalidArgument(
                "max_nodes must be at least 1".into(),
            ));
        }
        centres
            .par_iter()
            .enumerate()
            .map_init(
                || (self.workspace(), BallWorkspace::default(), S::default()),
                |(ws, bws, scratch), (k, &c)| {
                    let ball = self.ball(ws, c, radius)?;
                    Ok(f(k, self.ball_fields(bws, &ball, max_nodes), scratch))
                },
            )
            .collect()
    }

    /// The balls of `radius` around `centres` with their in-ball pairwise distances
    /// ([`LocalGeodesics::ball_pairwise`] with `max_nodes`), as
    /// [`LocalGeodesics::map_ball_fields`] does.
    pub fn map_balls<T, F>(
        &self,
        centres: &[u32],
        radius: f64,
        max_nodes: Option<usize>,
        f: F,
    ) -> Result<Vec<T>>
    where
        T: Send,
        F: Fn(usize, BallDistances) -> T + Sync,
    {
        self.map_ball_fields(centres, radius, max_nodes, |k, fields, _: &mut ()| {
            f(k, self.pairwise_of(fields))
        })
    }

    /// [`LocalGeodesics::map_balls`] keeping every ball: `sum k^2` doubles of memory.
    pub fn balls_pairwise(
        &self,
        centres: &[u32],
        radius: f64,
        max_nodes: Option<usize>,
    ) -> Result<Vec<BallDistances>> {
        self.map_balls(centres, radius, max_nodes, |_, b| b)
    }
}
