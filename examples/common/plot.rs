//! PNG plots of cumulative geodesic-error curves (plotters, bitmap backend). Text
//! needs a TrueType font: DejaVu Sans from the system (Debian: fonts-dejavu-core);
//! without one the curves are drawn unlabelled and a note says so.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

/// One curve: its label and `(threshold, fraction)` points.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub colour: (u8, u8, u8),
    /// Line width in pixels.
    pub width: u32,
}

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Registers a system font as plotters' "sans-serif" once; false when none was found.
fn font() -> bool {
    static FOUND: OnceLock<bool> = OnceLock::new();
    *FOUND.get_or_init(|| {
        for p in FONT_PATHS {
            if let Ok(bytes) = std::fs::read(p) {
                // plotters keeps fonts for the whole process: leaking one file is the
                // price of its 'static API.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        eprintln!(
            "note: no TrueType font found (apt-get install fonts-dejavu-core); plots are unlabelled"
        );
        false
    })
}

/// True when a font was found, so text can be drawn.
pub fn has_font() -> bool {
    font()
}

/// One panel of [`curves`]: a title and its curves.
pub struct CurvePanel {
    pub title: String,
    pub series: Vec<Series>,
}

/// Writes cumulative-error curves to `path` (PNG): one chart per panel, side by side,
/// x = error threshold, y = % of matches, the headline `threshold` marked by a vertical
/// line, and each panel's legend below its chart (never over the curves).
pub fn curves(
    path: &Path,
    title: &str,
    x_label: &str,
    x_max: f64,
    threshold: f64,
    panels: &[CurvePanel],
) -> Result<(), String> {
    let labelled = font();
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let rows = panels.iter().map(|p| p.series.len()).max().unwrap_or(0) as u32;
    let (w, chart_h, line_h) = (520u32, 420u32, 22u32);
    let legend_h = if labelled { 16 + line_h * rows } else { 0 };
    let caption_h = if labelled { 40 } else { 0 };
    let size = (
        w * panels.len().max(1) as u32,
        caption_h + chart_h + legend_h,
    );
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = if labelled {
        root.titled(title, ("sans-serif", 24))
            .map_err(|e| err(&e))?
    } else {
        root
    };
    let columns = root.split_evenly((1, panels.len().max(1)));
    for (area, panel) in columns.iter().zip(panels) {
        let (chart_area, legend_area) = area.split_vertically(chart_h);
        let mut builder = ChartBuilder::on(&chart_area);
        builder
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(50);
        if labelled {
            builder.caption(&panel.title, ("sans-serif", 18));
        }
        let mut chart = builder
            .build_cartesian_2d(0.0..x_max, 0.0..100.0)
            .map_err(|e| err(&e))?;
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(RGBColor(235, 235, 235));
        if labelled {
            mesh.x_desc(x_label).y_desc("% of matches within the error");
        } else {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw().map_err(|e| err(&e))?;
        let grey = RGBColor(120, 120, 120);
        chart
            .draw_series(DashedLineSeries::new(
                [(threshold, 0.0), (threshold, 100.0)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
        if labelled {
            chart
                .draw_series(std::iter::once(Text::new(
                    format!(" {threshold} D"),
                    (threshold, 6.0),
                    ("sans-serif", 14).into_font().color(&grey),
                )))
                .map_err(|e| err(&e))?;
        }
        for s in &panel.series {
            let style = ShapeStyle::from(&RGBColor(s.colour.0, s.colour.1, s.colour.2))
                .stroke_width(s.width);
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().map(|&(x, y)| (x, 100.0 * y)),
                    style,
                ))
                .map_err(|e| err(&e))?;
        }
        if labelled {
            for (i, s) in panel.series.iter().enumerate() {
                let y = 8 + line_h as i32 * i as i32 + line_h as i32 / 2;
                let style = ShapeStyle::from(&RGBColor(s.colour.0, s.colour.1, s.colour.2))
                    .stroke_width(s.width.max(2));
                legend_area
                    .draw(&PathElement::new(vec![(60, y), (90, y)], style))
                    .map_err(|e| err(&e))?;
                legend_area
                    .draw(&Text::new(
                        s.label.clone(),
                        (98, y - 8),
                        ("sans-serif", 15).into_font(),
                    ))
                    .map_err(|e| err(&e))?;
            }
        }
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// One point of a [`Panel`]: a disc when `filled`, else a ring.
pub struct Dot {
    pub x: f64,
    pub y: f64,
    pub colour: (u8, u8, u8),
    pub filled: bool,
}

/// One panel of [`point_panels`].
pub struct Panel {
    pub title: String,
    pub points: Vec<Dot>,
}

/// Writes scatter panels side by side to `path` (PNG, `cols` panels per row, each
/// 360 x 480, equal axis scales so a shape keeps its proportions).
pub fn point_panels(path: &Path, panels: &[Panel], cols: usize) -> Result<(), String> {
    let labelled = font();
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let (w, h) = (360u32, 480u32);
    let root = BitMapBackend::new(path, (w * cols as u32, h * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    for (area, panel) in root.split_evenly((rows, cols)).iter().zip(panels) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &panel.points {
            (x0, x1, y0, y1) = (x0.min(p.x), x1.max(p.x), y0.min(p.y), y1.max(p.y));
        }
        // Equal scales: widen the narrower range about its centre.
        let half = ((x1 - x0) / w as f64).max((y1 - y0) / h as f64) * 0.55;
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let mut builder = ChartBuilder::on(area);
        builder.margin(8);
        if labelled {
            builder.caption(&panel.title, ("sans-serif", 14));
        }
        let mut chart = builder
            .build_cartesian_2d(
                cx - half * w as f64..cx + half * w as f64,
                cy - half * h as f64..cy + half * h as f64,
            )
            .map_err(|e| err(&e))?;
        chart
            .draw_series(panel.points.iter().map(|p| {
                let style = ShapeStyle::from(&RGBColor(p.colour.0, p.colour.1, p.colour.2));
                Circle::new(
                    (p.x, p.y),
                    3,
                    if p.filled {
                        style.filled()
                    } else {
                        style.stroke_width(1)
                    },
                )
            }))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
