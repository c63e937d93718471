//! A trained model: a codebook, a DBN on its LGA-BoFs, and the extraction parameters
//! (feature points per shape, their seed, the LGA-BoF parameters), trained from a set
//! of meshes as the paper does (method.md §2-4) and saved as one file of kind `model`
//! holding the two parts (`codebook.*`, `dbn.*`).
//!
//! Extraction with a model is in [`crate::extract`]. A model's network can be
//! fine-tuned for correspondence after its pretraining ([`crate::finetune`]): the file
//! then also holds the fine-tuned encoder (`encoder.*`) and how it was trained.

use std::path::Path;

use crate::codebook::{Codebook, CodebookParams};
use crate::container::{TensorData, TensorFile};
use crate::dbn::encoder::{Activation, Dense, Encoder};
use crate::dbn::{Dbn, DbnObserver, DbnParams};
use crate::error::{try_copy, Error, Result};
use crate::finetune::{
    check_supervision, fine_tune, templates_of, ShapePoints, Supervision, TrainingMode, Tuned,
    TuningParams,
};
use crate::lgabof::{bof_len, BofWeighting, LgaBofParams};
use crate::progress::{NoProgress, Progress, Span, Tracker};
use crate::Mesh;

/// The kind a model file names in its metadata ([`crate::container::TensorFile::kind`]).
pub const MODEL_KIND: &str = "model";
/// The model format this build writes and the newest it reads. Version 2 added the
/// training record and the fine-tuned encoder; version 1 files load as unsupervised.
pub const MODEL_FORMAT_VERSION: u32 = 2;

/// How a model's network was trained, as its file records it.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingRecord {
    /// Unsupervised, supervised or self-supervised.
    pub mode: TrainingMode,
    /// Training shapes (meshes) of the fine-tuning; 0 when unsupervised or unknown.
    pub shapes: usize,
    /// Rounds of fine-tuning (self-supervised: matching then tuning); 0 when none.
    pub rounds: usize,
    /// Ordered pairs with correspondences that fine-tuning drew from.
    pub pairs: usize,
    /// The last round's mean loss per block of [`crate::dbn::metric::LOSS_BLOCK`] steps.
    pub losses: Vec<f64>,
}

impl TrainingRecord {
    /// The encoder fine-tuning made and the record of how, for `shapes` meshes.
    fn of(mode: TrainingMode, shapes: usize, tuned: Tuned) -> (Option<Encoder>, TrainingRecord) {
        let record = TrainingRecord {
            mode,
            shapes,
            rounds: tuned.rounds,
            pairs: tuned.pairs,
            losses: tuned.trace.losses,
        };
        (Some(tuned.encoder), record)
    }
}

impl Default for TrainingRecord {
    fn default() -> Self {
        TrainingRecord {
            mode: TrainingMode::Unsupervised,
            shapes: 0,
            rounds: 0,
            pairs: 0,
            losses: Vec::new(),
        }
    }
}

/// How [`Model::train`] works.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelParams {
    /// The codebook's training: descriptors, scaling, clustering.
    pub codebook: CodebookParams,
    /// The network's training on the training shapes' LGA-BoFs.
    pub dbn: DbnParams,
    /// Feature points per shape (farthest point samples). Default 400.
    pub samples: usize,
    /// Their seed. Default 0 (the sampling the AGD and diameter also use, so it is
    /// computed once per mesh).
    pub seed: u64,
    /// How the LGA-BoF of each feature point is built (its radius and nodes).
    pub lgabof: LgaBofParams,
    /// Fine-tuning after the pretraining. Default: none (`TrainingMode::Unsupervised`).
    pub tuning: TuningParams,
}

impl Default for ModelParams {
    fn default() -> Self {
        ModelParams {
            codebook: CodebookParams::default(),
            dbn: DbnParams::default(),
            samples: crate::geodesic::DEFAULT_SAMPLES,
            seed: 0,
            lgabof: LgaBofParams::default(),
            tuning: TuningParams::default(),
        }
    }
}

/// A codebook and a network that runs on its bags.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// The scaling and the words the bags are built on.
    pub codebook: Codebook,
    /// The pretrained network (the paper's LDF is its output).
    pub dbn: Dbn,
    /// The fine-tuned encoder, when the model was fine-tuned: it, not `dbn`, then makes
    /// the model's local deep features.
    pub encoder: Option<Encoder>,
    /// How the network was trained (as the model's file records it).
    pub training: TrainingRecord,
    /// Feature points per shape (farthest point samples) extraction takes by default.
    pub samples: usize,
    /// Their seed.
    pub seed: u64,
    /// The LGA-BoF parameters the model's network was trained on (extraction uses the
    /// same).
    pub lgabof: LgaBofParams,
    /// The content hash ([`Model::id`]), set by every constructor (`with_id`).
    id: crate::identity::Identity,
}

impl Model {
    /// The model's identity: a 64-bit content hash (FNV-1a, never 0) of what
    /// [`Model::to_file`] holds (codebook, network, fine-tuned encoder, training record,
    /// parameters), computed when the model is trained, fine-tuned, loaded or made from
    /// parts; a saved and reloaded model has the same id. Carried by its features
    /// ([`crate::extract::Features::model_id`]) so matching refuses features of two
    /// different models. (The fields are public: a model edited in place keeps the id
    /// of what it was made as; rebuild it with `Model::from_file(&m.to_file())` for a
    /// fresh one.)
    pub fn id(&self) -> u64 {
        self.id.0
    }

    /// The model with its id computed from its content.
    fn with_id(mut self) -> Model {
        self.id = crate::identity::Identity(self.to_file().content_hash());
        self
    }

    /// Words from the meshes' vertices, `samples` FPS points per mesh, their LGA-BoFs,
    /// the DBN on those, then the fine-tuning `params.tuning` asks for (the
    /// self-supervised mode needs no ground truth; the supervised one needs
    /// [`Model::train_with`]). Progress: codebook 0-40%, bags 40-60%, network 60-100%
    /// (fine-tuned: codebook 0-30%, bags 30-45%, network 45-70%, fine-tuning 70-100%).
    pub fn train(meshes: &[&Mesh], params: &ModelParams, progress: &dyn Progress) -> Result<Model> {
        Model::train_with(meshes, &Supervision::default(), params, progress)
    }

    /// [`Model::train`] with the ground truth of supervised fine-tuning (or template
    /// groups for the self-supervised mode). Errors besides training's: a supervision
    /// that does not fit the meshes (a correspondence array of another length than its
    /// mesh's input vertex count, fewer than two meshes with one, a group count other
    /// than the mesh count, correspondences without the supervised mode), checked
    /// before any work.
    pub fn train_with(
        meshes: &[&Mesh],
        supervision: &Supervision,
        params: &ModelParams,
        progress: &dyn Progress,
    ) -> Result<Model> {
        check_samples(params.samples)?;
        params.lgabof.validate()?;
        params.dbn.validate()?;
        params.tuning.validate()?;
        let mode = params.tuning.mode;
        let inputs: Vec<usize> = meshes.iter().map(|m| m.input_vertex_count()).collect();
        let groups = check_supervision(supervision, &inputs, mode)?;
        let tuned = mode != TrainingMode::Unsupervised;
        let (cb, bg, nw) = if tuned {
            (0.3, 0.15, 0.25)
        } else {
            (0.4, 0.2, 0.4)
        };
        let tracker = Tracker::new(progress);
        let codebook = Codebook::train(meshes, &params.codebook, &Span::new(&tracker, 0.0, cb))?;
        let mut bags = Vec::new();
        let mut shapes = Vec::new();
        for (i, mesh) in meshes.iter().enumerate() {
            tracker.check("model training")?;
            let samples = params.samples.min(mesh.vertex_count());
            let points = mesh.farthest_points(samples, params.seed)?;
            let b = codebook.lgabof(mesh, &points, &params.lgabof, &NoProgress)?;
            if tuned {
                let c = supervision.correspondences.get(i).copied().flatten();
                shapes.push(shape_points(
                    mesh,
                    &points,
                    b.clone(),
                    c,
                    samples,
                    params.seed,
                )?);
            }
            bags.extend(b);
            tracker.report(cb + bg * (i + 1) as f64 / meshes.len() as f64);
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
            &Watch(Span::new(&tracker, cb + bg, nw)),
        )?;
        drop(bags);
        let mut model = Model::from_parts(
            codebook,
            dbn,
            params.samples,
            params.seed,
            params.lgabof.clone(),
        )?;
        if tuned {
            let t = &params.tuning.tune;
            let start = Encoder::from_dbn(&model.dbn, t.layers, t.head, true, t.seed)?;
            let span = Span::new(&tracker, cb + bg + nw, 1.0 - (cb + bg + nw));
            let tuned = fine_tune(start, &shapes, &groups, &params.tuning, &span)?;
            (model.encoder, model.training) = TrainingRecord::of(mode, meshes.len(), tuned);
        }
        tracker.report(1.0);
        tracker.check("model training")?;
        Ok(model.with_id())
    }

    /// The features per point the model's network makes: the fine-tuned encoder's
    /// outputs when there is one, else the pretrained network's.
    pub fn feature_dim(&self) -> usize {
        match &self.encoder {
            Some(e) => e.output_dim(),
            None => self.dbn.output_dim(),
        }
    }

    /// The local deep features of `n_rows` LGA-BoFs (row-major, `n_cols` =
    /// `K (K + 1) / 2` values each): `n_rows x feature_dim()` values.
    pub fn network_features(&self, bags: &[f32], n_rows: usize, n_cols: usize) -> Result<Vec<f32>> {
        let Some(e) = &self.encoder else {
            return self.dbn.forward(bags, n_rows, n_cols);
        };
        // The same checks as the pretrained network's (sizes, finite, [0, 1]).
        self.dbn.check_input(bags, n_rows, n_cols)?;
        let mut out = crate::error::try_zeroed(
            n_rows
                .checked_mul(e.output_dim())
                .ok_or_else(|| Error::TooLarge("the features overflow".into()))?,
            "the features",
        )?;
        e.forward_into(bags, &mut out);
        Ok(out)
    }

    /// This model's network fine-tuned on `meshes` as `tuning` asks (its codebook,
    /// pretrained network and extraction parameters kept): what [`Model::train_with`]
    /// does after the pretraining, for a model trained or loaded before. An already
    /// fine-tuned model is tuned again from its pretrained network.
    pub fn fine_tune(
        &self,
        meshes: &[&Mesh],
        supervision: &Supervision,
        tuning: &TuningParams,
        progress: &dyn Progress,
    ) -> Result<Model> {
        tuning.validate()?;
        let inputs: Vec<usize> = meshes.iter().map(|m| m.input_vertex_count()).collect();
        let groups = check_supervision(supervision, &inputs, tuning.mode)?;
        let mut model = Model {
            encoder: None,
            training: TrainingRecord::default(),
            ..self.clone()
        };
        if tuning.mode == TrainingMode::Unsupervised {
            return Ok(model.with_id());
        }
        if meshes.is_empty() {
            return Err(Error::InvalidArgument("no meshes to fine-tune on".into()));
        }
        let tracker = Tracker::new(progress);
        let mut shapes = Vec::with_capacity(meshes.len());
        for (i, mesh) in meshes.iter().enumerate() {
            tracker.check("fine-tuning")?;
            let samples = self.samples.min(mesh.vertex_count());
            let points = mesh.farthest_points(samples, self.seed)?;
            let bags = self
                .codebook
                .lgabof(mesh, &points, &self.lgabof, &NoProgress)?;
            let c = supervision.correspondences.get(i).copied().flatten();
            shapes.push(shape_points(mesh, &points, bags, c, samples, self.seed)?);
            tracker.report(0.2 * (i + 1) as f64 / meshes.len() as f64);
        }
        let t = &tuning.tune;
        let start = Encoder::from_dbn(&self.dbn, t.layers, t.head, true, t.seed)?;
        let tuned = fine_tune(
            start,
            &shapes,
            &groups,
            tuning,
            &Span::new(&tracker, 0.2, 0.8),
        )?;
        (model.encoder, model.training) = TrainingRecord::of(tuning.mode, meshes.len(), tuned);
        tracker.report(1.0);
        tracker.check("fine-tuning")?;
        Ok(model.with_id())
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
        check_samples(samples)?;
        lgabof.validate()?;
        Ok(Model {
            codebook,
            dbn,
            encoder: None,
            training: TrainingRecord::default(),
            samples,
            seed,
            lgabof,
            id: crate::identity::Identity::default(),
        }
        .with_id())
    }

    /// The model as a file: named tensors and metadata ([`crate::container`]).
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
        let t = &self.training;
        f.set_meta("training_mode", t.mode.name());
        f.set_meta("training_shapes", t.shapes);
        f.set_meta("training_rounds", t.rounds);
        f.set_meta("training_pairs", t.pairs);
        if !t.losses.is_empty() {
            f.put(
                "training.losses",
                &[t.losses.len()],
                TensorData::F64(t.losses.clone()),
            );
        }
        if let Some(e) = &self.encoder {
            f.set_meta("encoder_layers", e.layers.len());
            f.set_meta("encoder_normalize", u8::from(e.normalize));
            for (l, d) in e.layers.iter().enumerate() {
                let act = match d.activation {
                    Activation::Sigmoid => "sigmoid",
                    Activation::Linear => "linear",
                };
                f.set_meta(&format!("encoder_activation_{l}"), act);
                f.put(
                    &format!("encoder.{l}.weight"),
                    &[d.n_in, d.n_out],
                    TensorData::F32(d.weights.clone()),
                );
                f.put(
                    &format!("encoder.{l}.bias"),
                    &[d.n_out],
                    TensorData::F32(d.bias.clone()),
                );
            }
        }
        f
    }

    /// The training record and fine-tuned encoder of a file (version 1: none).
    fn tuning_from_file(f: &TensorFile, dbn: &Dbn) -> Result<(TrainingRecord, Option<Encoder>)> {
        if f.version() < 2 {
            return Ok((TrainingRecord::default(), None));
        }
        let mode_name = f.meta("training_mode")?;
        let mode = TrainingMode::from_name(mode_name).ok_or_else(|| {
            Error::Format(format!(
                "model file: unknown training mode '{mode_name}' (this libldf knows \
                 unsupervised, supervised, self)"
            ))
        })?;
        let record = TrainingRecord {
            mode,
            shapes: f.meta_parse("training_shapes")?,
            rounds: f.meta_parse("training_rounds")?,
            pairs: f.meta_parse("training_pairs")?,
            losses: match f.shape("training.losses") {
                Ok(&[n]) => try_copy(f.f64("training.losses", &[n])?)?,
                Ok(shape) => {
                    return Err(Error::Format(format!(
                        "model file: training.losses has shape {shape:?}, not one axis"
                    )))
                }
                Err(_) => Vec::new(),
            },
        };
        if mode == TrainingMode::Unsupervised {
            return Ok((record, None));
        }
        let layers: usize = f.meta_parse("encoder_layers")?;
        if layers == 0 || layers > dbn.layers().len() + 1 {
            return Err(Error::Format(format!(
                "model file: encoder_layers is {layers}; the network has {} layers (at most \
                 one more is allowed, the head)",
                dbn.layers().len()
            )));
        }
        let normalize = match f.meta("encoder_normalize")? {
            "0" => false,
            "1" => true,
            other => {
                return Err(Error::Format(format!(
                    "model file: encoder_normalize is '{other}', not 0 or 1"
                )))
            }
        };
        let mut dense = Vec::with_capacity(layers);
        let mut n_in = dbn.input_dim();
        for l in 0..layers {
            let activation = match f.meta(&format!("encoder_activation_{l}"))? {
                "sigmoid" => Activation::Sigmoid,
                "linear" => Activation::Linear,
                other => {
                    return Err(Error::Format(format!(
                        "model file: encoder layer {l} has an unknown activation '{other}'"
                    )))
                }
            };
            let shape = f.shape(&format!("encoder.{l}.weight"))?.to_vec();
            if shape.len() != 2 || shape[0] != n_in || shape[1] == 0 {
                return Err(Error::Format(format!(
                    "model file: encoder layer {l}'s weights have shape {shape:?}; {n_in} \
                     inputs expected"
                )));
            }
            let n_out = shape[1];
            dense.push(Dense {
                n_in,
                n_out,
                weights: try_copy(f.f32(&format!("encoder.{l}.weight"), &[n_in, n_out])?)?,
                bias: try_copy(f.f32(&format!("encoder.{l}.bias"), &[n_out])?)?,
                activation,
            });
            n_in = n_out;
        }
        let encoder = Encoder::new(dense, normalize)
            .map_err(|e| Error::Format(format!("model file: {}", e.message())))?;
        Ok((record, Some(encoder)))
    }

    /// The model a file holds; a format error for a file of another kind, a future version,
    /// or inconsistent tensors.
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
        let (training, encoder) = Model::tuning_from_file(f, &dbn)?;
        let mut model = Model::from_parts(
            codebook,
            dbn,
            f.meta_parse("samples")?,
            f.meta_parse("seed")?,
            lgabof,
        )
        .map_err(|e| Error::Format(format!("model file: {}", e.message())))?;
        model.training = training;
        model.encoder = encoder;
        Ok(model.with_id())
    }

    /// Writes the model file ([`Model::to_file`]) to `path`.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        self.to_file().save(path.as_ref())
    }

    /// Reads a model file written by [`Model::save`] (refusing a truncated, corrupted or
    /// future file).
    pub fn load(path: impl AsRef<Path>) -> Result<Model> {
        Model::from_file(&TensorFile::load(
            path.as_ref(),
            MODEL_KIND,
            MODEL_FORMAT_VERSION,
        )?)
    }

    /// As [`Model::load`], from the bytes of a model file.
    pub fn from_bytes(bytes: &[u8]) -> Result<Model> {
        Model::from_file(&TensorFile::from_bytes(
            bytes,
            MODEL_KIND,
            MODEL_FORMAT_VERSION,
        )?)
    }
}

/// Feature points per shape: at least 1, at most what extraction builds geometry for
/// ([`crate::extract::MAX_GEOMETRY_POINTS`]), so a model file cannot ask for more.
fn check_samples(samples: usize) -> Result<()> {
    let max = crate::extract::MAX_GEOMETRY_POINTS;
    if !(1..=max).contains(&samples) {
        return Err(Error::InvalidArgument(format!(
            "samples is {samples}: use 1 to {max}"
        )));
    }
    Ok(())
}

/// A training mesh's feature points as fine-tuning needs them: their bags, geometry
/// (from the cached sampling), and template indices.
fn shape_points(
    mesh: &Mesh,
    points: &[u32],
    bags: Vec<f32>,
    correspondence: Option<&[u32]>,
    samples: usize,
    seed: u64,
) -> Result<ShapePoints> {
    let fps = mesh.sampling(samples, seed, &NoProgress)?;
    let geometry = crate::extract::point_geometry(mesh, points, true, samples, seed, &NoProgress)?;
    let (template_of_point, point_of_template) = templates_of(
        correspondence,
        mesh.to_input(),
        points,
        &fps.owner,
        &fps.min_distance,
    );
    Ok(ShapePoints {
        bags,
        geometry,
        template_of_point,
        point_of_template,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codebook::kmeans::ClusterParams;
    use crate::shapes::icosphere;

    fn small_model() -> Model {
        let (p, t) = icosphere(2);
        let mesh = Mesh::new(&p, &t).unwrap();
        let params = ModelParams {
            codebook: CodebookParams {
                clustering: ClusterParams {
                    k: 5,
                    ..ClusterParams::default()
                },
                ..CodebookParams::default()
            },
            dbn: DbnParams {
                hidden: vec![8, 4],
                epochs: 2,
                ..DbnParams::default()
            },
            samples: 20,
            ..ModelParams::default()
        };
        Model::train(&[&mesh], &params, &NoProgress).unwrap()
    }

    /// What the version-1 writer (before fine-tuning existed) put in a model file.
    fn version_1_file(m: &Model) -> TensorFile {
        let mut f = TensorFile::new(MODEL_KIND, 1);
        f.insert_prefixed("codebook.", &m.codebook.to_file());
        f.insert_prefixed("dbn.", &m.dbn.to_file());
        f.set_meta("samples", m.samples);
        f.set_meta("seed", m.seed);
        f.set_meta("lgabof_radius", m.lgabof.radius);
        f.set_meta("lgabof_k_gd", m.lgabof.k_gd);
        f.set_meta("lgabof_weighting", "area");
        f.set_meta(
            "lgabof_nodes_per_ball",
            m.lgabof.nodes_per_ball.unwrap_or(0),
        );
        f
    }

    #[test]
    fn a_version_1_file_loads_as_an_unsupervised_model() {
        let m = small_model();
        let bytes = version_1_file(&m).to_bytes().unwrap();
        let loaded = Model::from_bytes(&bytes).unwrap();
        assert_eq!(loaded, m);
        assert_eq!(loaded.training.mode, TrainingMode::Unsupervised);
        assert!(loaded.encoder.is_none());
    }

    #[test]
    fn a_file_claiming_an_unknown_mode_or_a_broken_encoder_is_refused() {
        let mut m = small_model();
        m.encoder = Some(Encoder::from_dbn(&m.dbn, 0, 3, true, 0).unwrap());
        m.training.mode = TrainingMode::Supervised;
        let good = m.to_file();
        assert_eq!(Model::from_file(&good).unwrap(), m);
        let mut f = good.clone();
        f.set_meta("training_mode", "clairvoyant");
        let e = Model::from_file(&f).unwrap_err();
        assert!(
            matches!(e, Error::Format(_)) && e.message().contains("clairvoyant"),
            "{e}"
        );
        let mut f = good.clone();
        f.set_meta("encoder_activation_1", "relu");
        let e = Model::from_file(&f).unwrap_err();
        assert!(e.message().contains("relu"), "{e}");
        let mut f = good.clone();
        f.set_meta("encoder_layers", 9);
        let e = Model::from_file(&f).unwrap_err();
        assert!(e.message().contains("encoder_layers"), "{e}");
        let mut f = good.clone();
        f.set_meta("samples", u64::MAX);
        let e = Model::from_file(&f).unwrap_err();
        assert!(
            matches!(e, Error::Format(_)) && e.message().contains("samples"),
            "{e}"
        );
        let mut f = good;
        f.put("encoder.2.weight", &[5, 3], TensorData::F32(vec![0.0; 15]));
        let e = Model::from_file(&f).unwrap_err();
        assert!(e.message().contains("encoder layer 2"), "{e}");
    }
}
