//! PNG charts, rendered headless with plotters (bitmap backend, the bundled
//! DejaVu Sans font through ab_glyph: no system font library is needed).
//!
//! Files are written atomically: rendered to a temporary file in the target
//! directory, then renamed.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

mod bars;
mod engine_map;
mod heat;
pub mod legend;
mod stacked;

pub use bars::{bar_chart, Bars};
pub use engine_map::{engine_map_panels, EfficiencyGrid, MapPanel};
pub use heat::{heat_map, HeatMap};
pub use stacked::{stacked_bars, StackedBars};

/// DejaVu Sans (Bitstream Vera licence, see `DejaVuSans-LICENSE.txt` beside it).
static FONT: &[u8] = include_bytes!("DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// The font family every chart uses.
const FAMILY: &str = "sans-serif";

/// A chart could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("chart {path}: {message}")]
pub struct PlotError {
    /// Target file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

/// Drawing on a chart's area failed (plotters' message).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct DrawError(pub String);

/// Colours of series 0, 1, … (Tableau 10, distinguishable in print and by most
/// colour-blind readers).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of a strategy, the same in every chart of every command (run,
/// study, pareto, sweep, the factors' validation), so a reader learns it once:
/// the DP black (and drawn bold), the others from [`PALETTE`]. The one place
/// a strategy's colour is chosen.
pub fn strategy_color(strategy: &str) -> RGBColor {
    match strategy {
        "dp" => BLACK,
        "pmp" => PALETTE[9],
        "ecms-blended" => PALETTE[0],
        "ecms-cdcs" => PALETTE[1],
        "aecms" => PALETTE[2],
        "rule-cdcs" => PALETTE[3],
        "ecms-const" => PALETTE[4],
        "ecms-battery" => PALETTE[6],
        _ => PALETTE[5],
    }
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    /// A line through the points.
    Line,
    /// A thick line (the reference, e.g. DP).
    Bold,
    /// A wide band (a reference another series is drawn inside of).
    Wide,
    /// Dots.
    Points,
    /// Small translucent dots (dense scatter: thousands of samples).
    Dots,
    /// A line with a dot on every point (few measured points).
    LinePoints,
}

/// One series of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Points `(x, y)`; non-finite ones are skipped.
    pub points: Vec<(f64, f64)>,
    /// Mark.
    pub mark: Mark,
    /// Colour.
    pub color: RGBColor,
    /// Per point, a ± half-height drawn as an error bar (points marks only;
    /// empty: none).
    pub spread: Vec<f64>,
}

/// An x–y chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title.
    pub title: String,
    /// x-axis label, with unit.
    pub x_label: String,
    /// y-axis label, with unit.
    pub y_label: String,
    /// Series in drawing order.
    pub series: Vec<Series>,
    /// Whether there is a legend (`Some`, any position: it is always drawn
    /// beside the plot, never over the data); `None` for none (e.g. lower
    /// panels of a stack).
    pub legend: Option<SeriesLabelPosition>,
    /// Force the y range to include 0.
    pub y_from_zero: bool,
    /// A fixed y range (values outside are clamped to its edges); `None` fits the data.
    pub y_range: Option<(f64, f64)>,
    /// Categorical x axis: x = 0, 1, … are labelled with these names.
    pub x_names: Option<Vec<String>>,
    /// The legend column's width \[px\] (reserved even without a legend, so
    /// that stacked panels' axes line up); `None`: as wide as the legend.
    pub legend_column: Option<u32>,
}

impl Chart {
    /// A chart with a title and axis labels, no series yet.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Chart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            legend: Some(SeriesLabelPosition::UpperRight),
            y_from_zero: false,
            y_range: None,
            x_names: None,
            legend_column: None,
        }
    }

    /// Adds a series with the next colour of the palette.
    pub fn add(
        &mut self,
        name: impl Into<String>,
        points: Vec<(f64, f64)>,
        mark: Mark,
    ) -> &mut Self {
        let color = PALETTE[self.series.len() % PALETTE.len()];
        self.series.push(Series {
            name: name.into(),
            points,
            mark,
            color,
            spread: Vec::new(),
        });
        self
    }
}

impl Chart {
    /// Adds a strategy's series in its colour ([`strategy_color`]); the DP's
    /// is drawn bold whatever `mark` says.
    pub fn add_strategy(
        &mut self,
        strategy: &str,
        name: impl Into<String>,
        points: Vec<(f64, f64)>,
        mark: Mark,
    ) -> &mut Self {
        let mark = if strategy == "dp" { Mark::Bold } else { mark };
        self.add(name, points, mark);
        if let Some(s) = self.series.last_mut() {
            s.color = strategy_color(strategy);
        }
        self
    }
}

fn register() {
    REGISTER.call_once(|| {
        // The bytes are compiled in; a failure here would be a broken build.
        let _ = register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Range of finite values with a margin; a degenerate range is widened.
fn range(values: impl Iterator<Item = f64>, from_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if from_zero {
        lo = lo.min(0.0);
        hi = hi.max(0.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.04 * span
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// Renders `draw` into a PNG at `path` (width × height), atomically.
pub fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> Result<(), DrawError>,
) -> Result<(), PlotError> {
    register();
    let err = |message: String| PlotError {
        path: path.display().to_string(),
        message,
    };
    // Rendered outside the target's directory, then written there atomically: a
    // killed process leaves no partial chart beside the results.
    let scratch = std::env::temp_dir().join("emsbench-charts");
    let tmp = crate::io::temp_sibling(&scratch.join(path.file_name().unwrap_or_default()), ".png")
        .map_err(|e| err(e.to_string()))?;
    let result = (|| {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| DrawError(e.to_string()))?;
        draw(&root)?;
        root.present().map_err(|e| DrawError(e.to_string()))
    })();
    match result {
        Ok(()) => {
            let written =
                std::fs::read(&tmp).and_then(|bytes| crate::io::write_atomic(path, &bytes));
            let _ = std::fs::remove_file(&tmp);
            written.map_err(|e| err(e.to_string()))
        }
        Err(m) => {
            let _ = std::fs::remove_file(&tmp);
            Err(err(m.0))
        }
    }
}

/// The drawing area every chart is drawn on.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Formats a categorical axis position: the name at an integer position, nothing
/// between.
fn category_label(names: &[String], x: f64) -> String {
    let i = x.round();
    if (x - i).abs() > 1e-6 || i < 0.0 {
        return String::new();
    }
    names.get(i as usize).cloned().unwrap_or_default()
}

/// The legend entry of a series.
fn entry(s: &Series) -> legend::Entry {
    legend::Entry {
        name: s.name.clone(),
        color: s.color,
        swatch: match s.mark {
            Mark::Line => legend::Swatch::Line(2),
            Mark::LinePoints => legend::Swatch::Line(2),
            Mark::Bold => legend::Swatch::Line(4),
            Mark::Wide => legend::Swatch::Line(8),
            Mark::Points | Mark::Dots => legend::Swatch::Dot,
        },
    }
}

/// Draws an x–y chart on an area: the title above, the legend (every series,
/// also one without points) beside the plot, never over its data.
pub fn draw_chart(area: &Area, chart: &Chart) -> Result<(), DrawError> {
    let e = |x: &dyn std::fmt::Display| DrawError(x.to_string());
    let xs = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0));
    let ys = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1));
    let (x0, x1) = match &chart.x_names {
        Some(names) => (-0.5, names.len() as f64 - 0.5),
        None => range(xs, false),
    };
    let (y0, y1) = chart
        .y_range
        .unwrap_or_else(|| range(ys, chart.y_from_zero));
    let body = legend::titled(area, &chart.title)?;
    let entries: Vec<legend::Entry> = if chart.legend.is_some() {
        chart.series.iter().map(entry).collect()
    } else {
        Vec::new()
    };
    let (plot_area, legend_area) = legend::beside(&body, &entries, chart.legend_column);
    let mut c = ChartBuilder::on(&plot_area)
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|x| e(&x))?;
    let names = chart.x_names.clone().unwrap_or_default();
    let label_x = |x: &f64| category_label(&names, *x);
    let mut mesh = c.configure_mesh();
    mesh.x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .axis_desc_style((FAMILY, 18))
        .label_style((FAMILY, 15))
        .y_label_formatter(&legend::tick)
        .light_line_style(RGBColor(235, 235, 235));
    if chart.x_names.is_some() {
        mesh.x_labels(names.len() + 1)
            .x_label_formatter(&label_x)
            .disable_x_mesh();
    } else {
        mesh.x_label_formatter(&legend::tick);
    }
    mesh.draw().map_err(|x| e(&x))?;
    let clamp = |y: f64| y.clamp(y0, y1);
    for s in &chart.series {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let color = s.color;
        match s.mark {
            Mark::Line | Mark::Bold | Mark::Wide => {
                let width = match s.mark {
                    Mark::Bold => 3,
                    Mark::Wide => 8,
                    _ => 2,
                };
                let pts = pts.into_iter().map(|(x, y)| (x, clamp(y)));
                c.draw_series(LineSeries::new(pts, color.stroke_width(width)))
                    .map_err(|x| e(&x))?;
            }
            Mark::LinePoints => {
                let line: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (x, clamp(y))).collect();
                c.draw_series(line.iter().map(|&p| Circle::new(p, 4, color.filled())))
                    .map_err(|x| e(&x))?;
                c.draw_series(LineSeries::new(line, color.stroke_width(2)))
                    .map_err(|x| e(&x))?;
            }
            Mark::Points => {
                // Error bars first, beneath the points.
                let bars = s
                    .points
                    .iter()
                    .zip(&s.spread)
                    .filter(|(p, e)| p.0.is_finite() && p.1.is_finite() && e.is_finite())
                    .map(|(&(x, y), &e)| {
                        PathElement::new(
                            vec![(x, clamp(y - e)), (x, clamp(y + e))],
                            color.stroke_width(2),
                        )
                    });
                c.draw_series(bars).map_err(|x| e(&x))?;
                let inside = pts.into_iter().filter(|p| (y0..=y1).contains(&p.1));
                c.draw_series(inside.map(|p| Circle::new(p, 4, color.filled())))
                    .map_err(|x| e(&x))?;
            }
            Mark::Dots => {
                let inside = pts.into_iter().filter(|p| (y0..=y1).contains(&p.1));
                let style = color.mix(0.45).filled();
                c.draw_series(inside.map(|p| Circle::new(p, 2, style)))
                    .map_err(|x| e(&x))?;
            }
        }
    }
    if let Some(l) = legend_area {
        legend::draw(&l, &entries)?;
    }
    Ok(())
}

/// Writes charts as panels of one PNG: `rows × cols` areas of `panel` pixels each,
/// filled row by row (extra areas stay blank).
pub fn panels(
    charts: &[Chart],
    (rows, cols): (usize, usize),
    panel: (u32, u32),
    path: &Path,
) -> Result<(), PlotError> {
    let size = (panel.0 * cols as u32, panel.1 * rows as u32);
    render(path, size, |root| {
        for (area, chart) in root.split_evenly((rows, cols)).iter().zip(charts) {
            draw_chart(area, chart)?;
        }
        Ok(())
    })
}

/// Writes one x–y chart as a PNG (1000 × 650).
pub fn line_chart(chart: &Chart, path: &Path) -> Result<(), PlotError> {
    render(path, (1000, 650), |root| draw_chart(root, chart))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_pads_and_handles_degenerate_input() {
        let (lo, hi) = range([1.0, 3.0].into_iter(), false);
        assert!(lo < 1.0 && hi > 3.0);
        let (lo, hi) = range([2.0, 2.0].into_iter(), false);
        assert!(lo < 2.0 && hi > 2.0);
        assert_eq!(range(std::iter::empty(), false), (0.0, 1.0));
        let (lo, _) = range([f64::NAN, 5.0, 6.0].into_iter(), true);
        assert!(lo <= 0.0);
    }

    #[test]
    fn a_chart_is_written_as_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.png");
        let mut c = Chart::new("t", "x [s]", "y [m]");
        c.add("a", vec![(0.0, 0.0), (1.0, 2.0)], Mark::Line);
        c.add("b", vec![(0.5, 1.0)], Mark::Points);
        line_chart(&c, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        // Nothing temporary left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
