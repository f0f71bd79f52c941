//! The continuous power split as a second-order cone programme (clarabel), on a
//! fixed engine on/off schedule.
//!
//! Formulation (Murgovski et al. 2012, in terms of battery power): per step the
//! candidates of the scheduled engine state give pairs (terminal power `P`, fuel
//! `m`); the lower convex hull of those pairs, fitted by a convex quadratic
//! `m_k(P) = c0 + c1·P + c2·P²` (faer least squares, [`super::fit`]), is the
//! step's fuel as a function of battery power. This keeps the one model: the
//! trade-off is read off the same candidate table as every other solver. Then
//!
//! ```text
//! min  Σ m_k(P_k)
//! s.t. P_k ≤ C_k − (R_k/V_k²)·C_k²            (battery loss; a rotated cone)
//!      SoC_{k+1} = SoC_k − C_k·Δt_k / (3600·Q·V_k)
//!      SoC_min ≤ SoC_k ≤ SoC_max,  SoC_N ≥ SoC_final
//!      P_min,k ≤ P_k ≤ P_max,k,  −I_chg·V_k ≤ C_k ≤ I_dis·V_k
//! ```
//!
//! with `C` the chemical power `Voc·i`, `V_k = Voc` and `R_k` (by the sign of the
//! reference's power) at a reference SoC path (the DP's). The loss inequality is
//! the relaxation of the equality `P = C − R·C²/V²`; it is tight at an optimum
//! whenever fuel decreases with battery power, and the solution reports how
//! tight (`relaxation_gap`).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use serde::Serialize;

use super::fit::{convex_quadratic, QuadFit};
use crate::model::CandidateTable;
use crate::vehicle::Battery;

/// Powers in the programme are in kW (well-scaled coefficients).
const KW: f64 = 1e3;

/// Price of chemical energy in the objective [g/kJ], far below any real
/// equivalence factor (≈ 0.06 g/kJ): where the SoC constraint is inactive,
/// battery energy is free and any slack in the loss cone would be optimal; this
/// breaks the tie towards the physical (tight) solution without moving the fuel.
const CHEMICAL_PRICE_G_PER_KJ: f64 = 1e-4;

/// The convex trade-off of one step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepModel {
    /// Fuel over the step [g] against terminal power [W], convex.
    pub fuel: QuadFit,
    /// Largest error of the quadratic against the hull's points [g].
    pub hull_max_abs_g: f64,
}

/// Candidates of `engine_on` on the lower convex hull of (power, fuel), in
/// ascending power (monotone chain; of candidates with equal power the
/// least-fuel one).
pub fn hull_candidates(t: &CandidateTable, engine_on: bool) -> Vec<usize> {
    let pt = |c: usize| (t.power_w[c], t.fuel_g[c]);
    let mut idx: Vec<usize> = (0..t.len())
        .filter(|&c| t.engine_on[c] == engine_on)
        .collect();
    idx.sort_by(|&a, &b| {
        let (pa, pb) = (pt(a), pt(b));
        pa.0.total_cmp(&pb.0).then(pa.1.total_cmp(&pb.1))
    });
    idx.dedup_by(|a, b| (pt(*a).0 - pt(*b).0).abs() < 1e-9);
    let mut h: Vec<usize> = Vec::with_capacity(idx.len());
    for c in idx {
        let p = pt(c);
        while let [.., a, b] = h[..] {
            let (a, b) = (pt(a), pt(b));
            let cross = (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0);
            if cross > 0.0 {
                break;
            }
            h.pop();
        }
        h.push(c);
    }
    h
}

/// The step's convex model for the engine state `engine_on`; `None` when no
/// candidate has that state.
pub fn step_model(t: &CandidateTable, engine_on: bool) -> Option<StepModel> {
    let hull: Vec<(f64, f64)> = hull_candidates(t, engine_on)
        .into_iter()
        .map(|c| (t.power_w[c], t.fuel_g[c]))
        .collect();
    if hull.is_empty() {
        return None;
    }
    let (x, y): (Vec<f64>, Vec<f64>) = hull.iter().copied().unzip();
    let fuel = if hull.len() >= 3 {
        convex_quadratic(&x, &y)?
    } else {
        // One or two points: a line (or a constant) through them.
        let (x0, y0) = hull[0];
        let (x1, y1) = *hull.last()?;
        let slope = if x1 > x0 { (y1 - y0) / (x1 - x0) } else { 0.0 };
        QuadFit {
            coefficients: [y0 - slope * x0, slope, 0.0],
            x_min: x0,
            x_max: x1,
            rms_w: 0.0,
            max_abs_w: 0.0,
            convexified: false,
        }
    };
    Some(StepModel {
        hull_max_abs_g: fuel.max_abs_w,
        fuel,
    })
}

/// How the programme ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ConvexStatus {
    /// Solved to clarabel's tolerances.
    Solved,
    /// Primal infeasible (the schedule cannot meet the SoC constraints).
    Infeasible,
    /// Any other ending (numerical trouble, iteration limit).
    NumericalError,
}

impl ConvexStatus {
    /// The status as written in JSON and the report.
    pub fn as_str(self) -> &'static str {
        match self {
            ConvexStatus::Solved => "solved",
            ConvexStatus::Infeasible => "infeasible",
            ConvexStatus::NumericalError => "numerical_error",
        }
    }
}

/// The programme's solution.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConvexSolution {
    /// Status.
    pub status: ConvexStatus,
    /// The convex model's fuel, start fuel excluded [g].
    pub objective_g: f64,
    /// Terminal power per step [W].
    pub power_w: Vec<f64>,
    /// Chemical power per step [W].
    pub chemical_w: Vec<f64>,
    /// SoC at every sample 0..=N of the linearised dynamics.
    pub soc: Vec<f64>,
    /// Largest slack of the loss inequality, relative to the step's loss
    /// `R·C²/V²` (0 = tight everywhere) over steps with a loss above 1 W.
    pub relaxation_gap: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solve time [s].
    pub solve_s: f64,
}

/// What the programme is built from.
#[derive(Debug, Clone, Copy)]
pub struct ConvexInput<'a> {
    /// The cycle's candidate tables.
    pub tables: &'a [CandidateTable],
    /// Engine on/off per step (the schedule).
    pub engine_on: &'a [bool],
    /// Reference SoC per sample 0..=N (for Voc and R).
    pub soc_ref: &'a [f64],
    /// Reference terminal power per step (for the resistance's sign).
    pub power_ref_w: &'a [f64],
    /// The battery.
    pub battery: &'a Battery,
    /// Initial SoC.
    pub soc_init: f64,
    /// Final SoC target.
    pub soc_final: f64,
}

/// A programme could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum ConvexError {
    /// The schedule asks for an engine state a step has no candidate for.
    #[error("step {0}: no candidate with the scheduled engine state")]
    NoCandidate(usize),
    /// Inputs of different lengths.
    #[error("the schedule, the reference and the tables differ in length")]
    Lengths,
    /// clarabel refused the data.
    #[error("clarabel: {0}")]
    Solver(String),
}

/// Builds and solves the programme.
pub fn solve(input: &ConvexInput) -> Result<(ConvexSolution, Vec<StepModel>), ConvexError> {
    let n = input.tables.len();
    if input.engine_on.len() != n || input.soc_ref.len() != n + 1 || input.power_ref_w.len() != n {
        return Err(ConvexError::Lengths);
    }
    let models: Vec<StepModel> = (0..n)
        .map(|k| {
            step_model(&input.tables[k], input.engine_on[k]).ok_or(ConvexError::NoCandidate(k))
        })
        .collect::<Result<_, _>>()?;
    let b = input.battery;
    // Variables: p_k (n), c_k (n), soc_1..soc_N (n); powers in kW.
    let (ip, ic, is) = (0, n, 2 * n);
    let nv = 3 * n;
    // Objective ½xᵀPx + qᵀx with m_k(P) = c0 + c1·P + c2·P² and P = 1000·p.
    let mut p_diag = vec![0.0; nv];
    let mut q = vec![0.0; nv];
    let mut constant_g = 0.0;
    for (k, m) in models.iter().enumerate() {
        let [c0, c1, c2] = m.fuel.coefficients;
        p_diag[ip + k] = 2.0 * c2 * KW * KW;
        q[ip + k] = c1 * KW;
        q[ic + k] = CHEMICAL_PRICE_G_PER_KJ * input.tables[k].dt_s();
        constant_g += c0;
    }
    // Constraints as rows of A x + s = b, grouped by cone.
    let mut rows: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut rhs: Vec<f64> = Vec::new();
    let dt = |k: usize| input.tables[k].dt_s();
    let voc = |k: usize| b.voc.eval(input.soc_ref[k]);
    // Zero cone: SoC dynamics soc_{k+1} − soc_k + c_k·Δt·KW/(3600·Q·V_k) = 0.
    for k in 0..n {
        let g = dt(k) * KW / (3600.0 * b.capacity_ah * voc(k));
        let mut r = vec![(is + k, 1.0), (ic + k, g)];
        let mut v = 0.0;
        if k == 0 {
            v = input.soc_init;
        } else {
            r.push((is + k - 1, -1.0));
        }
        rows.push(r);
        rhs.push(v);
    }
    let n_zero = rows.len();
    // Non-negative cone: bounds (a·x ≤ bound).
    let mut le = |var: usize, coef: f64, bound: f64, rows: &mut Vec<Vec<(usize, f64)>>| {
        rows.push(vec![(var, coef)]);
        rhs.push(bound);
    };
    for (k, m) in models.iter().enumerate() {
        le(ip + k, 1.0, m.fuel.x_max / KW, &mut rows);
        le(ip + k, -1.0, -m.fuel.x_min / KW, &mut rows);
        let v = voc(k);
        le(ic + k, 1.0, b.current_max_discharge_a * v / KW, &mut rows);
        le(ic + k, -1.0, b.current_max_charge_a * v / KW, &mut rows);
        le(is + k, 1.0, b.soc_max, &mut rows);
        let lo = if k + 1 == n {
            input.soc_final.max(b.soc_min)
        } else {
            b.soc_min
        };
        le(is + k, -1.0, -lo, &mut rows);
    }
    let n_nonneg = rows.len() - n_zero;
    // Second-order cones, one per step: (R/V²)·C² ≤ C − P, as
    // ‖(2·C, (C − P) − w)‖ ≤ (C − P) + w with w = V²/R (kW).
    let mut ws = Vec::with_capacity(n);
    for k in 0..n {
        let v = voc(k);
        let r = if input.power_ref_w[k] >= 0.0 {
            b.r_discharge.eval(input.soc_ref[k])
        } else {
            b.r_charge.eval(input.soc_ref[k])
        };
        let w = v * v / r / KW;
        ws.push(w);
        // s = b − A x: s0 = (c − p) + w, s1 = 2c, s2 = (c − p) − w.
        rows.push(vec![(ic + k, -1.0), (ip + k, 1.0)]);
        rhs.push(w);
        rows.push(vec![(ic + k, -2.0)]);
        rhs.push(0.0);
        rows.push(vec![(ic + k, -1.0), (ip + k, 1.0)]);
        rhs.push(-w);
    }
    let a = csc(rows.len(), nv, &rows);
    let pm = csc(
        nv,
        nv,
        &(0..nv)
            .map(|j| {
                if p_diag[j] != 0.0 {
                    vec![(j, p_diag[j])]
                } else {
                    Vec::new()
                }
            })
            .collect::<Vec<_>>(),
    );
    let mut cones = vec![
        SupportedConeT::ZeroConeT(n_zero),
        SupportedConeT::NonnegativeConeT(n_nonneg),
    ];
    cones.extend((0..n).map(|_| SupportedConeT::SecondOrderConeT(3)));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .map_err(|e| ConvexError::Solver(format!("{e:?}")))?;
    let started = std::time::Instant::now();
    let mut solver = DefaultSolver::new(&pm, &q, &a, &rhs, &cones, settings)
        .map_err(|e| ConvexError::Solver(format!("{e:?}")))?;
    solver.solve();
    let solve_s = started.elapsed().as_secs_f64();
    let sol = &solver.solution;
    let status = match sol.status {
        SolverStatus::Solved => ConvexStatus::Solved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            ConvexStatus::Infeasible
        }
        _ => ConvexStatus::NumericalError,
    };
    let x = &sol.x;
    let power_w: Vec<f64> = (0..n).map(|k| x[ip + k] * KW).collect();
    let chemical_w: Vec<f64> = (0..n).map(|k| x[ic + k] * KW).collect();
    let mut soc = vec![input.soc_init];
    soc.extend((0..n).map(|k| x[is + k]));
    let relaxation_gap = (0..n)
        .filter_map(|k| {
            let (p, c, w) = (x[ip + k], x[ic + k], ws[k]);
            let loss = c * c / w;
            (loss * KW > 1.0).then(|| ((c - p) - loss).abs() / loss)
        })
        .fold(0.0, f64::max);
    let objective_g = constant_g
        + (0..n)
            .map(|k| 0.5 * p_diag[ip + k] * x[ip + k] * x[ip + k] + q[ip + k] * x[ip + k])
            .sum::<f64>();
    Ok((
        ConvexSolution {
            status,
            objective_g,
            power_w,
            chemical_w,
            soc,
            relaxation_gap,
            iterations: sol.iterations,
            solve_s,
        },
        models,
    ))
}

/// A CSC matrix from rows of `(column, value)`.
fn csc(m: usize, n: usize, rows: &[Vec<(usize, f64)>]) -> CscMatrix<f64> {
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for (i, r) in rows.iter().enumerate() {
        for &(j, v) in r {
            cols[j].push((i, v));
        }
    }
    let mut colptr = Vec::with_capacity(n + 1);
    let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
    colptr.push(0);
    for c in &mut cols {
        c.sort_by_key(|e| e.0);
        for &(i, v) in c.iter() {
            rowval.push(i);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lower_hull_drops_points_above_it() {
        let mut t = CandidateTable::default();
        for (p, f) in [(0.0, 3.0), (1.0, 1.0), (2.0, 2.5), (3.0, 0.5), (2.0, 0.8)] {
            t.power_w.push(p);
            t.fuel_g.push(f);
            t.engine_on.push(true);
            t.controls.push(crate::model::Control {
                engine_on: true,
                u1: 0.0,
                u2: 0.0,
                i1: 0,
                i2: 0,
            });
        }
        // (2, 2.5) lies above; so does (2, 0.8), above the chord from (1, 1) to (3, 0.5).
        assert_eq!(hull_candidates(&t, true), vec![0, 1, 3]);
        assert!(hull_candidates(&t, false).is_empty());
    }
}
