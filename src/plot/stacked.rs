//! Stacked bar charts: one bar per category, its parts stacked (e.g. a
//! strategy's battery loss by operating mode).

use std::path::Path;

use plotters::prelude::*;

use super::{category_label, legend, render, DrawError, PlotError, FAMILY};

/// Bars of stacked parts: one bar per `groups` entry, one part per series.
#[derive(Debug, Clone, PartialEq)]
pub struct StackedBars {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label, with unit.
    pub y_label: String,
    /// Bar names along x.
    pub groups: Vec<String>,
    /// Parts: legend name, one value ≥ 0 per group, colour; stacked in this
    /// order from the axis up.
    pub series: Vec<(String, Vec<f64>, RGBColor)>,
}

/// Share of a slot the bar fills.
const BAR_FILL: f64 = 0.6;

/// Writes a stacked bar chart as a PNG; each bar's total is written above it.
pub fn stacked_bars(b: &StackedBars, path: &Path) -> Result<(), PlotError> {
    let width = (130 * b.groups.len() as u32 + 300).clamp(900, 2000);
    render(path, (width, 650), |root| {
        let e = |x: &dyn std::fmt::Display| DrawError(x.to_string());
        let totals: Vec<f64> = (0..b.groups.len())
            .map(|i| {
                b.series
                    .iter()
                    .map(|(_, v, _)| v.get(i).copied().unwrap_or(0.0).max(0.0))
                    .sum()
            })
            .collect();
        let top = totals.iter().copied().fold(0.0, f64::max).max(1e-9);
        // Room above the tallest bar for its total only: the legend is beside.
        let y1 = top * 1.08;
        let n = b.groups.len() as f64;
        let body = legend::titled(root, &b.title)?;
        let entries: Vec<legend::Entry> = b
            .series
            .iter()
            .map(|(name, _, color)| legend::Entry {
                name: name.clone(),
                color: *color,
                swatch: legend::Swatch::Box,
            })
            .collect();
        let (plot_area, legend_area) = legend::beside(&body, &entries, None);
        let mut c = ChartBuilder::on(&plot_area)
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(-0.5..n - 0.5, 0.0..y1)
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
        let mut base = vec![0.0; b.groups.len()];
        for (_, vals, color) in &b.series {
            let color = *color;
            let parts: Vec<Rectangle<(f64, f64)>> = vals
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    let v = v.max(0.0);
                    let r = Rectangle::new(
                        [
                            (i as f64 - BAR_FILL / 2.0, base[i]),
                            (i as f64 + BAR_FILL / 2.0, base[i] + v),
                        ],
                        color.filled(),
                    );
                    base[i] += v;
                    r
                })
                .collect();
            c.draw_series(parts).map_err(|x| e(&x))?;
        }
        let labels = totals.iter().enumerate().map(|(i, t)| {
            Text::new(
                format!("{t:.0}"),
                (i as f64 - 0.12, t + 0.02 * top),
                (FAMILY, 14).into_font().color(&BLACK),
            )
        });
        c.draw_series(labels).map_err(|x| e(&x))?;
        if let Some(l) = legend_area {
            legend::draw(&l, &entries)?;
        }
        Ok(())
    })
}
