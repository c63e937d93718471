//! Metric quantities of the working mesh, computed once when the mesh is built.

use rayon::prelude::*;

pub(crate) type Vec3 = [f64; 3];

#[inline]
pub(crate) fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub(crate) fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub(crate) fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// A triangle is "zero area" when twice its area is at most this fraction of its longest
/// edge squared: its corners are collinear (or coincident) to within rounding, and its
/// cotangents would be unbounded. Well-shaped tiny triangles are not affected.
pub const ZERO_AREA_RELATIVE: f64 = 1e-12;

/// Whether the triangle with these corners is degenerate in the sense above.
pub(crate) fn is_zero_area(a: Vec3, b: Vec3, c: Vec3) -> bool {
    let (ab, bc, ca) = (sub(b, a), sub(c, b), sub(a, c));
    let longest_sq = dot(ab, ab).max(dot(bc, bc)).max(dot(ca, ca));
    let twice_area = norm(cross(ab, sub(c, a)));
    // Anything not clearly above the threshold is degenerate, NaN included.
    twice_area.partial_cmp(&(ZERO_AREA_RELATIVE * longest_sq)) != Some(std::cmp::Ordering::Greater)
}

/// Axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundingBox {
    /// The smallest coordinates.
    pub min: Vec3,
    /// The largest coordinates.
    pub max: Vec3,
}

impl BoundingBox {
    /// The length of the diagonal.
    pub fn diagonal(&self) -> f64 {
        norm(sub(self.max, self.min))
    }
}

/// Cached geometry of the working mesh.
#[derive(Debug, Clone)]
pub(crate) struct Geometry {
    pub(crate) face_areas: Vec<f64>,
    pub(crate) face_normals: Vec<Vec3>,
    pub(crate) edge_lengths: Vec<f64>,
    pub(crate) mean_edge_length: f64,
    pub(crate) total_area: f64,
    pub(crate) bbox: BoundingBox,
}

impl Geometry {
    pub(crate) fn new(positions: &[Vec3], triangles: &[[u32; 3]], edges: &[[u32; 2]]) -> Self {
        let (face_areas, face_normals): (Vec<f64>, Vec<Vec3>) = triangles
            .par_iter()
            .map(|t| {
                let p = |i: usize| positions[t[i] as usize];
                let n = cross(sub(p(1), p(0)), sub(p(2), p(0)));
                let len = norm(n);
                // Degenerate triangles were removed, so len > 0; the guard keeps a NaN
                // out of the cache if rounding disagrees.
                let unit = if len > 0.0 {
                    [n[0] / len, n[1] / len, n[2] / len]
                } else {
                    [0.0; 3]
                };
                (0.5 * len, unit)
            })
            .unzip();
        let edge_lengths: Vec<f64> = edges
            .par_iter()
            .map(|e| norm(sub(positions[e[0] as usize], positions[e[1] as usize])))
            .collect();
        let mean_edge_length = edge_lengths.iter().sum::<f64>() / edge_lengths.len().max(1) as f64;
        let total_area = face_areas.iter().sum();
        let mut bbox = BoundingBox {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        };
        for p in positions {
            for (k, &x) in p.iter().enumerate() {
                bbox.min[k] = bbox.min[k].min(x);
                bbox.max[k] = bbox.max[k].max(x);
            }
        }
        Geometry {
            face_areas,
            face_normals,
            edge_lengths,
            mean_edge_length,
            total_area,
            bbox,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collinear_and_coincident_corners_are_zero_area() {
        assert!(is_zero_area([0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]));
        assert!(is_zero_area([1.0; 3], [1.0; 3], [1.0; 3]));
        assert!(!is_zero_area([0.0; 3], [1e-9, 0.0, 0.0], [0.0, 1e-9, 0.0]));
        assert!(is_zero_area(
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [f64::NAN, 0.0, 0.0]
        ));
    }
}
