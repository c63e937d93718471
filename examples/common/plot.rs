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

/// Writes the curves to `path` (PNG, 900 x 600), x = error threshold, y = % of matches.
pub fn curves(
    path: &Path,
    title: &str,
    x_label: &str,
    x_max: f64,
    series: &[Series],
) -> Result<(), String> {
    let labelled = font();
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(55);
    if labelled {
        builder.caption(title, ("sans-serif", 22));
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
    for (i, s) in series.iter().enumerate() {
        let _ = i;
        let style =
            ShapeStyle::from(&RGBColor(s.colour.0, s.colour.1, s.colour.2)).stroke_width(s.width);
        let drawn = chart
            .draw_series(LineSeries::new(
                s.points.iter().map(|&(x, y)| (x, 100.0 * y)),
                style,
            ))
            .map_err(|e| err(&e))?;
        if labelled {
            drawn
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
    }
    if labelled {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
