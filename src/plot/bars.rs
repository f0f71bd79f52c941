//! Grouped bar charts (e.g. the gap to the DP per cycle and strategy).

use std::path::Path;

use plotters::prelude::*;

use super::{category_label, legend, render, DrawError, PlotError, FAMILY};

/// Bars grouped by category: one group per `groups` entry, one bar per series.
#[derive(Debug, Clone, PartialEq)]
pub struct Bars {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label, with unit.
    pub y_label: String,
    /// Category names along x.
    pub groups: Vec<String>,
    /// Series: legend name, one value per group (`None`: no result, drawn as
    /// an n/a slot) and colour.
    pub series: Vec<(String, Vec<Option<f64>>, RGBColor)>,
    /// A shaded band across the chart `(low, high, legend label)`, e.g. a
    /// tolerance.
    pub band: Option<(f64, f64, String)>,
    /// Clip the y axis here: a taller bar is cut at the edge and its value
    /// written on it (so one outlier does not squash the others).
    pub y_max: Option<f64>,
}

/// Share of a group's slot the bars fill.
const GROUP_FILL: f64 = 0.8;

/// Writes a grouped bar chart as a PNG (width grows with the number of groups).
///
/// A value that is `None` (no result) is drawn as a hatched, outlined slot
/// with "n/a" over it, never as nothing; every series keeps its legend entry.
/// A bar taller than `y_max` is cut there: it ends in a break mark (two
/// slanted white strokes across it) and carries its value above.
pub fn bar_chart(b: &Bars, path: &Path) -> Result<(), PlotError> {
    let width = (165 * b.groups.len() as u32).clamp(1000, 2400);
    render(path, (width, 650), |root| {
        let e = |x: &dyn std::fmt::Display| DrawError(x.to_string());
        let values = b
            .series
            .iter()
            .flat_map(|(_, v, _)| v.iter().flatten().copied());
        let band = b.band.iter().flat_map(|(lo, hi, _)| [*lo, *hi]);
        let clip = b.y_max.unwrap_or(f64::INFINITY);
        let cut = b
            .series
            .iter()
            .any(|(_, v, _)| v.iter().flatten().any(|v| v.is_finite() && *v > clip));
        let (y0, top) = super::range(values.map(|v| v.min(clip)).chain(band), true);
        let top = top.min(clip);
        // Above the bars only room for the cut bars' values (the legend is
        // beside the plot).
        let y1 = if cut { top + 0.1 * (top - y0) } else { top };
        let n = b.groups.len() as f64;
        let body = legend::titled(root, &b.title)?;
        let mut entries: Vec<legend::Entry> = b
            .band
            .iter()
            .map(|(_, _, label)| legend::Entry {
                name: label.clone(),
                color: RGBColor(200, 200, 200),
                swatch: legend::Swatch::Box,
            })
            .collect();
        entries.extend(b.series.iter().map(|(name, _, color)| legend::Entry {
            name: name.clone(),
            color: *color,
            swatch: legend::Swatch::Box,
        }));
        let any_na = b
            .series
            .iter()
            .any(|(_, v, _)| v.iter().any(Option::is_none));
        if any_na {
            entries.push(legend::Entry {
                name: "n/a: no result (see below)".into(),
                color: RGBColor(120, 120, 120),
                swatch: legend::Swatch::Hatched,
            });
        }
        let (plot_area, legend_area) = legend::beside(&body, &entries, None);
        let mut c = ChartBuilder::on(&plot_area)
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(-0.5..n - 0.5, y0..y1)
            .map_err(|x| e(&x))?;
        let label_x = |x: &f64| category_label(&b.groups, *x);
        c.configure_mesh()
            .x_desc(&b.x_label)
            .y_desc(&b.y_label)
            .axis_desc_style((FAMILY, 18))
            .label_style((FAMILY, 15))
            .x_labels(b.groups.len() + 1)
            .x_label_formatter(&label_x)
            .y_label_formatter(&legend::tick)
            .disable_x_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|x| e(&x))?;
        if let Some((lo, hi, _)) = &b.band {
            let shade = RGBColor(200, 200, 200);
            c.draw_series(std::iter::once(Rectangle::new(
                [(-0.5, *lo), (n - 0.5, *hi)],
                shade.mix(0.5).filled(),
            )))
            .map_err(|x| e(&x))?;
        }
        let k = b.series.len().max(1) as f64;
        let w = GROUP_FILL / k;
        let span = top - y0;
        for (j, (_, vals, color)) in b.series.iter().enumerate() {
            let color = *color;
            let left = |i: usize| i as f64 - GROUP_FILL / 2.0 + j as f64 * w;
            let shown = |v: f64| v.clamp(y0, top);
            let bars = vals.iter().enumerate().filter_map(|(i, v)| {
                v.filter(|v| v.is_finite()).map(|v| {
                    Rectangle::new([(left(i), 0.0), (left(i) + w, shown(v))], color.filled())
                })
            });
            c.draw_series(bars).map_err(|x| e(&x))?;
            // A mark at every bar's end, so that a bar near zero still shows.
            let ends = vals.iter().enumerate().filter_map(|(i, v)| {
                v.filter(|v| v.is_finite()).map(|v| {
                    PathElement::new(
                        vec![(left(i), shown(v)), (left(i) + w, shown(v))],
                        color.stroke_width(3),
                    )
                })
            });
            c.draw_series(ends).map_err(|x| e(&x))?;
            // n/a: an outlined, hatched slot a fifth of the axis tall, in the
            // strategy's colour, with "n/a" above it.
            let grey = RGBColor(120, 120, 120);
            for (i, _) in vals.iter().enumerate().filter(|(_, v)| v.is_none()) {
                let (x0, x1) = (left(i), left(i) + w);
                let (b0, b1) = (0.0f64.max(y0), (0.2 * span).min(y1));
                c.draw_series(std::iter::once(PathElement::new(
                    vec![(x0, b0), (x0, b1), (x1, b1), (x1, b0), (x0, b0)],
                    color.stroke_width(2),
                )))
                .map_err(|x| e(&x))?;
                let hatch = (0..4).map(|h| {
                    let f0 = h as f64 / 4.0;
                    let f1 = (h + 1) as f64 / 4.0;
                    PathElement::new(
                        vec![(x0 + f0 * w, b0), (x0 + f1 * w, b1)],
                        grey.stroke_width(1),
                    )
                });
                c.draw_series(hatch).map_err(|x| e(&x))?;
                c.draw_series(std::iter::once(Text::new(
                    "n/a",
                    (x0, b1 + 0.03 * span),
                    (FAMILY, 12).into_font().color(&grey),
                )))
                .map_err(|x| e(&x))?;
            }
            // A cut bar: a break mark across it below the edge, and its value.
            for (i, v) in vals.iter().enumerate() {
                let Some(v) = v.filter(|v| v.is_finite() && *v > top) else {
                    continue;
                };
                let (x0, x1) = (left(i) - 0.01, left(i) + w + 0.01);
                for d in [0.035, 0.065] {
                    let (ya, yb) = (top - (d + 0.02) * span, top - d * span);
                    c.draw_series(std::iter::once(PathElement::new(
                        vec![(x0, ya), (x1, yb)],
                        WHITE.stroke_width(3),
                    )))
                    .map_err(|x| e(&x))?;
                }
                c.draw_series(std::iter::once(Text::new(
                    format!("{v:.0}"),
                    (left(i), top + 0.09 * span),
                    (FAMILY, 13).into_font().color(&BLACK),
                )))
                .map_err(|x| e(&x))?;
            }
        }
        c.draw_series(LineSeries::new([(-0.5, 0.0), (n - 0.5, 0.0)], BLACK))
            .map_err(|x| e(&x))?;
        if let Some(l) = legend_area {
            legend::draw(&l, &entries)?;
        }
        Ok(())
    })
}
