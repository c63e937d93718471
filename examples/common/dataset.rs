//! A shape data set in the layout of `../shared/data` (see its README): `meshes/*.ply`,
//! ground truth by shared vertex numbering (TOSCA within a class, SCAPE) or through a
//! template (`corr/<shape>.vts`, FAUST), and left-right symmetry maps
//! (`symmetry/<class>.txt` or one `symmetry.txt`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One shape of the set.
#[derive(Clone, Debug)]
pub struct Shape {
    pub name: String,
    pub class: String,
    pub path: PathBuf,
    /// Template correspondence: entry `k` is this shape's vertex (input numbering) of
    /// template point `k`. `None` where shapes of a class share their numbering.
    pub template: Option<Vec<u32>>,
}

/// Where the train/test split comes from.
#[derive(Clone, Copy, Debug)]
pub enum Split {
    /// Half of every class (rounded down, at least one shape) trains, by a seeded shuffle.
    Random { seed: u64 },
    /// The first `train` shapes by name train (FAUST's usual 000-079 / 080-099).
    Ordered { train: usize },
}

#[derive(Clone, Debug)]
pub struct Dataset {
    pub name: String,
    pub shapes: Vec<Shape>,
    /// Class -> its left-right symmetry map (input numbering), where the set has one.
    pub symmetry: BTreeMap<String, Vec<u32>>,
    /// Whether test pairs cross classes (FAUST: one template for every person).
    pub pairs_across_classes: bool,
    /// The split the set is usually evaluated with.
    pub usual_split: Split,
    /// The error threshold (fraction of the diameter) of the paper's headline figure.
    pub headline: f64,
}

fn read_lines(path: &Path) -> Result<Vec<u32>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split_whitespace()
                .next()
                .unwrap_or("")
                .parse::<u32>()
                .map_err(|e| format!("{}: '{l}': {e}", path.display()))
        })
        .collect()
}

/// The class of a shape named like `cat10`, `mesh000`, `tr_reg_080`: the name without
/// its trailing digits (when the data root's `index.csv` does not say).
fn class_from_name(name: &str) -> String {
    name.trim_end_matches(|c: char| c.is_ascii_digit())
        .to_string()
}

impl Dataset {
    /// Reads the set in `dir`; classes come from `dir/../index.csv` when it lists the
    /// set, else from the shape names.
    pub fn load(dir: &Path) -> Result<Dataset, String> {
        let name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("dataset")
            .to_string();
        let meshes = dir.join("meshes");
        let mut files: Vec<PathBuf> = std::fs::read_dir(&meshes)
            .map_err(|e| {
                format!(
                    "{}: {e} (expected a meshes/ folder of .ply files)",
                    meshes.display()
                )
            })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().and_then(|x| x.to_str()) == Some("ply"))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(format!("{}: no .ply meshes", meshes.display()));
        }
        let mut classes = BTreeMap::new();
        if let Ok(index) = std::fs::read_to_string(dir.join("../index.csv")) {
            for line in index.lines().skip(1) {
                let f: Vec<&str> = line.split(',').collect();
                if f.len() >= 3 && f[0] == name {
                    classes.insert(f[1].to_string(), f[2].to_string());
                }
            }
        }
        let corr = dir.join("corr");
        let with_template = corr.is_dir();
        let mut shapes = Vec::new();
        for path in files {
            let stem = path.file_stem().unwrap().to_string_lossy().to_string();
            let template = if with_template {
                Some(read_lines(&corr.join(format!("{stem}.vts")))?)
            } else {
                None
            };
            shapes.push(Shape {
                class: classes
                    .get(&stem)
                    .cloned()
                    .unwrap_or_else(|| class_from_name(&stem)),
                name: stem,
                path,
                template,
            });
        }
        let mut symmetry = BTreeMap::new();
        let one = dir.join("symmetry.txt");
        let per_class = dir.join("symmetry");
        for class in shapes.iter().map(|s| s.class.clone()) {
            if symmetry.contains_key(&class) {
                continue;
            }
            let file = per_class.join(format!("{class}.txt"));
            if file.is_file() {
                symmetry.insert(class, read_lines(&file)?);
            } else if one.is_file() {
                symmetry.insert(class, read_lines(&one)?);
            }
        }
        let usual_split = if with_template {
            Split::Ordered {
                train: shapes.len() * 4 / 5,
            }
        } else {
            Split::Random { seed: 0 }
        };
        Ok(Dataset {
            headline: if name.starts_with("tosca") {
                0.125
            } else {
                0.08
            },
            pairs_across_classes: with_template,
            usual_split,
            name,
            shapes,
            symmetry,
        })
    }

    /// Indices of the training and test shapes.
    pub fn split(&self, split: Split) -> (Vec<usize>, Vec<usize>) {
        match split {
            Split::Ordered { train } => {
                let mut order: Vec<usize> = (0..self.shapes.len()).collect();
                order.sort_by(|&a, &b| self.shapes[a].name.cmp(&self.shapes[b].name));
                let test = order.split_off(train.min(order.len()));
                (order, test)
            }
            Split::Random { seed } => {
                let mut by_class: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
                for (i, s) in self.shapes.iter().enumerate() {
                    by_class.entry(&s.class).or_default().push(i);
                }
                let (mut train, mut test) = (Vec::new(), Vec::new());
                for (c, mut members) in by_class {
                    shuffle(&mut members, seed ^ fnv(c));
                    // Half trains (rounded down); a class of one shape only trains.
                    let half = (members.len() / 2).max(1);
                    test.extend_from_slice(&members[half..]);
                    train.extend_from_slice(&members[..half]);
                }
                (train, test)
            }
        }
    }

    /// The test pairs `(a, b)`, `a < b` in `test`'s order: within each class, or all
    /// of them when the set's ground truth crosses classes; keyed by the class the
    /// scores are averaged over.
    pub fn pairs(&self, test: &[usize]) -> BTreeMap<String, Vec<(usize, usize)>> {
        let mut out: BTreeMap<String, Vec<(usize, usize)>> = BTreeMap::new();
        for (x, &a) in test.iter().enumerate() {
            for &b in &test[x + 1..] {
                let (ca, cb) = (&self.shapes[a].class, &self.shapes[b].class);
                if self.pairs_across_classes {
                    out.entry(self.name.clone()).or_default().push((a, b));
                } else if ca == cb {
                    out.entry(ca.clone()).or_default().push((a, b));
                }
            }
        }
        out
    }
}

/// FNV-1a of a class name, so each class has its own shuffle.
fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    })
}

/// Fisher-Yates with splitmix64: the same order for a seed on every machine.
pub fn shuffle<T>(v: &mut [T], seed: u64) {
    let mut state = seed;
    for i in (1..v.len()).rev() {
        let r = ldf::geodesic::sampling::splitmix64(state);
        state = r;
        v.swap(i, (r % (i as u64 + 1)) as usize);
    }
}
