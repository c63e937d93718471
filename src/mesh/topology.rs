//! Combinatorial facts about a triangle list: unique edges, components, boundaries,
//! manifoldness. Pure index work; no coordinates.

use rayon::prelude::*;

/// Disjoint sets with path halving and union by size.
pub(crate) struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    pub(crate) fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    pub(crate) fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    pub(crate) fn union(&mut self, a: u32, b: u32) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
    }
}

/// Items `0..len` grouped by `key(i) < n_keys`, in linear time (a stable counting sort):
/// returns `(start, order)` where `order[start[k]..start[k + 1]]` holds the items of key `k`
/// in increasing order. Mesh keys are vertex indices, so groups are small and a sort
/// inside each group finishes the job far faster than sorting everything.
pub(crate) fn group_by_key(
    len: usize,
    n_keys: usize,
    key: impl Fn(usize) -> u32,
) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; n_keys + 1];
    for i in 0..len {
        start[key(i) as usize + 1] += 1;
    }
    for k in 0..n_keys {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut order = vec![0u32; len];
    for i in 0..len {
        let k = key(i) as usize;
        order[fill[k] as usize] = i as u32;
        fill[k] += 1;
    }
    (start, order)
}

/// The unique undirected edges of a triangle list and, for each triangle corner, the
/// edge opposite to it.
pub(crate) struct Edges {
    /// `(i, j)` with `i < j`, sorted lexicographically.
    pub(crate) pairs: Vec<[u32; 2]>,
    /// Per triangle, the edge ids opposite corners 0, 1, 2: edge `(v1,v2)`, `(v2,v0)`, `(v0,v1)`.
    pub(crate) opposite: Vec<[u32; 3]>,
    /// How many triangles use each edge.
    pub(crate) face_count: Vec<u32>,
    /// Edges used by exactly two triangles that traverse them in the same direction,
    /// i.e. whose neighbours disagree on orientation.
    pub(crate) inconsistent: usize,
}

impl Edges {
    pub(crate) fn new(n_vertices: usize, triangles: &[[u32; 3]]) -> Self {
        // Every corner's opposite half-edge, keyed by its sorted endpoints and ordered by
        // them: grouped by the lower endpoint, then sorted within each small group.
        let endpoints = |corner: usize| {
            let tri = triangles[corner / 3];
            let (a, b) = (tri[(corner + 1) % 3], tri[(corner + 2) % 3]);
            (a.min(b), a.max(b))
        };
        let (start, order) = group_by_key(triangles.len() * 3, n_vertices, |c| endpoints(c).0);
        let mut half: Vec<(u32, u32, u32)> = order
            .iter()
            .map(|&c| {
                let (lo, hi) = endpoints(c as usize);
                (lo, hi, c)
            })
            .collect();
        drop(start);
        half.par_chunk_by_mut(|a, b| a.0 == b.0)
            .for_each(|group| group.sort_unstable());
        let mut pairs = Vec::with_capacity(half.len() / 2 + 1);
        let mut face_count = Vec::with_capacity(half.len() / 2 + 1);
        let mut opposite = vec![[0u32; 3]; triangles.len()];
        let mut inconsistent = 0;
        let mut start = 0;
        while start < half.len() {
            let (lo, hi, _) = half[start];
            let mut end = start + 1;
            while end < half.len() && half[end].0 == lo && half[end].1 == hi {
                end += 1;
            }
            let id = pairs.len() as u32;
            pairs.push([lo, hi]);
            face_count.push((end - start) as u32);
            for &(_, _, corner) in &half[start..end] {
                opposite[(corner / 3) as usize][(corner % 3) as usize] = id;
            }
            if end - start == 2 {
                let forward = |corner: u32| {
                    let tri = triangles[(corner / 3) as usize];
                    let c = (corner % 3) as usize;
                    tri[(c + 1) % 3] == lo
                };
                if forward(half[start].2) == forward(half[start + 1].2) {
                    inconsistent += 1;
                }
            }
            start = end;
        }
        Edges {
            pairs,
            opposite,
            face_count,
            inconsistent,
        }
    }

    pub(crate) fn boundary_count(&self) -> usize {
        self.face_count.iter().filter(|&&c| c == 1).count()
    }

    pub(crate) fn nonmanifold_count(&self) -> usize {
        self.face_count.iter().filter(|&&c| c > 2).count()
    }

    /// Connected chains of boundary edges: the number of holes on a manifold mesh.
    pub(crate) fn boundary_loops(&self, n_vertices: usize) -> usize {
        let mut uf = UnionFind::new(n_vertices);
        let mut on_boundary = vec![false; n_vertices];
        for (e, pair) in self.pairs.iter().enumerate() {
            if self.face_count[e] == 1 {
                uf.union(pair[0], pair[1]);
                on_boundary[pair[0] as usize] = true;
                on_boundary[pair[1] as usize] = true;
            }
        }
        (0..n_vertices as u32)
            .filter(|&v| on_boundary[v as usize] && uf.find(v) == v)
            .count()
    }
}

/// Vertices whose incident triangles fall into more than one edge-connected fan
/// (a "bow tie"). Such a vertex's link (the ring of opposite edges) is disconnected.
pub(crate) fn nonmanifold_vertex_count(n_vertices: usize, triangles: &[[u32; 3]]) -> usize {
    // Corner lists per vertex, in CSR form.
    let mut start = vec![0u32; n_vertices + 1];
    for tri in triangles {
        for &v in tri {
            start[v as usize + 1] += 1;
        }
    }
    for v in 0..n_vertices {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut link = vec![[0u32; 2]; triangles.len() * 3];
    for tri in triangles {
        for c in 0..3 {
            let v = tri[c] as usize;
            link[fill[v] as usize] = [tri[(c + 1) % 3], tri[(c + 2) % 3]];
            fill[v] += 1;
        }
    }
    // Per vertex, with scratch buffers reused across the vertices of one worker: the
    // ring's distinct vertices and a small union-find over them.
    (0..n_vertices)
        .into_par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(nodes, parent): &mut (Vec<u32>, Vec<u32>), v| {
                let ring = &link[start[v] as usize..start[v + 1] as usize];
                ring.len() > 1 && ring_is_disconnected(ring, nodes, parent)
            },
        )
        .filter(|&bow_tie| bow_tie)
        .count()
}

fn ring_is_disconnected(ring: &[[u32; 2]], nodes: &mut Vec<u32>, parent: &mut Vec<u32>) -> bool {
    fn root(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    nodes.clear();
    nodes.extend(ring.iter().flatten());
    nodes.sort_unstable();
    nodes.dedup();
    parent.clear();
    parent.extend(0..nodes.len() as u32);
    let mut pieces = nodes.len();
    for e in ring {
        let a = nodes.binary_search(&e[0]).expect("ring vertex") as u32;
        let b = nodes.binary_search(&e[1]).expect("ring vertex") as u32;
        let (ra, rb) = (root(parent, a), root(parent, b));
        if ra != rb {
            parent[ra as usize] = rb;
            pieces -= 1;
        }
    }
    pieces > 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_triangles_share_one_edge() {
        let tris = [[0, 1, 2], [2, 1, 3]];
        let e = Edges::new(4, &tris);
        assert_eq!(e.pairs.len(), 5);
        assert_eq!(e.boundary_count(), 4);
        assert_eq!(e.nonmanifold_count(), 0);
        assert_eq!(e.inconsistent, 0);
        assert_eq!(e.boundary_loops(4), 1);
        // The shared edge (1,2) is opposite corner 0 of the first triangle.
        assert_eq!(e.pairs[e.opposite[0][0] as usize], [1, 2]);
    }

    #[test]
    fn flipped_neighbour_is_inconsistent() {
        let e = Edges::new(4, &[[0, 1, 2], [1, 2, 3]]);
        assert_eq!(e.inconsistent, 1);
    }

    #[test]
    fn three_triangles_on_one_edge_are_nonmanifold() {
        let e = Edges::new(5, &[[0, 1, 2], [1, 0, 3], [0, 1, 4]]);
        assert_eq!(e.nonmanifold_count(), 1);
    }

    #[test]
    fn bow_tie_vertex_is_nonmanifold() {
        // Two triangles touching only at vertex 0.
        assert_eq!(nonmanifold_vertex_count(5, &[[0, 1, 2], [0, 3, 4]]), 1);
        // A closed fan around vertex 0 is manifold.
        assert_eq!(
            nonmanifold_vertex_count(4, &[[0, 1, 2], [0, 2, 3], [0, 3, 1]]),
            0
        );
    }
}
