//! Feature extraction with a trained [`Model`]: for a mesh's feature points (the model's
//! farthest point samples, or the caller's vertices) the local deep features, or one of
//! the paper's baselines through the same path (the LGA-BoF alone, SI-HKS alone), with
//! what matching needs besides the features: the points' geodesic distances to each
//! other, the mesh's diameter, and the points' positions and normals (for the
//! orientation test of [`crate::matching::orient`]).

use std::sync::Arc;

use crate::error::{Error, Result};
use crate::lgabof::bof_len;
use crate::matching::zoomout::Basis;
use crate::matching::{PointSet, Surface};
use crate::model::Model;
use crate::progress::{NoProgress, Progress, Span, Tracker};
use crate::spectrum::Eigenpairs;
use crate::Mesh;

/// Which vector describes each feature point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FeatureKind {
    /// The network's output on the point's LGA-BoF (the default).
    Ldf,
    /// The LGA-BoF itself (`K(K+1)/2` values), the network's input.
    LgaBof,
    /// The SI-HKS of the point with the codebook's descriptor parameters (the paper's
    /// low-level baseline).
    Sihks,
}

/// How [`Model::extract_with`] works.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtractParams {
    /// Which vector describes each point. Default [`FeatureKind::Ldf`].
    pub kind: FeatureKind,
    /// Also compute the points' pairwise geodesic distances, positions and normals
    /// (needed by spectral matching, symmetry and the orientation test). Default true.
    /// Free for the model's own sampling (its distance fields are cached on the mesh);
    /// for other points one heat solve per point. At most [`MAX_GEOMETRY_POINTS`].
    pub geometry: bool,
    /// Also keep the mesh's spectral basis (its eigenvectors and vertex areas) with the
    /// features, which the ZoomOut refinement of matching needs
    /// ([`crate::matching::zoomout`]). Free to compute (the spectrum is cached on the
    /// mesh and shared, not copied) but it keeps `n x k` doubles alive as long as the
    /// features (the model's `k`, 100 by default: 10 MB at 12.5k vertices). Default false.
    pub basis: bool,
}

impl Default for ExtractParams {
    fn default() -> Self {
        ExtractParams {
            kind: FeatureKind::Ldf,
            geometry: true,
            basis: false,
        }
    }
}

/// The most points whose `n x n` distance matrix extraction builds (8 bytes a value:
/// 200 MB at the cap). Extraction at every vertex of a large mesh runs without geometry.
pub const MAX_GEOMETRY_POINTS: usize = 5000;

/// Sources solved together when distances come from the caller's points.
const SOURCE_CHUNK: usize = 32;

/// Features of some vertices of a mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Features {
    /// The feature points (working vertex ids).
    pub vertices: Vec<u32>,
    /// Values per feature point (the width of a row of `data`).
    pub dim: usize,
    /// `vertices.len() x dim`, row-major.
    pub data: Vec<f32>,
    /// `n x n` geodesic distances between the points, symmetrized (the mean of the two
    /// directions), zero on the diagonal; empty without geometry.
    pub distances: Vec<f64>,
    /// The mesh's geodesic diameter estimate; 0 without geometry.
    pub diameter: f64,
    /// The points' positions and unit normals: outward on a closed mesh (flipped when
    /// its corner order encloses a negative volume), by the corner order on a mesh
    /// with boundary, so meshes to be matched must then share their orientation;
    /// empty without geometry.
    pub positions: Vec<[f64; 3]>,
    /// Per point, its unit normal (see `positions`); empty without geometry.
    pub normals: Vec<[f64; 3]>,
    /// The mesh's spectrum and lumped vertex areas (working ids), when extraction was
    /// asked for them ([`ExtractParams::basis`]).
    pub basis: Option<SpectralBasis>,
    /// The [`Model::id`] of the model that made them; 0 when unknown. Matching refuses
    /// features of two different models ([`crate::matching::check_same_source`]).
    pub model_id: u64,
    /// The kind they were extracted as; `None` when unknown. Matching refuses features
    /// of two different kinds.
    pub kind: Option<FeatureKind>,
}

/// A mesh's spectral basis as features carry it: the cached eigenpairs (shared with the
/// mesh) and the lumped vertex areas.
#[derive(Clone, Debug, PartialEq)]
pub struct SpectralBasis {
    /// The mesh's cached eigenpairs (shared with the mesh, not copied).
    pub spectrum: Arc<Eigenpairs>,
    /// Lumped vertex areas, one per working vertex.
    pub mass: Arc<Vec<f64>>,
}

impl SpectralBasis {
    /// The basis as ZoomOut reads it (borrowing the eigenvectors and areas).
    pub fn basis(&self) -> Basis<'_> {
        Basis {
            eigenvectors: &self.spectrum.eigenvectors,
            width: self.spectrum.eigenvalues.len(),
            mass: &self.mass,
        }
    }
}

impl Features {
    /// Number of feature points.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Whether there is no feature point.
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// Whether the pairwise distances (and so the geometry) were computed.
    pub fn has_geometry(&self) -> bool {
        !self.distances.is_empty()
    }

    /// The view the matchers take.
    pub fn point_set(&self) -> PointSet<'_> {
        PointSet {
            features: &self.data,
            dim: self.dim,
            distances: &self.distances,
            diameter: self.diameter,
            positions: &self.positions,
            normals: &self.normals,
            surface: self.basis.as_ref().map(|b| Surface {
                basis: b.basis(),
                vertices: &self.vertices,
            }),
        }
    }
}

impl Model {
    /// The local deep features of `points` (working ids), or of the model's farthest
    /// point samples of `mesh` when `None`, with the default [`ExtractParams`].
    pub fn extract(
        &self,
        mesh: &Mesh,
        points: Option<&[u32]>,
        progress: &dyn Progress,
    ) -> Result<Features> {
        self.extract_with(mesh, points, &ExtractParams::default(), progress)
    }

    /// Features of `points` (working ids; `None`: the model's sampling) of the kind and
    /// with the geometry `params` asks for. Progress: geometry 0-50% (when asked for),
    /// then the features.
    pub fn extract_with(
        &self,
        mesh: &Mesh,
        points: Option<&[u32]>,
        params: &ExtractParams,
        progress: &dyn Progress,
    ) -> Result<Features> {
        let n = mesh.vertex_count();
        let tracker = Tracker::new(progress);
        let samples = self.samples.min(n);
        let vertices = match points {
            Some(p) => {
                if p.is_empty() {
                    return Err(Error::InvalidArgument(
                        "no feature points were given".into(),
                    ));
                }
                if let Some(&v) = p.iter().find(|&&v| v as usize >= n) {
                    return Err(Error::InvalidArgument(format!(
                        "feature point {v} is out of range (the mesh has {n} vertices)"
                    )));
                }
                p.to_vec()
            }
            None => mesh.farthest_points(samples, self.seed)?,
        };
        if params.geometry && vertices.len() > MAX_GEOMETRY_POINTS {
            return Err(Error::InvalidArgument(format!(
                "{} points: geometry (their n x n distances) is built for at most \
                 {MAX_GEOMETRY_POINTS}; extract without geometry",
                vertices.len()
            )));
        }
        let split = if params.geometry { 0.5 } else { 0.0 };
        let geometry = if params.geometry {
            let span = Span::new(&tracker, 0.0, split);
            point_geometry(mesh, &vertices, points.is_none(), samples, self.seed, &span)?
        } else {
            PointGeometry::default()
        };
        let PointGeometry {
            distances,
            diameter,
            positions,
            normals,
        } = geometry;
        tracker.check("feature extraction")?;
        let rest = Span::new(&tracker, split, 1.0 - split);
        let (dim, data) = match params.kind {
            FeatureKind::Ldf | FeatureKind::LgaBof => {
                let bags = self.codebook.lgabof(mesh, &vertices, &self.lgabof, &rest)?;
                if params.kind == FeatureKind::LgaBof {
                    (bof_len(self.codebook.size()), bags)
                } else {
                    tracker.check("feature extraction")?;
                    let cols = bof_len(self.codebook.size());
                    (
                        self.feature_dim(),
                        self.network_features(&bags, vertices.len(), cols)?,
                    )
                }
            }
            FeatureKind::Sihks => {
                let d = &self.codebook.descriptor;
                let cols = d.sihks.frequencies;
                let all = mesh.sihks(d.spectrum_k.min(n), &d.sihks, &rest)?;
                let data = vertices
                    .iter()
                    .flat_map(|&v| all[v as usize * cols..][..cols].iter().map(|&x| x as f32))
                    .collect();
                (cols, data)
            }
        };
        if !tracker.report(1.0) {
            return Err(Error::Cancelled(
                "the feature extraction was cancelled".into(),
            ));
        }
        let basis = if params.basis {
            Some(SpectralBasis {
                spectrum: mesh.spectrum(self.codebook.descriptor.spectrum_k.min(n))?,
                mass: Arc::new(mesh.operators().mass.clone()),
            })
        } else {
            None
        };
        Ok(Features {
            vertices,
            dim,
            data,
            distances,
            diameter,
            positions,
            normals,
            basis,
            model_id: self.id(),
            kind: Some(params.kind),
        })
    }
}

/// What matching needs of a set of points besides their features.
#[derive(Clone, Debug, Default)]
pub(crate) struct PointGeometry {
    pub distances: Vec<f64>,
    pub diameter: f64,
    pub positions: Vec<[f64; 3]>,
    pub normals: Vec<[f64; 3]>,
}

/// The points' symmetrized distances, the mesh's diameter, and the points' positions
/// and outward normals ([`Features`]' geometry).
pub(crate) fn point_geometry(
    mesh: &Mesh,
    vertices: &[u32],
    own_sampling: bool,
    samples: usize,
    seed: u64,
    progress: &dyn Progress,
) -> Result<PointGeometry> {
    let (distances, diameter) =
        point_distances(mesh, vertices, own_sampling, samples, seed, progress)?;
    // Outward normals whichever way the file ordered its corners, so two
    // meshes' orientation tests compare like with like. Only a closed surface
    // has an inside: an open one keeps its corner order (the sign of the
    // volume closed by cones flips as an open sheet bends).
    let outward = if mesh.report().boundary_edges == 0 && mesh.signed_volume() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let normals: Vec<[f64; 3]> = mesh
        .vertex_normals()
        .into_iter()
        .map(|n| n.map(|x| outward * x))
        .collect();
    Ok(PointGeometry {
        distances,
        diameter,
        positions: vertices
            .iter()
            .map(|&v| mesh.positions()[v as usize])
            .collect(),
        normals: vertices.iter().map(|&v| normals[v as usize]).collect(),
    })
}

/// The symmetrized `n x n` distances between `points` and the mesh's diameter: from the
/// cached fields of the model's sampling when `points` is that sampling, else by heat
/// solves from the points in chunks (only the columns at the points are kept).
fn point_distances(
    mesh: &Mesh,
    points: &[u32],
    own_sampling: bool,
    samples: usize,
    seed: u64,
    progress: &dyn Progress,
) -> Result<(Vec<f64>, f64)> {
    let n = mesh.vertex_count();
    let k = points.len();
    let mut one_way = vec![0.0f64; k * k];
    let diameter;
    if own_sampling {
        let fps = mesh.sampling(samples, seed, progress)?;
        let fields = fps
            .fields
            .as_ref()
            .expect("a cached sampling holds its fields");
        for (i, row) in one_way.chunks_exact_mut(k).enumerate() {
            for (x, &p) in row.iter_mut().zip(points) {
                *x = fields[i * n + p as usize] as f64;
            }
        }
        diameter = fps.diameter;
    } else {
        let tracker = Tracker::new(progress);
        diameter = mesh.geodesic_diameter(&NoProgress)?;
        let heat = mesh.heat_solver()?;
        let mut buffer = vec![0.0f64; SOURCE_CHUNK.min(k) * n];
        for (c, chunk) in points.chunks(SOURCE_CHUNK).enumerate() {
            tracker.check("the feature points' distances")?;
            let buf = &mut buffer[..chunk.len() * n];
            heat.distances_from_each_into(chunk, buf)?;
            for (r, field) in buf.chunks_exact(n).enumerate() {
                let row = &mut one_way[(c * SOURCE_CHUNK + r) * k..][..k];
                for (x, &p) in row.iter_mut().zip(points) {
                    *x = field[p as usize];
                }
            }
            tracker.report((c * SOURCE_CHUNK + chunk.len()) as f64 / k as f64);
        }
    }
    let mut d = vec![0.0f64; k * k];
    for i in 0..k {
        for j in 0..k {
            if i != j {
                d[i * k + j] = 0.5 * (one_way[i * k + j] + one_way[j * k + i]);
            }
        }
    }
    Ok((d, diameter))
}
