//! *Fuel against battery loss* (`run --pareto`): the DP's front and each
//! strategy's distance to it, what a lower battery loss costs in fuel.

use std::path::Path;

use crate::report::context::{Doc, Shared};
use crate::report::markdown::{chart_path, file_stem, image, md_escape, signed, table};

pub(in crate::report) fn write<'a>(doc: &mut Doc<'a>, sh: &'a Shared<'a>) {
    let md = &mut doc.md;
    let fronts = sh.r.pareto;
    if fronts.is_empty() {
        return;
    }
    md.push_str("## Fuel against battery loss: the DP's front\n\n");
    md.push_str(
        "Per cycle beyond the electric range, the DP solves min fuel + w·∫R·i² dt for each \
         loss weight w [g/kJ] (the front), and each strategy's point is measured against it: \
         its corrected fuel above the front's at its own loss [g], and its loss above the \
         front's at its own fuel [kJ] (— where it lies beyond the front's end, as the PMP \
         does within the grid's tolerance). `ecms-battery` prices the loss in its \
         Hamiltonian.\n\n",
    );
    let mut names: Vec<&str> = Vec::new();
    for p in fronts {
        for s in &p.strategies {
            if !names.contains(&s.strategy.as_str()) {
                names.push(&s.strategy);
            }
        }
    }
    let mut head = vec!["cycle".to_string()];
    for n in &names {
        head.push(format!("{n} fuel above g"));
        head.push(format!("{n} loss above kJ"));
    }
    let rows: Vec<Vec<String>> = fronts
        .iter()
        .map(|p| {
            let mut row = vec![md_escape(&p.cycle)];
            for n in &names {
                let s = p.strategies.iter().find(|s| s.strategy == *n);
                row.push(signed(s.and_then(|s| s.fuel_above_front_g), 1));
                row.push(signed(s.and_then(|s| s.battery_above_front), 0));
            }
            row
        })
        .collect();
    table(md, &head, &rows);
    for p in fronts {
        let name = format!("pareto_{}", file_stem(&p.cycle));
        image(
            md,
            &format!("{}: fuel against battery loss", p.cycle),
            &chart_path(&name),
        );
        doc.jobs.push((
            chart_path(&name),
            Box::new(move |path: &Path| crate::analysis::pareto_chart(p, path)),
        ));
    }
}
