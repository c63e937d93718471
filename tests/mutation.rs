//! The in-process mutation test (issue 25): the fuzz targets' seed inputs
//! (tests/fuzzing, made by the project's own code), mutated deterministically (bit
//! flips, interesting bytes and numbers, truncation, insertion, duplicated and deleted
//! chunks; and for the codebook, network and model files, edits of their metadata and
//! tensors with the checksum made right, so the parsers of what they store are reached,
//! not only the checksum) and fed to the readers and loaders, each followed by a use of
//! what loaded: no panic, a status, bounded time. Stable Rust, so CI keeps the property
//! without nightly; `fuzz/run.sh` runs the same targets under libFuzzer.

mod fuzzing;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use ldf::container::{TensorData, TensorFile};

/// xorshift64*: deterministic, seeded per seed input.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const BYTES: &[u8] = &[
    0, 1, 0x7f, 0x80, 0xff, b'0', b'9', b'-', b'.', b' ', b'\n', b'e',
];
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "255",
    "256",
    "65536",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999999",
    "1e308",
    "-1e308",
    "1e-310",
    "nan",
    "inf",
    "-inf",
    "1e30",
    "1e31",
    "",
];

/// One to three random edits of `data`.
fn mutate(rng: &mut Rng, data: &[u8]) -> Vec<u8> {
    let mut d = data.to_vec();
    for _ in 0..1 + rng.below(3) {
        let len = d.len();
        match rng.below(7) {
            0 if len > 0 => {
                let i = rng.below(len);
                d[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                d[i] = BYTES[rng.below(BYTES.len())];
            }
            2 => d.truncate(rng.below(len + 1)),
            3 => {
                let at = rng.below(len + 1);
                let n = 1 + rng.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                d.splice(at..at, bytes);
            }
            4 if len > 0 => {
                let from = rng.below(len);
                let n = 1 + rng.below((len - from).min(256));
                let chunk = d[from..from + n].to_vec();
                let at = rng.below(len + 1);
                d.splice(at..at, chunk);
            }
            5 if len > 0 => {
                let from = rng.below(len);
                let n = 1 + rng.below((len - from).min(64));
                d.drain(from..from + n);
            }
            _ => {
                // A number (a run of digits) replaced by an interesting one.
                let starts: Vec<usize> = (0..len)
                    .filter(|&i| d[i].is_ascii_digit() && (i == 0 || !d[i - 1].is_ascii_digit()))
                    .collect();
                if !starts.is_empty() {
                    let s = starts[rng.below(starts.len())];
                    let e = (s..len).find(|&i| !d[i].is_ascii_digit()).unwrap_or(len);
                    let n = NUMBERS[rng.below(NUMBERS.len())].as_bytes().to_vec();
                    d.splice(s..e, n);
                }
            }
        }
    }
    d
}

/// The metadata keys and tensor names of a libldf file (read from its JSON header).
fn keys_and_tensors(bytes: &[u8]) -> (Vec<String>, Vec<String>) {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[8..8 + n]).unwrap();
    let meta_start = header.find("\"__metadata__\":{").unwrap() + 16;
    let meta_end = meta_start + header[meta_start..].find('}').unwrap();
    let keys = header[meta_start..meta_end]
        .split("\",\"")
        .map(|kv| {
            kv.trim_matches('"')
                .split("\":\"")
                .next()
                .unwrap()
                .to_string()
        })
        // The container's own keys (set_meta refuses them; the raw mutations reach them).
        .filter(|k| !["format", "kind", "format_version", "checksum"].contains(&k.as_str()))
        .collect();
    let tensors = header[meta_end..]
        .split(",\"")
        .filter_map(|t| {
            t.split_once("\":{\"dtype\"")
                .map(|(name, _)| name.to_string())
        })
        .collect();
    (keys, tensors)
}

/// An edit of one stored value of a libldf file, its checksum made right: a metadata
/// value set to an interesting number or word, or a tensor replaced by one of another
/// shape or with a non-finite value.
fn mutate_stored(rng: &mut Rng, file: &TensorFile, keys: &[String], tensors: &[String]) -> Vec<u8> {
    let mut f = file.clone();
    for _ in 0..1 + rng.below(2) {
        if rng.below(3) > 0 && !keys.is_empty() {
            let key = &keys[rng.below(keys.len())];
            let words = [
                "area",
                "plain",
                "sigmoid",
                "linear",
                "supervised",
                "self",
                "x",
            ];
            let value = if rng.below(4) == 0 {
                words[rng.below(words.len())].to_string()
            } else {
                NUMBERS[rng.below(NUMBERS.len())].to_string()
            };
            f.set_meta(key, value);
        } else if !tensors.is_empty() {
            let name = &tensors[rng.below(tensors.len())];
            let Ok(shape) = f.shape(name).map(|s| s.to_vec()) else {
                continue;
            };
            let mut shape = shape;
            match rng.below(4) {
                0 if !shape.is_empty() => {
                    let i = rng.below(shape.len());
                    shape[i] = [0, 1, shape[i] + 1, shape[i].saturating_sub(1)][rng.below(4)];
                }
                1 => shape.reverse(),
                2 => shape.push(1),
                _ => {}
            }
            let n: usize = shape.iter().product();
            if n > 1 << 16 {
                continue;
            }
            let bad = [f32::NAN, f32::INFINITY, -1.0, 2.0, 1e30][rng.below(5)];
            let mut v = vec![0.25f32; n];
            if n > 0 {
                let i = rng.below(n);
                v[i] = bad;
            }
            let data = if f.f64(name, f.shape(name).unwrap()).is_ok() {
                TensorData::F64(v.iter().map(|&x| x as f64).collect())
            } else if f.u32(name, f.shape(name).unwrap()).is_ok() {
                TensorData::U32(v.iter().map(|&x| x as u32).collect())
            } else {
                TensorData::F32(v)
            };
            f.put(name, &shape, data);
        }
    }
    f.to_bytes().unwrap()
}

struct Tally {
    inputs: usize,
    accepted: usize,
    slowest: Duration,
}

fn feed(target: &str, input: &[u8], tally: &mut Tally) {
    let start = Instant::now();
    let result = catch_unwind(AssertUnwindSafe(|| fuzzing::run(target, input)));
    let took = start.elapsed();
    match result {
        Ok(accepted) => tally.accepted += usize::from(accepted),
        Err(_) => {
            let path = std::env::temp_dir().join(format!("ldf-mutation-{target}.bin"));
            std::fs::write(&path, input).unwrap();
            panic!(
                "{target} panicked on a mutated input, saved to {}",
                path.display()
            );
        }
    }
    assert!(
        took < Duration::from_secs(2),
        "{target} took {took:?} on a {}-byte input",
        input.len()
    );
    tally.inputs += 1;
    tally.slowest = tally.slowest.max(took);
}

#[test]
fn mutated_seed_inputs_give_a_status_not_a_panic() {
    let started = Instant::now();
    let seeds = fuzzing::seeds();
    for t in fuzzing::TARGETS {
        assert!(seeds.iter().any(|s| s.target == *t), "no seed for {t}");
    }
    // Every seed is accepted as it is.
    for s in &seeds {
        assert!(fuzzing::run(s.target, &s.bytes), "seed {} refused", s.name);
    }
    let mut report = Vec::new();
    for t in fuzzing::TARGETS {
        let mut tally = Tally {
            inputs: 0,
            accepted: 0,
            slowest: Duration::ZERO,
        };
        let mine: Vec<&fuzzing::Seed> = seeds.iter().filter(|s| s.target == *t).collect();
        let per_seed = 3000 / mine.len();
        for (i, s) in mine.iter().enumerate() {
            let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ ((i as u64 + 1) * 0x1000_0000_01b3));
            for _ in 0..per_seed {
                let m = mutate(&mut rng, &s.bytes);
                feed(t, &m, &mut tally);
            }
            let kind = match *t {
                "load_codebook" => Some((
                    ldf::codebook::file::KIND,
                    ldf::codebook::file::CODEBOOK_FORMAT_VERSION,
                )),
                "load_dbn" => Some((ldf::dbn::file::KIND, ldf::dbn::file::DBN_FORMAT_VERSION)),
                "load_model" => Some((ldf::model::MODEL_KIND, ldf::model::MODEL_FORMAT_VERSION)),
                _ => None,
            };
            if let Some((kind, version)) = kind {
                let file = TensorFile::from_bytes(&s.bytes, kind, version).unwrap();
                let (keys, tensors) = keys_and_tensors(&s.bytes);
                assert!(!keys.is_empty() && !tensors.is_empty(), "{}", s.name);
                for _ in 0..per_seed {
                    let m = mutate_stored(&mut rng, &file, &keys, &tensors);
                    feed(t, &m, &mut tally);
                }
            }
        }
        report.push(format!(
            "{t}: {} inputs, {} accepted, slowest {:?}",
            tally.inputs, tally.accepted, tally.slowest
        ));
    }
    eprintln!("{}", report.join("\n"));
    eprintln!("total {:?}", started.elapsed());
}

/// Writes the seed inputs as the fuzzers' corpora, `$LDF_FUZZ_CORPUS/<target>/<name>`
/// (fuzz/make_corpus.sh runs this; ignored otherwise).
#[test]
#[ignore]
fn write_fuzz_corpus() {
    let dir = std::path::PathBuf::from(
        std::env::var_os("LDF_FUZZ_CORPUS").expect("set LDF_FUZZ_CORPUS to the corpus folder"),
    );
    for s in fuzzing::seeds() {
        let d = dir.join(s.target);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(&s.name), &s.bytes).unwrap();
    }
}
