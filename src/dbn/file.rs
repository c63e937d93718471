//! A trained network in libldf's container (`crate::container`): kind `dbn`, format
//! version 1.
//!
//! | tensor | type | shape |
//! |---|---|---|
//! | `layer{l}.weights` | F32 | `[n_visible, n_hidden]`, row-major |
//! | `layer{l}.visible_bias` | F32 | `[n_visible]` |
//! | `layer{l}.hidden_bias` | F32 | `[n_hidden]` |
//!
//! Metadata: `sizes` (comma-separated layer sizes, input first), `visible`
//! (`bernoulli` or `gaussian`), `epochs_trained` (comma-separated, per layer) and every
//! training parameter under its [`DbnParams`] field name. The loader checks, beyond
//! the container's own checks, that the sizes, tensors and parameters agree and that
//! every value is finite.

use std::path::Path;

use super::{Dbn, DbnParams, Rbm, VisibleUnits};
use crate::container::{TensorData, TensorFile};
use crate::error::{try_copy, Error, Result};

/// The kind in the container's metadata.
pub const KIND: &str = "dbn";
/// The format version this build writes and the newest it reads.
pub const DBN_FORMAT_VERSION: u32 = 1;

fn list(v: &[usize]) -> String {
    v.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
}

fn parse_list(f: &TensorFile, key: &str) -> Result<Vec<usize>> {
    let text = f.meta(key)?;
    text.split(',')
        .map(|t| t.trim().parse::<usize>())
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|_| {
            Error::Format(format!(
                "dbn file: metadata '{key}' = '{text}' is not a list of sizes"
            ))
        })
}

fn visible_name(v: VisibleUnits) -> &'static str {
    match v {
        VisibleUnits::Bernoulli => "bernoulli",
        VisibleUnits::Gaussian => "gaussian",
    }
}

impl Dbn {
    /// The network as a container file.
    pub fn to_file(&self) -> TensorFile {
        let mut f = TensorFile::new(KIND, DBN_FORMAT_VERSION);
        let mut sizes = vec![self.input_dim()];
        sizes.extend(self.layers.iter().map(Rbm::n_hidden));
        let p = &self.params;
        f.set_meta("sizes", list(&sizes));
        f.set_meta("visible", visible_name(p.visible));
        f.set_meta("epochs_trained", list(&self.epochs_trained));
        f.set_meta("learning_rate", p.learning_rate);
        f.set_meta("initial_momentum", p.initial_momentum);
        f.set_meta("final_momentum", p.final_momentum);
        f.set_meta("momentum_epochs", p.momentum_epochs);
        f.set_meta("weight_decay", p.weight_decay);
        f.set_meta("init_scale", p.init_scale);
        f.set_meta("batch_size", p.batch_size);
        f.set_meta("epochs", p.epochs);
        f.set_meta("cd_k", p.cd_k);
        f.set_meta("holdout_fraction", p.holdout_fraction);
        f.set_meta("patience", p.patience);
        f.set_meta("seed", p.seed);
        for (l, r) in self.layers.iter().enumerate() {
            let (v, h) = (r.n_visible(), r.n_hidden());
            f.put(
                &format!("layer{l}.weights"),
                &[v, h],
                TensorData::F32(r.weights().to_vec()),
            );
            f.put(
                &format!("layer{l}.visible_bias"),
                &[v],
                TensorData::F32(r.visible_bias().to_vec()),
            );
            f.put(
                &format!("layer{l}.hidden_bias"),
                &[h],
                TensorData::F32(r.hidden_bias().to_vec()),
            );
        }
        f
    }

    /// The network in a container file (checked: sizes, shapes, values).
    pub fn from_file(f: &TensorFile) -> Result<Dbn> {
        if f.kind() != KIND {
            return Err(Error::Format(format!(
                "a '{}' file is not a dbn file",
                f.kind()
            )));
        }
        let sizes = parse_list(f, "sizes")?;
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(Error::Format(format!(
                "dbn file: layer sizes {sizes:?} (need an input and at least one layer, none 0)"
            )));
        }
        let visible = match f.meta("visible")? {
            "bernoulli" => VisibleUnits::Bernoulli,
            "gaussian" => VisibleUnits::Gaussian,
            other => {
                return Err(Error::Format(format!(
                    "dbn file: unknown visible units '{other}'"
                )))
            }
        };
        let epochs_trained = parse_list(f, "epochs_trained")?;
        let params = DbnParams {
            hidden: sizes[1..].to_vec(),
            visible,
            learning_rate: f.meta_parse("learning_rate")?,
            initial_momentum: f.meta_parse("initial_momentum")?,
            final_momentum: f.meta_parse("final_momentum")?,
            momentum_epochs: f.meta_parse("momentum_epochs")?,
            weight_decay: f.meta_parse("weight_decay")?,
            init_scale: f.meta_parse("init_scale")?,
            batch_size: f.meta_parse("batch_size")?,
            epochs: f.meta_parse("epochs")?,
            cd_k: f.meta_parse("cd_k")?,
            holdout_fraction: f.meta_parse("holdout_fraction")?,
            patience: f.meta_parse("patience")?,
            seed: f.meta_parse("seed")?,
        };
        params
            .validate()
            .map_err(|e| Error::Format(format!("dbn file: stored parameters: {e}")))?;
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        for (l, w) in sizes.windows(2).enumerate() {
            let (v, h) = (w[0], w[1]);
            if v.checked_mul(h).is_none_or(|n| n > isize::MAX as usize / 4) {
                return Err(Error::Format(format!(
                    "dbn file: layer {l} size {v} x {h} overflows"
                )));
            }
            let weights = try_copy(f.f32(&format!("layer{l}.weights"), &[v, h])?)?;
            let a = try_copy(f.f32(&format!("layer{l}.visible_bias"), &[v])?)?;
            let c = try_copy(f.f32(&format!("layer{l}.hidden_bias"), &[h])?)?;
            let units = if l == 0 {
                visible
            } else {
                VisibleUnits::Bernoulli
            };
            let rbm = Rbm::from_parts(units, v, h, weights, a, c)
                .map_err(|e| Error::Format(format!("dbn file: layer {l}: {e}")))?;
            layers.push(rbm);
        }
        if epochs_trained.len() != layers.len() {
            return Err(Error::Format(format!(
                "dbn file: {} epoch counts for {} layers",
                epochs_trained.len(),
                layers.len()
            )));
        }
        Dbn::from_layers(layers, params, epochs_trained)
    }

    /// Writes the network to `path` (atomically: a temporary sibling, then a rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        self.to_file().save(path)
    }

    /// Reads a network written by [`Dbn::save`]; refuses truncated, corrupted, foreign,
    /// newer-version and inconsistent files (`Format`, `Unsupported`, `Io`).
    pub fn load(path: &Path) -> Result<Dbn> {
        let f = TensorFile::load(path, KIND, DBN_FORMAT_VERSION)?;
        Dbn::from_file(&f).map_err(|e| match e {
            Error::Format(m) => Error::Format(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// The network as the bytes of its file.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        self.to_file().to_bytes()
    }

    /// The network of a file's bytes (refusing a truncated, corrupted or future file).
    pub fn from_bytes(bytes: &[u8]) -> Result<Dbn> {
        Dbn::from_file(&TensorFile::from_bytes(bytes, KIND, DBN_FORMAT_VERSION)?)
    }
}
