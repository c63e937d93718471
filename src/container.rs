//! The file container of everything libldf trains (codebooks, networks, models): a
//! safetensors file, so Python (`safetensors`, numpy) and other tools read it as named
//! little-endian tensors, with string metadata that says what it is:
//!
//! | key | value |
//! |---|---|
//! | `format` | `libldf` (anything else is a foreign file) |
//! | `kind` | `codebook`, `dbn`, `model`, ... |
//! | `format_version` | the kind's format version, an integer |
//! | `checksum` | CRC-32 (hex) of the other metadata and every tensor's name, type, shape and bytes |
//! | *others* | the parameters the kind needs to reproduce its use, as decimal text |
//!
//! The loader refuses, with a status and a message, a file that is truncated or
//! corrupted (safetensors' own header validation, then the checksum), foreign (no
//! `format = libldf`, or another kind), or from a newer format version than this build
//! reads (`Error::Unsupported`). Saving writes a sibling temporary file and renames it,
//! so an interrupted save never leaves a half-written file under the final name.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;
use std::str::FromStr;
use std::sync::atomic::{AtomicU64, Ordering};

use safetensors::tensor::{Dtype, SafeTensors};

use crate::error::{try_copy, Error, Result};

const FORMAT: &str = "libldf";
const KEY_FORMAT: &str = "format";
const KEY_KIND: &str = "kind";
const KEY_VERSION: &str = "format_version";
const KEY_CHECKSUM: &str = "checksum";

/// One tensor's values, row-major.
#[derive(Debug, Clone, PartialEq)]
pub enum TensorData {
    /// Single-precision floats.
    F32(Vec<f32>),
    /// Double-precision floats.
    F64(Vec<f64>),
    /// 32-bit unsigned integers.
    U32(Vec<u32>),
}

impl TensorData {
    fn len(&self) -> usize {
        match self {
            TensorData::F32(v) => v.len(),
            TensorData::F64(v) => v.len(),
            TensorData::U32(v) => v.len(),
        }
    }

    fn dtype(&self) -> Dtype {
        match self {
            TensorData::F32(_) => Dtype::F32,
            TensorData::F64(_) => Dtype::F64,
            TensorData::U32(_) => Dtype::U32,
        }
    }

    fn to_le_bytes(&self) -> Vec<u8> {
        match self {
            TensorData::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            TensorData::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            TensorData::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }

    /// The values of a stored tensor, or `None` for a type libldf never writes. The
    /// values are allocated fallibly: a file that fits in memory as bytes but not twice
    /// over (its bytes and its values) gives [`Error::TooLarge`], not an abort.
    fn from_le_bytes(dtype: Dtype, bytes: &[u8], name: &str) -> Result<Option<TensorData>> {
        fn decode<T, const N: usize>(
            bytes: &[u8],
            name: &str,
            from: fn([u8; N]) -> T,
        ) -> Result<Vec<T>> {
            let len = bytes.len() / N;
            let mut v = Vec::new();
            v.try_reserve_exact(len).map_err(|_| {
                Error::TooLarge(format!(
                    "tensor '{name}': {len} values ({} bytes) do not fit in memory",
                    bytes.len()
                ))
            })?;
            v.extend(
                bytes
                    .chunks_exact(N)
                    .map(|c| from(c.try_into().expect("chunks of N bytes"))),
            );
            Ok(v)
        }
        Ok(Some(match dtype {
            Dtype::F32 => TensorData::F32(decode(bytes, name, f32::from_le_bytes)?),
            Dtype::F64 => TensorData::F64(decode(bytes, name, f64::from_le_bytes)?),
            Dtype::U32 => TensorData::U32(decode(bytes, name, u32::from_le_bytes)?),
            _ => return Ok(None),
        }))
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Tensor {
    shape: Vec<usize>,
    data: TensorData,
}

/// Named tensors plus metadata, of one `kind` at one `format_version`.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorFile {
    kind: String,
    version: u32,
    meta: BTreeMap<String, String>,
    tensors: BTreeMap<String, Tensor>,
}

impl TensorFile {
    /// An empty file of `kind` (what it holds: "model", "codebook", ...) at format
    /// `version`.
    pub fn new(kind: &str, version: u32) -> TensorFile {
        TensorFile {
            kind: kind.to_string(),
            version,
            meta: BTreeMap::new(),
            tensors: BTreeMap::new(),
        }
    }

    /// What the file holds, as its metadata names it.
    pub fn kind(&self) -> &str {
        &self.kind
    }

    /// The format version the file was written with (at most the reader's).
    pub fn version(&self) -> u32 {
        self.version
    }

    /// Sets a metadata entry; `Display` of floats is the shortest text that parses back
    /// to the same bits, so parameters survive the round trip exactly.
    pub fn set_meta(&mut self, key: &str, value: impl ToString) {
        assert!(
            ![KEY_FORMAT, KEY_KIND, KEY_VERSION, KEY_CHECKSUM].contains(&key),
            "reserved metadata key {key}"
        );
        self.meta.insert(key.to_string(), value.to_string());
    }

    /// The metadata value of `key`; a format error when missing.
    pub fn meta(&self, key: &str) -> Result<&str> {
        self.meta
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| Error::Format(format!("{} file: metadata '{key}' missing", self.kind)))
    }

    /// The metadata value of `key`, parsed; a format error when missing or unparsable.
    pub fn meta_parse<T: FromStr>(&self, key: &str) -> Result<T> {
        let text = self.meta(key)?;
        text.parse().map_err(|_| {
            Error::Format(format!(
                "{} file: metadata '{key}' = '{text}' is not a valid value",
                self.kind
            ))
        })
    }

    /// Stores a tensor; `data` must hold `shape.iter().product()` values.
    pub fn put(&mut self, name: &str, shape: &[usize], data: TensorData) {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "tensor {name}: shape and value count disagree"
        );
        self.tensors.insert(
            name.to_string(),
            Tensor {
                shape: shape.to_vec(),
                data,
            },
        );
    }

    fn get(&self, name: &str) -> Result<&Tensor> {
        self.tensors
            .get(name)
            .ok_or_else(|| Error::Format(format!("{} file: tensor '{name}' missing", self.kind)))
    }

    /// The shape of tensor `name`; a format error when missing.
    pub fn shape(&self, name: &str) -> Result<&[usize]> {
        Ok(&self.get(name)?.shape)
    }

    fn check_shape(&self, name: &str, t: &Tensor, shape: &[usize]) -> Result<()> {
        if t.shape != shape {
            return Err(Error::Format(format!(
                "{} file: tensor '{name}' has shape {:?}, expected {:?}",
                self.kind, t.shape, shape
            )));
        }
        Ok(())
    }

    fn wrong_type(&self, name: &str, want: &str) -> Error {
        Error::Format(format!("{} file: tensor '{name}' is not {want}", self.kind))
    }

    /// The `f32` tensor `name`, which must have exactly `shape`.
    pub fn f32(&self, name: &str, shape: &[usize]) -> Result<&[f32]> {
        let t = self.get(name)?;
        self.check_shape(name, t, shape)?;
        match &t.data {
            TensorData::F32(v) => Ok(v),
            _ => Err(self.wrong_type(name, "F32")),
        }
    }

    /// The values of the `f64` tensor `name`, refused (a format error) unless it has that
    /// type and `shape`.
    pub fn f64(&self, name: &str, shape: &[usize]) -> Result<&[f64]> {
        let t = self.get(name)?;
        self.check_shape(name, t, shape)?;
        match &t.data {
            TensorData::F64(v) => Ok(v),
            _ => Err(self.wrong_type(name, "F64")),
        }
    }

    /// The values of the `u32` tensor `name`, refused (a format error) unless it has that
    /// type and `shape`.
    pub fn u32(&self, name: &str, shape: &[usize]) -> Result<&[u32]> {
        let t = self.get(name)?;
        self.check_shape(name, t, shape)?;
        match &t.data {
            TensorData::U32(v) => Ok(v),
            _ => Err(self.wrong_type(name, "U32")),
        }
    }

    /// Copies every tensor and metadata entry of `other` into `self` under
    /// `prefix` + name (how a model file holds its codebook and network).
    pub fn insert_prefixed(&mut self, prefix: &str, other: &TensorFile) {
        for (k, v) in &other.meta {
            self.meta.insert(format!("{prefix}{k}"), v.clone());
        }
        self.meta
            .insert(format!("{prefix}{KEY_KIND}"), other.kind.clone());
        self.meta
            .insert(format!("{prefix}{KEY_VERSION}"), other.version.to_string());
        for (k, t) in &other.tensors {
            self.tensors.insert(format!("{prefix}{k}"), t.clone());
        }
    }

    /// The part stored by [`TensorFile::insert_prefixed`] under `prefix`, checked to be
    /// of `kind` at a version no newer than `max_version`.
    pub fn extract_prefixed(
        &self,
        prefix: &str,
        kind: &str,
        max_version: u32,
    ) -> Result<TensorFile> {
        let strip = |k: &String| k.strip_prefix(prefix).map(str::to_string);
        let mut meta: BTreeMap<String, String> = self
            .meta
            .iter()
            .filter_map(|(k, v)| strip(k).map(|k| (k, v.clone())))
            .collect();
        let inner_kind = meta.remove(KEY_KIND);
        let inner_version = meta.remove(KEY_VERSION);
        let version = check_identity(
            inner_kind.as_deref(),
            inner_version.as_deref(),
            kind,
            max_version,
            &format!("{} file's '{prefix}' part", self.kind),
        )?;
        // The part's tensors are copies, as large as that part of the file: allocated
        // fallibly, a status and not an abort when they do not fit.
        let mut tensors = BTreeMap::new();
        for (k, t) in &self.tensors {
            if let Some(k) = strip(k) {
                let data = match &t.data {
                    TensorData::F32(v) => TensorData::F32(try_copy(v)?),
                    TensorData::F64(v) => TensorData::F64(try_copy(v)?),
                    TensorData::U32(v) => TensorData::U32(try_copy(v)?),
                };
                let shape = t.shape.clone();
                tensors.insert(k, Tensor { shape, data });
            }
        }
        Ok(TensorFile {
            kind: kind.to_string(),
            version,
            meta,
            tensors,
        })
    }

    /// A 64-bit content hash (FNV-1a, never 0) of the kind, the format version, the
    /// metadata and every tensor's name, type, shape and values: the same content, the
    /// same hash, in any process (what [`crate::model::Model::id`] is).
    pub fn content_hash(&self) -> u64 {
        let mut h = crate::identity::Fnv64::new();
        h.update(self.kind.as_bytes());
        h.update(&[0]);
        h.update(&self.version.to_le_bytes());
        for (k, v) in &self.meta {
            h.update(k.as_bytes());
            h.update(&[0]);
            h.update(v.as_bytes());
            h.update(&[0]);
        }
        for (name, t) in &self.tensors {
            h.update(name.as_bytes());
            h.update(&[0]);
            h.update(format!("{:?}", t.data.dtype()).as_bytes());
            h.update(&(t.shape.len() as u64).to_le_bytes());
            for &d in &t.shape {
                h.update(&(d as u64).to_le_bytes());
            }
            match &t.data {
                TensorData::F32(v) => v.iter().for_each(|x| h.update(&x.to_le_bytes())),
                TensorData::F64(v) => v.iter().for_each(|x| h.update(&x.to_le_bytes())),
                TensorData::U32(v) => v.iter().for_each(|x| h.update(&x.to_le_bytes())),
            }
        }
        h.finish()
    }

    fn checksum(&self) -> u32 {
        let mut h = crc32fast::Hasher::new();
        for (k, v) in &self.meta {
            h.update(k.as_bytes());
            h.update(&[0]);
            h.update(v.as_bytes());
            h.update(&[0]);
        }
        for (name, t) in &self.tensors {
            h.update(name.as_bytes());
            h.update(&[0]);
            h.update(format!("{:?}", t.data.dtype()).as_bytes());
            for &d in &t.shape {
                h.update(&(d as u64).to_le_bytes());
            }
            h.update(&t.data.to_le_bytes());
        }
        h.finalize()
    }

    /// The file's bytes: the safetensors layout (8-byte little-endian header length,
    /// JSON header padded with spaces to a multiple of 8, then the tensors' bytes),
    /// written here rather than by the safetensors crate so that keys come in sorted
    /// order and the same content always gives the same bytes (the crate's writer
    /// takes a `HashMap`). The reader is the crate's.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let mut meta = self.meta.clone();
        meta.insert(KEY_FORMAT.into(), FORMAT.into());
        meta.insert(KEY_KIND.into(), self.kind.clone());
        meta.insert(KEY_VERSION.into(), self.version.to_string());
        meta.insert(KEY_CHECKSUM.into(), format!("{:08x}", self.checksum()));
        let mut header = String::from("{\"__metadata__\":{");
        for (i, (k, v)) in meta.iter().enumerate() {
            if i > 0 {
                header.push(',');
            }
            header.push_str(&format!("{}:{}", json_string(k), json_string(v)));
        }
        header.push('}');
        let mut data = Vec::new();
        for (name, t) in &self.tensors {
            let bytes = t.data.to_le_bytes();
            let shape: Vec<String> = t.shape.iter().map(|d| d.to_string()).collect();
            header.push_str(&format!(
                ",{}:{{\"dtype\":\"{:?}\",\"shape\":[{}],\"data_offsets\":[{},{}]}}",
                json_string(name),
                t.data.dtype(),
                shape.join(","),
                data.len(),
                data.len() + bytes.len()
            ));
            data.extend_from_slice(&bytes);
        }
        header.push('}');
        while header.len() % 8 != 0 {
            header.push(' ');
        }
        let mut out = Vec::with_capacity(8 + header.len() + data.len());
        out.extend_from_slice(&(header.len() as u64).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(&data);
        Ok(out)
    }

    /// Parses a file of `kind` written with a format version up to `max_version`.
    pub fn from_bytes(bytes: &[u8], kind: &str, max_version: u32) -> Result<TensorFile> {
        let what = format!("{kind} file");
        let bad = |m: String| Error::Format(format!("{what}: {m}"));
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| {
            bad(format!(
                "not a readable safetensors file (truncated or corrupted?): {e}"
            ))
        })?;
        let st = SafeTensors::deserialize(bytes).map_err(|e| {
            bad(format!(
                "not a readable safetensors file (truncated or corrupted?): {e}"
            ))
        })?;
        let mut meta: BTreeMap<String, String> = header
            .metadata()
            .clone()
            .unwrap_or_default()
            .into_iter()
            .collect();
        match meta.remove(KEY_FORMAT).as_deref() {
            Some(FORMAT) => {}
            Some(other) => {
                return Err(bad(format!(
                    "metadata says format '{other}', not '{FORMAT}': a file from another tool"
                )))
            }
            None => {
                return Err(bad(format!(
                    "no '{KEY_FORMAT}' metadata: a safetensors file from another tool, not libldf"
                )))
            }
        }
        let file_kind = meta.remove(KEY_KIND);
        let file_version = meta.remove(KEY_VERSION);
        let version = check_identity(
            file_kind.as_deref(),
            file_version.as_deref(),
            kind,
            max_version,
            &what,
        )?;
        let stored_sum = meta
            .remove(KEY_CHECKSUM)
            .ok_or_else(|| bad("no checksum in the metadata".into()))?;
        let mut tensors = BTreeMap::new();
        for (name, view) in st.iter() {
            let data =
                TensorData::from_le_bytes(view.dtype(), view.data(), name)?.ok_or_else(|| {
                    bad(format!(
                        "tensor '{name}' has type {:?}, which libldf never writes",
                        view.dtype()
                    ))
                })?;
            tensors.insert(
                name.to_string(),
                Tensor {
                    shape: view.shape().to_vec(),
                    data,
                },
            );
        }
        let file = TensorFile {
            kind: kind.to_string(),
            version,
            meta,
            tensors,
        };
        let sum = format!("{:08x}", file.checksum());
        // Under a fuzzer (cargo fuzz builds with `--cfg fuzzing`) the checksum is not
        // compared, so that mutated files reach the parsers of what they store rather
        // than all stopping here.
        if sum != stored_sum && !cfg!(fuzzing) {
            return Err(bad(format!(
                "checksum mismatch (stored {stored_sum}, content gives {sum}): the file is corrupted"
            )));
        }
        Ok(file)
    }

    /// Writes the file atomically (temporary sibling, then rename). Thread-safe, also
    /// for saves to one path: each save has a temporary of its own (the process id and a
    /// process-wide count), so concurrent saves never write or rename each other's; the
    /// last rename wins, and the file is always one whole save.
    pub fn save(&self, path: &Path) -> Result<()> {
        static SAVES: AtomicU64 = AtomicU64::new(0);
        let bytes = self.to_bytes()?;
        let io = |e: std::io::Error| Error::Io(format!("cannot write {}: {e}", path.display()));
        let mut tmp = path.as_os_str().to_owned();
        let save = SAVES.fetch_add(1, Ordering::Relaxed);
        tmp.push(format!(".tmp{}-{save}", std::process::id()));
        let tmp = std::path::PathBuf::from(tmp);
        std::fs::write(&tmp, &bytes).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io(e)
        })
    }

    /// Reads a file of `kind` written by [`TensorFile::save`]. Only a regular file is
    /// read: a device or a pipe (`/dev/zero` given as a path) has no size to bound the
    /// read, and would be read until memory runs out. A file too large to hold in memory
    /// gives `Error::TooLarge`, not an abort.
    pub fn load(path: &Path, kind: &str, max_version: u32) -> Result<TensorFile> {
        let cannot = |e: std::io::Error| Error::Io(format!("cannot read {}: {e}", path.display()));
        let file = std::fs::File::open(path).map_err(cannot)?;
        let meta = file.metadata().map_err(cannot)?;
        if !meta.is_file() {
            return Err(Error::Io(format!(
                "cannot read {}: not a regular file",
                path.display()
            )));
        }
        let mut bytes = Vec::new();
        let len = usize::try_from(meta.len()).unwrap_or(usize::MAX);
        bytes.try_reserve_exact(len).map_err(|_| {
            Error::TooLarge(format!(
                "{}: {len} bytes do not fit in memory",
                path.display()
            ))
        })?;
        // At most the size it had when opened: a file that grows meanwhile is read as it was.
        file.take(meta.len())
            .read_to_end(&mut bytes)
            .map_err(cannot)?;
        TensorFile::from_bytes(&bytes, kind, max_version).map_err(|e| match e {
            Error::Format(m) => Error::Format(format!("{}: {m}", path.display())),
            Error::Unsupported(m) => Error::Unsupported(format!("{}: {m}", path.display())),
            other => other,
        })
    }
}

/// `s` as a JSON string literal.
fn json_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn check_identity(
    kind: Option<&str>,
    version: Option<&str>,
    want_kind: &str,
    max_version: u32,
    what: &str,
) -> Result<u32> {
    match kind {
        Some(k) if k == want_kind => {}
        Some(k) => {
            return Err(Error::Format(format!(
                "{what}: this is a libldf '{k}' file, not a '{want_kind}'"
            )))
        }
        None => return Err(Error::Format(format!("{what}: no '{KEY_KIND}' metadata"))),
    }
    let version: u32 = version
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| Error::Format(format!("{what}: no valid '{KEY_VERSION}' metadata")))?;
    if version > max_version {
        return Err(Error::Unsupported(format!(
            "{what}: format version {version} is newer than this libldf reads ({max_version}); \
             upgrade libldf"
        )));
    }
    Ok(version)
}

#[cfg(test)]
mod tests {
    use super::*;
    use safetensors::tensor::TensorView;

    #[test]
    fn same_content_same_bytes_and_any_text_round_trips() {
        let mut a = sample();
        a.set_meta("note", "quote \" backslash \\ newline \n tab \t é");
        let mut b = TensorFile::new("codebook", 1);
        b.put("w32", &[1, 2], TensorData::F32(vec![0.5, -0.25]));
        b.set_meta("note", "quote \" backslash \\ newline \n tab \t é");
        b.put("ids", &[2], TensorData::U32(vec![3, 9]));
        b.set_meta("k_bof", 0.1f64 + 0.2);
        b.put(
            "words",
            &[2, 3],
            TensorData::F64(vec![1.0, -2.5, 3.0, f64::MIN_POSITIVE, 0.0, 7.0]),
        );
        b.set_meta("beta", 2.0f64);
        assert_eq!(a, b);
        let bytes = a.to_bytes().unwrap();
        assert_eq!(bytes, b.to_bytes().unwrap());
        assert_eq!(bytes.len() % 8, 0);
        assert_eq!(TensorFile::from_bytes(&bytes, "codebook", 1).unwrap(), a);
    }

    fn sample() -> TensorFile {
        let mut f = TensorFile::new("codebook", 1);
        f.set_meta("beta", 2.0f64);
        f.set_meta("k_bof", 0.1f64 + 0.2);
        f.put(
            "words",
            &[2, 3],
            TensorData::F64(vec![1.0, -2.5, 3.0, f64::MIN_POSITIVE, 0.0, 7.0]),
        );
        f.put("ids", &[2], TensorData::U32(vec![3, 9]));
        f.put("w32", &[1, 2], TensorData::F32(vec![0.5, -0.25]));
        f
    }

    #[test]
    fn round_trip_is_exact() {
        let f = sample();
        let g = TensorFile::from_bytes(&f.to_bytes().unwrap(), "codebook", 1).unwrap();
        assert_eq!(f, g);
        assert_eq!(g.meta_parse::<f64>("k_bof").unwrap(), 0.1 + 0.2);
        assert_eq!(g.f64("words", &[2, 3]).unwrap()[3], f64::MIN_POSITIVE);
        assert!(matches!(g.f64("words", &[3, 2]), Err(Error::Format(_))));
        assert!(matches!(g.f32("words", &[2, 3]), Err(Error::Format(_))));
        assert!(matches!(g.u32("none", &[1]), Err(Error::Format(_))));
    }

    #[test]
    fn refuses_bad_files() {
        let bytes = sample().to_bytes().unwrap();
        for cut in [0, 4, 8, 20, bytes.len() / 2, bytes.len() - 1] {
            assert!(matches!(
                TensorFile::from_bytes(&bytes[..cut], "codebook", 1),
                Err(Error::Format(_))
            ));
        }
        // A flipped bit in the last tensor value is caught by the checksum.
        let mut flipped = bytes.clone();
        *flipped.last_mut().unwrap() ^= 1;
        let e = TensorFile::from_bytes(&flipped, "codebook", 1).unwrap_err();
        assert!(e.message().contains("checksum"), "{e}");
        assert!(matches!(
            TensorFile::from_bytes(&bytes, "dbn", 1),
            Err(Error::Format(_))
        ));
        let newer = TensorFile::new("codebook", 2).to_bytes().unwrap();
        assert!(matches!(
            TensorFile::from_bytes(&newer, "codebook", 1),
            Err(Error::Unsupported(_))
        ));
        let view = TensorView::new(Dtype::F32, vec![1], &[0u8; 4]).unwrap();
        let foreign = safetensors::tensor::serialize([("x", view)], None).unwrap();
        let e = TensorFile::from_bytes(&foreign, "codebook", 1).unwrap_err();
        assert!(e.message().contains("another tool"), "{e}");
    }

    /// Issue 25: the temporary name was the path plus the process id, shared by every
    /// thread, so concurrent saves to one path renamed each other's files away.
    #[test]
    fn concurrent_saves_to_one_path_all_succeed_and_leave_a_whole_file() {
        let dir = std::env::temp_dir().join(format!("ldf-container-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("shared.safetensors");
        let f = sample();
        std::thread::scope(|s| {
            for _ in 0..8 {
                s.spawn(|| {
                    for _ in 0..250 {
                        f.save(&path).unwrap();
                    }
                });
            }
        });
        assert_eq!(TensorFile::load(&path, "codebook", 1).unwrap(), f);
        // No temporary is left behind.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn load_refuses_what_is_not_a_regular_file() {
        for path in ["/dev/zero", "/"] {
            let e = TensorFile::load(Path::new(path), "codebook", 1).unwrap_err();
            assert!(
                matches!(&e, Error::Io(m) if m.contains("not a regular file")),
                "{path}: {e:?}"
            );
        }
    }

    #[test]
    fn prefixed_parts_round_trip() {
        let mut model = TensorFile::new("model", 1);
        model.insert_prefixed("codebook.", &sample());
        let back = TensorFile::from_bytes(&model.to_bytes().unwrap(), "model", 1).unwrap();
        assert_eq!(
            back.extract_prefixed("codebook.", "codebook", 1).unwrap(),
            sample()
        );
        assert!(back.extract_prefixed("codebook.", "dbn", 1).is_err());
        assert!(matches!(
            back.extract_prefixed("codebook.", "codebook", 0),
            Err(Error::Unsupported(_))
        ));
    }
}
