//! The DP scaling study: wall time as the steps, the SoC points and the
//! candidates each double, and with 1 thread against all.
//!
//! The DP's work is `steps × SoC points × engine states × candidates`; each
//! doubling should double the time (linear cost), and two threads should give
//! close to twice the throughput of one.

use std::time::Instant;

use serde::Serialize;

use crate::cycle;
use crate::model::Model;
use crate::plot::{self, Chart, Mark, PlotError};
use crate::solver::{solve_dp, DpSettings, Problem};
use crate::vehicle::{Vehicle, VehicleConfig};

/// Measurements of a study on a machine with more than one core (3 step counts,
/// 4 grids, 3 candidate grids, 1 and all threads).
pub const POINTS: usize = 12;

/// One measured DP.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScalingPoint {
    /// What is varied: `steps`, `soc_points`, `candidates` or `threads`.
    pub factor: String,
    /// The setting (e.g. `wltc3b*2`, `0.0005`, `u1_step 0.025`, `2 threads`).
    pub setting: String,
    /// Steps of the cycle.
    pub steps: usize,
    /// SoC grid points.
    pub soc_points: usize,
    /// Mean candidates per step.
    pub candidates_per_step: f64,
    /// Threads.
    pub threads: usize,
    /// Evaluations of one solve.
    pub evaluations: u64,
    /// Median wall time of one solve [s].
    pub time_s: f64,
    /// Evaluations per second.
    pub evaluations_per_s: f64,
    /// Time relative to the first point of the same factor.
    pub time_ratio: f64,
    /// Evaluations relative to the first point of the same factor (the time
    /// ratio a linear cost gives; for threads: the speed-up is `1 / time_ratio`).
    pub work_ratio: f64,
}

/// What the study measures.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalingSettings {
    /// Solves per point (the median is kept).
    pub repeats: usize,
    /// Base cycle.
    pub cycle: String,
    /// Base grid spacing.
    pub soc_step: f64,
}

impl Default for ScalingSettings {
    fn default() -> Self {
        ScalingSettings {
            repeats: 3,
            cycle: "wltc3b".into(),
            soc_step: 0.001,
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Solves one problem `repeats` times on `threads` threads.
fn measure(
    model: &Model,
    cycle_spec: &str,
    soc_step: f64,
    threads: usize,
    repeats: usize,
) -> Result<(Problem, usize, u64, f64), String> {
    let c = cycle::resolve(cycle_spec).map_err(|e| e.to_string())?;
    let p = Problem::build(model, &c, soc_step).map_err(|e| e.to_string())?;
    let settings = DpSettings {
        soc_step,
        ..DpSettings::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())?;
    let mut times = Vec::with_capacity(repeats);
    let (mut evaluations, mut points) = (0, 0);
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let sol = pool.install(|| solve_dp(&p, &settings, &|_| {}));
        times.push(t.elapsed().as_secs_f64());
        evaluations = sol.evaluations;
        points = sol.soc_points;
    }
    Ok((p, points, evaluations, median(times)))
}

/// Runs the study; `on_point` is called after each measurement.
pub fn study(
    s: &ScalingSettings,
    on_point: &dyn Fn(&ScalingPoint),
) -> Result<Vec<ScalingPoint>, String> {
    let base = VehicleConfig::builtin();
    let model = Model::new(Vehicle::from_config(base.clone()));
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let u1 = base.control.u1_step;
    // (factor, setting, cycle, soc_step, u1_step, threads)
    let mut plan: Vec<(&str, String, String, f64, f64, usize)> = Vec::new();
    for n in [1, 2, 4] {
        let spec = if n == 1 {
            s.cycle.clone()
        } else {
            format!("{}*{n}", s.cycle)
        };
        plan.push(("steps", spec.clone(), spec, s.soc_step, u1, 1));
    }
    for m in [4.0, 2.0, 1.0, 0.5] {
        let step = s.soc_step * m;
        plan.push((
            "soc_points",
            format!("{step}"),
            s.cycle.clone(),
            step,
            u1,
            1,
        ));
    }
    for m in [2.0, 1.0, 0.5] {
        let du = u1 * m;
        plan.push((
            "candidates",
            format!("u1_step {du}"),
            s.cycle.clone(),
            s.soc_step,
            du,
            1,
        ));
    }
    let mut threads = vec![1];
    if all > 1 {
        threads.push(all);
    }
    for t in threads {
        plan.push((
            "threads",
            format!("{t} thread(s)"),
            s.cycle.clone(),
            s.soc_step,
            u1,
            t,
        ));
    }
    let mut out: Vec<ScalingPoint> = Vec::new();
    for (factor, setting, spec, step, du, threads) in plan {
        let m = if (du - u1).abs() > f64::EPSILON {
            let mut cfg = base.clone();
            cfg.control.u1_step = du;
            Model::new(Vehicle::from_config(cfg))
        } else {
            model.clone()
        };
        let (p, soc_points, evaluations, time_s) = measure(&m, &spec, step, threads, s.repeats)?;
        let candidates: usize = p.steps.iter().map(|c| c.len()).sum();
        let first = out.iter().find(|q| q.factor == factor);
        let point = ScalingPoint {
            factor: factor.to_string(),
            setting,
            steps: p.steps.len(),
            soc_points,
            candidates_per_step: candidates as f64 / p.steps.len().max(1) as f64,
            threads,
            evaluations,
            time_s,
            evaluations_per_s: evaluations as f64 / time_s,
            time_ratio: first.map_or(1.0, |f| time_s / f.time_s),
            work_ratio: first.map_or(1.0, |f| evaluations as f64 / f.evaluations as f64),
        };
        on_point(&point);
        out.push(point);
    }
    Ok(out)
}

/// The study as a markdown table.
pub fn table(points: &[ScalingPoint]) -> String {
    let mut s = String::from(
        "| factor | setting | steps | SoC points | candidates/step | threads | evaluations | time s | evaluations/s | time ratio | work ratio |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for p in points {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.1} | {} | {:.3e} | {:.3} | {:.3e} | {:.2} | {:.2} |\n",
            p.factor,
            p.setting,
            p.steps,
            p.soc_points,
            p.candidates_per_step,
            p.threads,
            p.evaluations as f64,
            p.time_s,
            p.evaluations_per_s,
            p.time_ratio,
            p.work_ratio
        ));
    }
    s
}

/// Time ratio against work ratio per factor, with the linear-cost line; the
/// thread points as speed-up.
pub fn chart(points: &[ScalingPoint], path: &std::path::Path) -> Result<(), PlotError> {
    let mut c = Chart::new(
        "DP scaling on 1 thread: wall time against work",
        "Work relative to the smallest case (evaluations) [-]",
        "Wall time relative to the smallest case [-]",
    );
    let hi = points
        .iter()
        .filter(|p| p.factor != "threads")
        .map(|p| p.work_ratio.max(p.time_ratio))
        .fold(1.0, f64::max);
    c.add("linear cost", vec![(0.0, 0.0), (hi, hi)], Mark::Line);
    if let Some(s) = c.series.last_mut() {
        s.color = plotters::prelude::RGBColor(170, 170, 170);
    }
    for factor in ["steps", "soc_points", "candidates"] {
        let pts: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.factor == factor)
            .map(|p| (p.work_ratio, p.time_ratio))
            .collect();
        if !pts.is_empty() {
            c.add(format!("{factor} doubled"), pts, Mark::LinePoints);
        }
    }
    let threads: Vec<&ScalingPoint> = points.iter().filter(|p| p.factor == "threads").collect();
    if let [one, .., all] = threads.as_slice() {
        c.title = format!(
            "{}; {} threads: {:.2} × 1 thread",
            c.title,
            all.threads,
            one.time_s / all.time_s
        );
    }
    c.legend = Some(plotters::prelude::SeriesLabelPosition::UpperLeft);
    c.y_from_zero = true;
    plot::line_chart(&c, path)
}
