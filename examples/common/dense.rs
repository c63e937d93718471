//! Dense maps scored and drawn, shared by `dense_eval`, `evaluate` and `demo`: for every
//! scored vertex of the source, the geodesic distance on the target between the
//! predicted and the true vertex (heat method from the true vertex, one-way; 0 where the
//! prediction is the truth); the map written as a text file and two coloured PLYs, and
//! drawn into a PNG.

use std::fmt::Write as _;
use std::path::Path;

use ldf::matching::dense::LEFT_OUT;
use ldf::Mesh;

use super::{ply, render};

/// The scored vertices of `a` and their true images on `b`: (source input vertex,
/// true target working vertex). With templates (`ta`, `tb`: template point -> input
/// vertex, FAUST) the template's points; else the shared numbering, every vertex both
/// meshes kept. `score_vertices > 0` keeps that many, spread by a stride.
pub fn cases(
    a: &Mesh,
    ta: Option<&[u32]>,
    b: &Mesh,
    tb: Option<&[u32]>,
    score_vertices: usize,
) -> Vec<(u32, u32)> {
    let mut cases: Vec<(u32, u32)> = match (ta, tb) {
        (Some(ta), Some(tb)) => ta
            .iter()
            .zip(tb)
            .filter_map(|(&x, &y)| Some((x, b.working_index(y as usize)?)))
            .collect(),
        _ => (0..a.input_vertex_count() as u32)
            .filter(|&x| a.working_index(x as usize).is_some())
            .filter_map(|x| Some((x, b.working_index(x as usize)?)))
            .collect(),
    };
    if score_vertices > 0 && cases.len() > score_vertices {
        let n = cases.len();
        cases = (0..score_vertices)
            .map(|i| cases[i * n / score_vertices])
            .collect();
    }
    cases
}

/// Per map (one target vertex per source input vertex, input numbering, or
/// [`LEFT_OUT`]), the geodesic errors on `b` (mesh units) of `cases` (see [`cases`]).
/// A vertex a map left without an image counts as the farthest from its truth.
pub fn errors(b: &Mesh, cases: &[(u32, u32)], maps: &[&[u32]]) -> Result<Vec<Vec<f64>>, String> {
    let predicted = |map: &[u32], x: u32| -> Option<u32> {
        let y = *map.get(x as usize)?;
        if y == LEFT_OUT {
            return None;
        }
        b.working_index(y as usize)
    };
    let heat = b.heat_solver().map_err(|e| e.message().to_string())?;
    let nb = b.vertex_count();
    let mut errors = vec![Vec::with_capacity(cases.len()); maps.len()];
    const CHUNK: usize = 32;
    let mut buf = vec![0.0f64; CHUNK * nb];
    for chunk in cases.chunks(CHUNK) {
        let sources: Vec<u32> = chunk.iter().map(|c| c.1).collect();
        let out = &mut buf[..chunk.len() * nb];
        heat.distances_from_each_into(&sources, out)
            .map_err(|e| e.message().to_string())?;
        for (r, &(x, t)) in chunk.iter().enumerate() {
            let field = &out[r * nb..(r + 1) * nb];
            let far = field.iter().cloned().fold(0.0f64, f64::max);
            for (e, map) in errors.iter_mut().zip(maps) {
                e.push(match predicted(map, x) {
                    Some(y) if y == t => 0.0,
                    Some(y) => field[y as usize].max(0.0),
                    None => far,
                });
            }
        }
    }
    Ok(errors)
}

/// One map's score on one pair: the share of `errors` (mesh units) within
/// `threshold * diameter`, and the mean error over the diameter and over sqrt(area).
pub fn summary(errors: &[f64], diameter: f64, root_area: f64, threshold: f64) -> (f64, f64, f64) {
    let n = errors.len().max(1) as f64;
    let within = errors
        .iter()
        .filter(|&&x| x <= threshold * diameter)
        .count() as f64
        / n;
    let mean = errors.iter().sum::<f64>() / n;
    (within, mean / diameter, mean / root_area)
}

/// The colours that show a map: `b` coloured by position; each vertex of `a` the colour
/// of its image (grey where it has none).
pub fn colours(a: &Mesh, b: &Mesh, target: &[u32]) -> (Vec<[u8; 3]>, Vec<[u8; 3]>) {
    let colour_b = ply::position_colours(b.positions());
    let colour_a = (0..a.vertex_count())
        .map(|w| {
            let t = target[a.to_input()[w] as usize];
            if t == LEFT_OUT {
                return [128; 3];
            }
            b.working_index(t as usize)
                .map_or([128; 3], |y| colour_b[y as usize])
        })
        .collect();
    (colour_a, colour_b)
}

/// The map as `DIR/<prefix><a>__<b>.txt` (line `i`: the target vertex of source input
/// vertex `i`, or -1) and two PLYs coloured so that matched points share a colour
/// (`DIR/<prefix><a>.ply` through the map, `DIR/<prefix><b>.ply` by position).
pub fn write_map(
    dir: &Path,
    prefix: &str,
    (na, a): (&str, &Mesh),
    (nb, b): (&str, &Mesh),
    target: &[u32],
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut text = String::new();
    for &t in target {
        if t == LEFT_OUT {
            text.push_str("-1\n");
        } else {
            writeln!(text, "{t}").unwrap();
        }
    }
    let file = dir.join(format!("{prefix}{na}__{nb}.txt"));
    std::fs::write(&file, text).map_err(|e| format!("{}: {e}", file.display()))?;
    let (ca, cb) = colours(a, b, target);
    ply::write_coloured(
        &dir.join(format!("{prefix}{na}.ply")),
        a.positions(),
        a.triangles(),
        &ca,
    )?;
    ply::write_coloured(
        &dir.join(format!("{prefix}{nb}.ply")),
        b.positions(),
        b.triangles(),
        &cb,
    )
}

/// A PNG of the map: `b` coloured by position, `a` coloured through the map, and, with
/// `truth` (source input vertex, true target working vertex; see [`cases`]), `a`
/// coloured through the true map (grey where there is no truth).
pub fn render_map(
    path: &Path,
    (na, a): (&str, &Mesh),
    (nb, b): (&str, &Mesh),
    target: &[u32],
    truth: Option<&[(u32, u32)]>,
) -> Result<(), String> {
    let (ca, cb) = colours(a, b, target);
    let mut panels = vec![
        render::Panel::of(b, &cb, format!("{nb}: coloured by position")),
        render::Panel::of(a, &ca, format!("{na}: through the dense map")),
    ];
    let true_colours: Vec<[u8; 3]>;
    if let Some(cases) = truth {
        let mut c = vec![[128u8; 3]; a.vertex_count()];
        for &(x, t) in cases {
            if let Some(w) = a.working_index(x as usize) {
                c[w as usize] = cb[t as usize];
            }
        }
        true_colours = c;
        panels.push(render::Panel::of(
            a,
            &true_colours,
            format!("{na}: through the true map"),
        ));
    }
    render::render(path, &panels, render::View::default(), 420)
}
