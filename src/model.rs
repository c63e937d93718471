//! A trained model: a codebook, a DBN on its LGA-BoFs, and the extraction parameters
//! (feature points per shape, their seed, the LGA-BoF parameters), trained from a set
//! of meshes as the paper does (method.md §2-4) and saved as one file of kind `model`
//! holding the two parts (`codebook.*`, `dbn.*`).
//!
//! Extraction with a model is in [`crate::extract`].

use std::path::Path;

use crate::codebook::{Codebook, CodebookParams};
use crate::container::TensorFile;
use crate::dbn::{Dbn, DbnObserver, DbnParams};
use crate::error::{Error, Result};
use crate::lgabof::{bof_len, BofWeighting, LgaBofParams};
use crate::progress::{NoProgress, Progress, Span, Tracker};
use crate::Mesh;

pub const MODEL_KIND: &str = "model";
/// The model format this build writes and the newest it reads.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// How [`Model::train`] works.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelParams {
    pub codebook: CodebookParams,
    pub dbn: DbnParams,
    /// Feature points per shape (farthest point samples). Default 400.
    pub samples: usize,
    /// Their seed. Default 0 (the sampling the AGD and diameter also use, so it is
    /// computed once per mesh).
    pub seed: u64,
    pub lgabof: LgaBofParams,
}

impl Default for ModelParams {
    fn default() -> Self {
        ModelParams {
            codebook: CodebookParams::default(),
            dbn: DbnParams::default(),
            samples: crate::geodesic::DEFAULT_SAMPLES,
            seed: 0,
            lgabof: LgaBofParams::default(),
        }
    }
}

/// A codebook and a network that runs on its bags.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    pub codebook: Codebook,
    pub dbn: Dbn,
    pub samples: usize,
    pub seed: u64,
    pub lgabof: LgaBofParams,
}

impl Model {
    /// Words from the meshes' vertices, `samples` FPS points per mesh, their LGA-BoFs,
    /// the DBN on those. Progress: codebook 0-40%, bags 40-60%, network 60-100%.
    pub fn train(meshes: &[&Mesh], params: &ModelParams, progress: &dyn Progress) -> Result<Model> {
        if params.samples == 0 {
            return Err(Error::InvalidArgument("samples must be at least 1".into()));
        }
        params.lgabof.validate()?;
        params.dbn.validate()?;
        let tracker = Tracker::new(progress);
        let codebook = Codebook::train(meshes, &params.codebook, &Span::new(&tracker, 0.0, 0.4))?;
        let mut bags = Vec::new();
        for (i, mesh) in meshes.iter().enumerate() {
            tracker.check("model training")?;
            let points =
                mesh.farthest_points(params.samples.min(mesh.vertex_count()), params.seed)?;
            bags.extend(codebook.lgabof(mesh, &points, &params.lgabof, &NoProgress)?);
            tracker.report(0.4 + 0.2 * (i + 1) as f64 / meshes.len() as f64);
        }
        let cols = bof_len(codebook.size());
        let rows = bags.len() / cols;
        struct Watch<'a>(Span<'a, 'a>);
        impl DbnObserver for Watch<'_> {
            fn progress(&self, fraction: f64) -> bool {
                self.0.report(fraction)
            }
        }
        let dbn = Dbn::train(
            &bags,
            rows,
            cols,
            &params.dbn,
            &Watch(Span::new(&tracker, 0.6, 0.4)),
        )?;
        tracker.report(1.0);
        Model::from_parts(
            codebook,
            dbn,
            params.samples,
            params.seed,
            params.lgabof.clone(),
        )
    }

    /// A model from a codebook and a network trained apart; the network must take the
    /// codebook's bags.
    pub fn from_parts(
        codebook: Codebook,
        dbn: Dbn,
        samples: usize,
        seed: u64,
        lgabof: LgaBofParams,
    ) -> Result<Model> {
        if matches!(
            codebook.descriptor.kind,
            crate::codebook::descriptor::DescriptorKind::Custom(_)
        ) {
            return Err(Error::InvalidArgument(
                "the codebook's words are of caller-computed descriptors: a model extracts \
                 from meshes, so its codebook must use a mesh descriptor"
                    .into(),
            ));
        }
        let want = bof_len(codebook.size());
        if dbn.input_dim() != want {
            return Err(Error::InvalidArgument(format!(
                "the network takes {} inputs, the codebook's bags have {want}",
                dbn.input_dim()
            )));
        }
        if samples == 0 {
            return Err(Error::InvalidArgument("samples must be at least 1".into()));
        }
        lgabof.validate()?;
        Ok(Model {
            codebook,
            dbn,
            samples,
            seed,
            lgabof,
        })
    }

    pub fn to_file(&self) -> TensorFile {
        let mut f = TensorFile::new(MODEL_KIND, MODEL_FORMAT_VERSION);
        f.insert_prefixed("codebook.", &self.codebook.to_file());
        f.insert_prefixed("dbn.", &self.dbn.to_file());
        f.set_meta("samples", self.samples);
        f.set_meta("seed", self.seed);
        f.set_meta("lgabof_radius", self.lgabof.radius);
        f.set_meta("lgabof_k_gd", self.lgabof.k_gd);
        f.set_meta(
            "lgabof_weighting",
            match self.lgabof.weighting {
                BofWeighting::Area => "area",
                BofWeighting::Plain => "plain",
            },
        );
        f.set_meta(
            "lgabof_nodes_per_ball",
            self.lgabof.nodes_per_ball.unwrap_or(0),
        );
        f
    }

    pub fn from_file(f: &TensorFile) -> Result<Model> {
        let codebook = Codebook::from_file(&f.extract_prefixed(
            "codebook.",
            crate::codebook::file::KIND,
            crate::codebook::file::CODEBOOK_FORMAT_VERSION,
        )?)?;
        let dbn = Dbn::from_file(&f.extract_prefixed(
            "dbn.",
            crate::dbn::file::KIND,
            crate::dbn::file::DBN_FORMAT_VERSION,
        )?)?;
        let weighting = match f.meta("lgabof_weighting")? {
            "area" => BofWeighting::Area,
            "plain" => BofWeighting::Plain,
            other => {
                return Err(Error::Format(format!(
                    "model file: unknown LGA-BoF weighting '{other}'"
                )))
            }
        };
        let nodes: usize = f.meta_parse("lgabof_nodes_per_ball")?;
        let lgabof = LgaBofParams {
            radius: f.meta_parse("lgabof_radius")?,
            k_gd: f.meta_parse("lgabof_k_gd")?,
            weighting,
            nodes_per_ball: (nodes > 0).then_some(nodes),
        };
        Model::from_parts(
            codebook,
            dbn,
            f.meta_parse("samples")?,
            f.meta_parse("seed")?,
            lgabof,
        )
        .map_err(|e| Error::Format(format!("model file: {}", e.message())))
    }

    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        self.to_file().save(path.as_ref())
    }

    pub fn load(path: impl AsRef<Path>) -> Result<Model> {
        Model::from_file(&TensorFile::load(
            path.as_ref(),
            MODEL_KIND,
            MODEL_FORMAT_VERSION,
        )?)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Model> {
        Model::from_file(&TensorFile::from_bytes(
            bytes,
            MODEL_KIND,
            MODEL_FORMAT_VERSION,
        )?)
    }
}
