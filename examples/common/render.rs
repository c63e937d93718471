//! A small software renderer for pictures of maps between shapes: each mesh drawn with
//! its per-vertex colours, flat-shaded, triangles in back-to-front order, the meshes side
//! by side in one PNG (plotters' bitmap backend; no GPU, no window).

use std::path::Path;

use plotters::prelude::*;

/// One panel: a mesh, a colour per vertex and a caption.
pub struct Panel<'a> {
    pub positions: &'a [[f64; 3]],
    pub triangles: &'a [[u32; 3]],
    pub colours: &'a [[u8; 3]],
    pub caption: String,
}

impl<'a> Panel<'a> {
    /// A panel of `mesh` (its working vertices) with `colours`.
    pub fn of(mesh: &'a ldf::Mesh, colours: &'a [[u8; 3]], caption: String) -> Self {
        Panel {
            positions: mesh.positions(),
            triangles: mesh.triangles(),
            colours,
            caption,
        }
    }
}

/// The view: a turn about the vertical axis, then a tilt towards the viewer (radians).
#[derive(Clone, Copy)]
pub struct View {
    pub yaw: f64,
    pub pitch: f64,
}

impl Default for View {
    fn default() -> Self {
        View {
            yaw: 0.5,
            pitch: 0.35,
        }
    }
}

fn rotate(p: [f64; 3], view: View) -> [f64; 3] {
    let (sy, cy) = view.yaw.sin_cos();
    let (sp, cp) = view.pitch.sin_cos();
    let x = cy * p[0] + sy * p[2];
    let z = -sy * p[0] + cy * p[2];
    let y = cp * p[1] - sp * z;
    let z = sp * p[1] + cp * z;
    [x, y, z]
}

/// Draws the panels side by side, each `panel` pixels square, into a PNG at `path`.
/// Every panel uses one scale (the largest mesh's), so sizes compare.
pub fn render(path: &Path, panels: &[Panel], view: View, panel: u32) -> Result<(), String> {
    let err = |e: String| format!("{}: {e}", path.display());
    let rotated: Vec<Vec<[f64; 3]>> = panels
        .iter()
        .map(|p| p.positions.iter().map(|&v| rotate(v, view)).collect())
        .collect();
    let extent = |pts: &[[f64; 3]]| {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in pts {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (lo, hi)
    };
    let span = rotated
        .iter()
        .map(|r| {
            let (lo, hi) = extent(r);
            (hi[0] - lo[0]).max(hi[1] - lo[1])
        })
        .fold(0.0f64, f64::max)
        .max(1e-12);
    let caption_height = 28;
    let size = (panel * panels.len() as u32, panel + caption_height);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let scale = 0.9 * panel as f64 / span;
    for (k, (p, pts)) in panels.iter().zip(&rotated).enumerate() {
        let (lo, hi) = extent(pts);
        let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let origin = (k as f64 + 0.5) * panel as f64;
        let screen = |v: [f64; 3]| {
            (
                (origin + scale * (v[0] - centre[0])) as i32,
                (caption_height as f64 + 0.5 * panel as f64 - scale * (v[1] - centre[1])) as i32,
            )
        };
        // Back to front (the viewer looks down -z), so nearer triangles paint over.
        let mut order: Vec<(f64, usize)> = p
            .triangles
            .iter()
            .enumerate()
            .map(|(t, tri)| (tri.iter().map(|&i| pts[i as usize][2]).sum::<f64>(), t))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, t) in order {
            let [a, b, c] = p.triangles[t].map(|i| pts[i as usize]);
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let n = [
                u[1] * w[2] - u[2] * w[1],
                u[2] * w[0] - u[0] * w[2],
                u[0] * w[1] - u[1] * w[0],
            ];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            // Two-sided Lambert shading with an ambient floor: orientation-agnostic, so
            // open or inconsistently oriented meshes draw the same.
            let light = if len > 0.0 {
                0.35 + 0.65 * (n[2] / len).abs()
            } else {
                0.35
            };
            let mut rgb = [0.0f64; 3];
            for &i in &p.triangles[t] {
                for (c, &v) in rgb.iter_mut().zip(&p.colours[i as usize]) {
                    *c += v as f64 / 3.0;
                }
            }
            let colour = RGBColor(
                (rgb[0] * light) as u8,
                (rgb[1] * light) as u8,
                (rgb[2] * light) as u8,
            );
            root.draw(&Polygon::new(
                vec![screen(a), screen(b), screen(c)],
                colour.filled(),
            ))
            .map_err(|e| err(e.to_string()))?;
        }
        if super::plot::has_font() {
            root.draw(&Text::new(
                p.caption.clone(),
                (k as i32 * panel as i32 + 10, 6),
                ("sans-serif", 18).into_font(),
            ))
            .map_err(|e| err(e.to_string()))?;
        }
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
