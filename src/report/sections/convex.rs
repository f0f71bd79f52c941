//! *Convex cross-check*: the DP's engine schedule with the split solved as a
//! second-order cone programme, a second optimum reached by another method
//! (so agreement checks both), and the fits of the component maps it rests on.

use crate::report::context::{Doc, Shared};
use crate::report::markdown::{f, md_escape, signed, table};

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let r = sh.r;
    md.push_str("## Convex cross-check\n\n");
    if r.convex.is_empty() {
        md.push_str(if r.experiments {
            "Not run: it needs the DP and a cycle beyond the electric range.\n\n"
        } else {
            "Not run: the run was started with `--no-experiments`.\n\n"
        });
    } else {
        md.push_str(
            "A second, independent optimum for the continuous decisions: the engine on/off \
             schedule fixed to the DP's, the split solved as a second-order cone programme \
             (clarabel) on each step's candidates' lower convex hull, its solution run on the \
             true model by following its SoC path (`emsbench convex`). *Gap* is its corrected \
             fuel against the DP's; *objective* is the convex model's own optimum (below the \
             DP's by the continuous split: the DP's SoC grid error); *cone slack* the largest \
             slack of the battery-loss cone relative to the step's loss (0 = tight); \
             *tracking* the largest SoC distance of the true-model run from the programme's \
             path.\n\n",
        );
        let e = |x: Option<f64>| {
            x.filter(|v| v.is_finite())
                .map_or("—".into(), |v| format!("{v:.1e}"))
        };
        let head: Vec<String> = [
            "cycle",
            "status",
            "DP g",
            "convex g (true model)",
            "gap %",
            "objective g",
            "cone slack",
            "tracking",
            "iterations",
            "solve s",
        ]
        .map(String::from)
        .to_vec();
        let rows: Vec<Vec<String>> = r
            .convex
            .iter()
            .map(|x| {
                vec![
                    md_escape(&x.cycle),
                    md_escape(&x.status),
                    f(x.dp_fuel_g, 1),
                    f(x.fuel_corrected_g, 1),
                    signed(x.gap_pct, 3),
                    f(x.objective_g, 1),
                    e(x.relaxation_gap),
                    e(x.soc_tracking_max),
                    x.iterations.map_or("—".into(), |n| n.to_string()),
                    f(x.solve_s, 2),
                ]
            })
            .collect();
        table(md, &head, &rows);
        md.push_str(
            "Component maps as convex quadratics (Murgovski et al. 2012), fitted with faer \
             at every step's speeds of the DP's schedule: engine fuel power against engine \
             power (engine-on steps), rear motor and ISG electrical against mechanical power. \
             Largest and RMS error against the maps in W, and the largest relative to the \
             map's scale; *hull fit* is the largest error of a quadratic fitted to a step's \
             hull vertices (the smooth fuel model of `--fuel-model quadratic`), in g per \
             step.\n\n",
        );
        if sh.r.model.powertrain.through_the_road().is_none() {
            md.push_str(
                "The component fits know the through-the-road car's machines only (rear \
                 motor, ISG): on this layout their columns are empty; the programme itself \
                 and the hull fit hold for any layout.\n\n",
            );
        }
        let head: Vec<String> = [
            "cycle",
            "engine max W",
            "engine RMS W",
            "engine max rel",
            "motor max W",
            "motor RMS W",
            "motor max rel",
            "ISG max W",
            "ISG RMS W",
            "ISG max rel",
            "hull fit max g",
        ]
        .map(String::from)
        .to_vec();
        let rows: Vec<Vec<String>> = r
            .convex
            .iter()
            .map(|x| {
                vec![
                    md_escape(&x.cycle),
                    f(x.engine_fit_max_w, 2),
                    f(x.engine_fit_rms_w, 2),
                    e(x.engine_fit_max_rel),
                    f(x.motor_fit_max_w, 2),
                    f(x.motor_fit_rms_w, 2),
                    e(x.motor_fit_max_rel),
                    f(x.isg_fit_max_w, 2),
                    f(x.isg_fit_rms_w, 2),
                    e(x.isg_fit_max_rel),
                    f(x.fit_max_abs_g, 3),
                ]
            })
            .collect();
        table(md, &head, &rows);
    }
}
