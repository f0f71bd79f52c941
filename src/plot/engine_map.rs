//! Engine operating points over the fuel map, with brake-efficiency contours.

use std::path::Path;

use plotters::prelude::*;

use super::{legend, render, DrawError, PlotError, FAMILY};
use crate::vehicle::{Engine, RPM};

/// Brake efficiency `T·ω / (ṁ·Q_lhv)` of the engine on a regular grid.
#[derive(Debug, Clone, PartialEq)]
pub struct EfficiencyGrid {
    /// Speeds \[rpm\].
    pub speed_rpm: Vec<f64>,
    /// Torques \[Nm\].
    pub torque_nm: Vec<f64>,
    /// Efficiency, row-major by speed; NaN above the full-load curve.
    pub eta: Vec<f64>,
    /// The full-load curve `(rpm, Nm)`.
    pub full_load: Vec<(f64, f64)>,
}

/// Grid points per axis.
const GRID_POINTS: usize = 90;

impl EfficiencyGrid {
    /// Samples the engine's fuel map between idle and maximum speed, from zero to
    /// the peak full-load torque.
    pub fn of(engine: &Engine) -> Self {
        let n = GRID_POINTS;
        let t_peak = engine.full_load.y().iter().copied().fold(0.0, f64::max);
        let at = |lo: f64, hi: f64, i: usize| lo + (hi - lo) * i as f64 / (n - 1) as f64;
        let speeds: Vec<f64> = (0..n)
            .map(|i| at(engine.idle_radps, engine.max_radps, i))
            .collect();
        let torques: Vec<f64> = (0..n).map(|j| at(0.0, t_peak, j)).collect();
        let mut eta = Vec::with_capacity(n * n);
        for &w in &speeds {
            let limit = engine.full_load.eval(w);
            for &t in &torques {
                let fuel_w = engine.fuel_gps.eval(w, t) * engine.lhv_j_per_g;
                eta.push(if t <= limit && fuel_w > 0.0 {
                    t * w / fuel_w
                } else {
                    f64::NAN
                });
            }
        }
        let full_load = speeds
            .iter()
            .map(|&w| (w / RPM, engine.full_load.eval(w)))
            .collect();
        EfficiencyGrid {
            speed_rpm: speeds.iter().map(|w| w / RPM).collect(),
            torque_nm: torques,
            eta,
            full_load,
        }
    }

    fn at(&self, i: usize, j: usize) -> f64 {
        self.eta[i * self.torque_nm.len() + j]
    }

    /// Highest efficiency on the grid.
    pub fn peak(&self) -> f64 {
        self.eta
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
    }

    /// Contour levels: 20, 25, 30, 33, 35, 37, 39 %… below the peak, and 1 % below
    /// the peak (the sweet spot), none closer than half a percent to another.
    pub fn levels(&self) -> Vec<f64> {
        let peak = self.peak();
        let mut l: Vec<f64> = [0.20, 0.25, 0.30, 0.33, 0.35, 0.37, 0.39, 0.41, 0.43]
            .into_iter()
            .filter(|&v| v < peak - 0.015)
            .collect();
        l.push(peak - 0.01);
        l.dedup_by(|a, b| (*a - *b).abs() < 0.005);
        l
    }

    /// Line segments of the `level` contour (marching squares over the grid's
    /// cells; cells with a missing corner are skipped).
    pub fn contour(&self, level: f64) -> Segments {
        let (ni, nj) = (self.speed_rpm.len(), self.torque_nm.len());
        let mut segs = Vec::new();
        for i in 0..ni.saturating_sub(1) {
            for j in 0..nj.saturating_sub(1) {
                // Corners counter-clockwise from (i, j).
                let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                let v: Vec<f64> = c.iter().map(|&(a, b)| self.at(a, b)).collect();
                if v.iter().any(|x| !x.is_finite()) {
                    continue;
                }
                let p = |k: usize| (self.speed_rpm[c[k].0], self.torque_nm[c[k].1]);
                // Crossing points on the four edges.
                let mut cross = Vec::with_capacity(4);
                for k in 0..4 {
                    let (a, b) = (v[k], v[(k + 1) % 4]);
                    if (a < level) != (b < level) {
                        let f = (level - a) / (b - a);
                        let (pa, pb) = (p(k), p((k + 1) % 4));
                        cross.push((pa.0 + f * (pb.0 - pa.0), pa.1 + f * (pb.1 - pa.1)));
                    }
                }
                // Two crossings: one segment; four (a saddle): pair them in order.
                for pair in cross.chunks_exact(2) {
                    segs.push([pair[0], pair[1]]);
                }
            }
        }
        segs
    }
}

/// A contour line as segments `[(rpm, Nm); 2]`.
pub type Segments = Vec<[(f64, f64); 2]>;

/// One panel: a title and the engine-on operating points `(rpm, Nm)`.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPanel {
    /// Title.
    pub title: String,
    /// Operating points.
    pub points: Vec<(f64, f64)>,
    /// A reference line with its legend label (the best-efficiency line).
    pub line: Option<(String, Vec<(f64, f64)>)>,
}

/// Light shade of an efficiency (white at 0, pale blue at the peak).
fn shade(eta: f64, peak: f64) -> RGBColor {
    let f = (eta / peak).clamp(0.0, 1.0).powi(2);
    let mix = |a: f64, b: f64| (a + f * (b - a)).round() as u8;
    RGBColor(mix(255.0, 189.0), mix(255.0, 215.0), mix(255.0, 238.0))
}

/// Writes panels of operating points over the efficiency map as one PNG.
pub fn engine_map_panels(
    grid: &EfficiencyGrid,
    panels: &[MapPanel],
    (rows, cols): (usize, usize),
    path: &Path,
) -> Result<(), PlotError> {
    // Wide enough for the legend beside each map.
    let size = (1000 * cols as u32, 560 * rows as u32);
    let peak = grid.peak();
    let levels = grid.levels();
    let contours: Vec<(f64, Segments)> = levels.iter().map(|&l| (l, grid.contour(l))).collect();
    render(path, size, |root| {
        let e = |x: &dyn std::fmt::Display| DrawError(x.to_string());
        let (g0, g1) = (grid.speed_rpm[0], grid.speed_rpm[grid.speed_rpm.len() - 1]);
        // A margin on both sides, so that points at the map's edge speeds
        // (idle, 800 rpm) are drawn whole, not cut in half by the axis.
        let (x0, x1) = (g0 - 0.03 * (g1 - g0), g1 + 0.03 * (g1 - g0));
        let y1 = grid.torque_nm[grid.torque_nm.len() - 1] * 1.05;
        let (di, dj) = (
            grid.speed_rpm[1] - grid.speed_rpm[0],
            grid.torque_nm[1] - grid.torque_nm[0],
        );
        for (area, panel) in root.split_evenly((rows, cols)).iter().zip(panels) {
            // The title at a size that fits the panel (never into its
            // neighbour's), the legend beside the map.
            let body = legend::titled(area, &panel.title)?;
            let mut entries = vec![legend::Entry {
                name: "full load".into(),
                color: BLACK,
                swatch: legend::Swatch::Line(2),
            }];
            if let Some((label, _)) = &panel.line {
                entries.push(legend::Entry {
                    name: label.clone(),
                    color: RGBColor(31, 87, 180),
                    swatch: legend::Swatch::Line(2),
                });
            }
            entries.push(legend::Entry {
                name: format!("engine on: {} steps", panel.points.len()),
                color: RGBColor(214, 39, 40),
                swatch: legend::Swatch::Dot,
            });
            let (plot_area, legend_area) = legend::beside(&body, &entries, None);
            let mut c = ChartBuilder::on(&plot_area)
                .margin(14)
                .margin_right(30)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d(x0..x1, 0.0..y1)
                .map_err(|x| e(&x))?;
            c.configure_mesh()
                .x_label_formatter(&|x| {
                    if *x < g0 - 1e-9 || *x > g1 + 1e-9 {
                        String::new()
                    } else {
                        format!("{x:.0}")
                    }
                })
                .y_label_formatter(&|y| format!("{y:.0}"))
                .x_desc("Engine speed [rpm]")
                .y_desc("Engine torque [Nm]")
                .axis_desc_style((FAMILY, 16))
                .label_style((FAMILY, 14))
                .disable_mesh()
                .draw()
                .map_err(|x| e(&x))?;
            let cells = grid.speed_rpm.iter().enumerate().flat_map(|(i, &n)| {
                grid.torque_nm
                    .iter()
                    .enumerate()
                    .filter_map(move |(j, &t)| {
                        let v = grid.at(i, j);
                        v.is_finite().then(|| {
                            Rectangle::new(
                                [(n - di / 2.0, t - dj / 2.0), (n + di / 2.0, t + dj / 2.0)],
                                shade(v, peak).filled(),
                            )
                        })
                    })
            });
            c.draw_series(cells).map_err(|x| e(&x))?;
            for (level, segs) in &contours {
                let style = RGBColor(90, 90, 90).stroke_width(1);
                c.draw_series(segs.iter().map(|s| PathElement::new(s.to_vec(), style)))
                    .map_err(|x| e(&x))?;
                // Label where the contour's lower branch crosses the middle speeds.
                let mid = x0 + 0.45 * (x1 - x0);
                let label_at = segs
                    .iter()
                    .map(|s| s[0])
                    .filter(|p| (p.0 - mid).abs() < 0.08 * (x1 - x0))
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some(p) = label_at {
                    let text = format!("{:.0} %", 100.0 * level);
                    c.draw_series(std::iter::once(Text::new(text, p, (FAMILY, 13))))
                        .map_err(|x| e(&x))?;
                }
            }
            c.draw_series(LineSeries::new(
                grid.full_load.clone(),
                BLACK.stroke_width(2),
            ))
            .map_err(|x| e(&x))?;
            if let Some((_, line)) = &panel.line {
                let blue = RGBColor(31, 87, 180);
                c.draw_series(LineSeries::new(line.clone(), blue.stroke_width(2)))
                    .map_err(|x| e(&x))?;
            }
            let dot = RGBColor(214, 39, 40);
            c.draw_series(
                panel
                    .points
                    .iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .map(|&p| Circle::new(p, 3, dot.mix(0.5).filled())),
            )
            .map_err(|x| e(&x))?;
            if let Some(l) = legend_area {
                legend::draw(&l, &entries)?;
            }
        }
        Ok(())
    })
}
