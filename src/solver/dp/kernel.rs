//! The backward pass's inner loop: a step's candidates padded to whole vectors,
//! the battery transition and the lookups of the cost-to-go, in the portable
//! build (the reference) and the vector kernels of [`super::simd`], which give
//! the same bits. A vector kernel is reached only through its token
//! ([`Token`]), which run-time feature detection alone can create.

use super::super::problem::{Problem, SolverStep};
use super::grid::{min, Grid};
#[cfg(test)]
use super::simd::Kernel;
use super::simd::{self, Simd, Token};
use super::{BATCH, CHUNK};
use crate::vehicle::BatteryWeights;

/// The vector build a fill runs with: [`Scalar`] (the portable loop alone) or
/// a vector kernel's token.
pub(super) trait Lanes: Copy {
    /// The vector part of [`Run::best`]: the least cost over the whole vectors
    /// of the run and how many candidates that covered (0 for [`Scalar`]).
    #[allow(clippy::too_many_arguments)]
    fn block(
        self,
        p: &Problem,
        g: &Grid,
        j: usize,
        kappa: f64,
        run: &Run,
        jn: &[f64],
        node: Option<(f64, f64)>,
        battery: Option<(BatteryWeights, f64)>,
    ) -> (f64, usize);
}

/// No vector kernel: the portable loop does every candidate.
#[derive(Clone, Copy)]
pub(super) struct Scalar;

impl Lanes for Scalar {
    #[inline(always)]
    fn block(
        self,
        _: &Problem,
        _: &Grid,
        _: usize,
        _: f64,
        _: &Run,
        _: &[f64],
        _: Option<(f64, f64)>,
        _: Option<(BatteryWeights, f64)>,
    ) -> (f64, usize) {
        (f64::INFINITY, 0)
    }
}

impl<S: Simd> Lanes for S {
    #[inline(always)]
    fn block(
        self,
        p: &Problem,
        g: &Grid,
        j: usize,
        kappa: f64,
        run: &Run,
        jn: &[f64],
        node: Option<(f64, f64)>,
        battery: Option<(BatteryWeights, f64)>,
    ) -> (f64, usize) {
        simd::block(
            self,
            p,
            g,
            j,
            kappa,
            (run.power_w, run.fuel_g),
            jn,
            node,
            battery,
        )
    }
}

/// Per-task buffers of the inner loop (allocated once per task, not per call).
pub(super) struct Scratch {
    pub(super) next: [f64; BATCH],
    /// The battery weights' price of each candidate of the batch \[g\].
    pub(super) extra: [f64; BATCH],
    pub(super) allowed: [bool; BATCH],
    pub(super) edge: [bool; BATCH],
    pub(super) cost: [f64; BATCH],
}

impl Scratch {
    pub(super) fn new() -> Self {
        Scratch {
            next: [0.0; BATCH],
            extra: [0.0; BATCH],
            allowed: [false; BATCH],
            edge: [false; BATCH],
            cost: [0.0; BATCH],
        }
    }
}

/// One engine block of a step's candidates as the inner loop reads them:
/// ascending power (charging, `P < 0`, first), padded to a multiple of [`LANES`]
/// (see [`Padded`]).
#[derive(Clone, Copy)]
pub(super) struct Run<'a> {
    pub(super) fuel_g: &'a [f64],
    pub(super) power_w: &'a [f64],
}

/// Candidates per vector of the inner loop.
pub(super) const LANES: usize = 8;

/// A stage's two engine blocks, each padded to a multiple of [`LANES`] by
/// repeating its last candidate: a duplicate lands where the original does and
/// cannot change a minimum, and the inner loop then runs in whole vectors with
/// no scalar remainder. Buffers are reused from stage to stage.
#[derive(Default)]
pub(super) struct Padded {
    pub(super) fuel_g: [Vec<f64>; 2],
    pub(super) power_w: [Vec<f64>; 2],
}

impl Padded {
    pub(super) fn fill(&mut self, fuel_g: &[f64], power_w: &[f64], n_off: usize) {
        for (b, range) in [(0, 0..n_off), (1, n_off..fuel_g.len())] {
            let (f, p) = (&mut self.fuel_g[b], &mut self.power_w[b]);
            f.clear();
            p.clear();
            f.extend_from_slice(&fuel_g[range.clone()]);
            p.extend_from_slice(&power_w[range]);
            if let (Some(&lf), Some(&lp)) = (f.last(), p.last()) {
                let padded = f.len().div_ceil(LANES) * LANES;
                f.resize(padded, lf);
                p.resize(padded, lp);
            }
        }
    }

    pub(super) fn runs(&self) -> [Run<'_>; 2] {
        [0, 1].map(|b| Run {
            fuel_g: &self.fuel_g[b],
            power_w: &self.power_w[b],
        })
    }
}

impl Run<'_> {
    /// Least `fuel + J(next SoC)` over the run from grid point `j`. Sorted by
    /// power, the candidates the battery rejects sit at the ends of the run, so
    /// the loop is straight-line with predictable branches.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn best<L: Lanes>(
        &self,
        lanes: L,
        p: &Problem,
        g: &Grid,
        j: usize,
        kappa: f64,
        jn: &[f64],
        node: Option<(f64, f64)>,
        battery: Option<(BatteryWeights, f64)>,
        scratch: &mut Scratch,
    ) -> f64 {
        let (s, voc, r_chg, r_dis) = (g.soc[j], g.voc[j], g.r_chg[j], g.r_dis[j]);
        let (mut best, done) = lanes.block(p, g, j, kappa, self, jn, node, battery);
        let Scratch {
            next,
            extra,
            allowed,
            edge,
            cost,
        } = scratch;
        let (lo_j, hi_j) = (&jn[..jn.len() - 1], &jn[1..]);
        // The portable loop (and any remainder of a vector kernel; the padded
        // blocks leave none): two passes per batch, the battery transition for
        // a batch of candidates (straight-line arithmetic, the resistance
        // chosen by the power's sign), then the interpolation lookups.
        let (power_w, fuel_g) = (&self.power_w[done..], &self.fuel_g[done..]);
        for (pw, fuel) in power_w.chunks(BATCH).zip(fuel_g.chunks(BATCH)) {
            let n = pw.len();
            for (l, ((nx, ok), &pw)) in next[..n]
                .iter_mut()
                .zip(allowed[..n].iter_mut())
                .zip(pw)
                .enumerate()
            {
                let r = if pw < 0.0 { r_chg } else { r_dis };
                let (i, s1, a) = p.battery.transition_unchecked(s, voc, r, pw, kappa);
                *nx = s1;
                *ok = a;
                if let Some((w, dt)) = battery {
                    extra[l] = w.cost_g(r * i * i, i, dt);
                }
            }
            // Lookups without branches: a cell with an infinite end is masked (its
            // arithmetic done on zeros, so no NaN arises) and settled afterwards
            // by `interp_edge`, rarely needed.
            lookups(
                g,
                lo_j,
                hi_j,
                &next[..n],
                &allowed[..n],
                fuel,
                &mut edge[..n],
                &mut cost[..n],
            );
            for l in 0..n {
                if edge[l] {
                    // A cell with an infinite end: `interp` settles it.
                    cost[l] = fuel[l] + g.interp(jn, next[l], node);
                }
                if battery.is_some() {
                    cost[l] += extra[l];
                }
                // NaN-free by construction (finite fuel plus a finite or +∞
                // cost-to-go; +∞ never meets −∞), so `<` picks the minimum
                // `total_cmp` would, without its integer detour in this loop.
                debug_assert!(!cost[l].is_nan());
                if cost[l] < best {
                    best = cost[l];
                }
            }
        }
        best
    }

    /// Whether the run's lowest-power candidate meets the limits that bind at low
    /// power (charge current, upper SoC) from grid point `j`; then so does every
    /// candidate of the run, as current and next SoC are monotone in power.
    #[inline(always)]
    pub(super) fn low_side_free(
        &self,
        p: &Problem,
        g: &Grid,
        j: usize,
        kappa: f64,
        top: f64,
    ) -> bool {
        let Some(&pw) = self.power_w.first() else {
            return true;
        };
        let r = if pw >= 0.0 { g.r_dis[j] } else { g.r_chg[j] };
        let (i, s1, _) = p
            .battery
            .transition_unchecked(g.soc[j], g.voc[j], r, pw, kappa);
        -i <= p.battery.current_max_charge_a && s1 <= top
    }
}

/// A step's candidates, all and Pareto, padded for the inner loop.
pub(super) fn fill_padded(padded: &mut [Padded; 2], st: &SolverStep) {
    padded[0].fill(&st.fuel_g, &st.power_w, st.n_off);
    let pa = &st.pareto;
    padded[1].fill(&pa.fuel_g, &pa.power_w, pa.n_off);
}

/// The lookup half of the inner loop: for each candidate with next SoC `next[l]`,
/// `cost[l] = fuel[l] + J(next[l])` when the cell's ends are finite, `+∞` when the
/// battery rejects it; `edge[l]` marks an allowed candidate whose cell has an
/// infinite end (settled by [`Grid::interp_edge`]). No branches, no NaN: a masked
/// cell's arithmetic runs on zeros. `lo[i] = J[i]`, `hi[i] = J[i+1]`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn lookups(
    g: &Grid,
    lo: &[f64],
    hi: &[f64],
    next: &[f64],
    allowed: &[bool],
    fuel: &[f64],
    edge: &mut [bool],
    cost: &mut [f64],
) {
    let last = lo.len() - 1;
    for l in 0..fuel.len() {
        let x = (next[l] - g.min) * g.inv_step;
        let i = (x.max(0.0) as usize).min(last);
        let w = (x - i as f64).clamp(0.0, 1.0);
        let (a, b) = (lo[i], hi[i]);
        let finite = (a < f64::INFINITY) & (b < f64::INFINITY);
        let (a0, b0) = if finite { (a, b) } else { (0.0, 0.0) };
        let v = a0 + w * (b0 - a0);
        edge[l] = allowed[l] & !finite;
        cost[l] = if allowed[l] & finite {
            fuel[l] + v
        } else {
            f64::INFINITY
        };
    }
}

/// One backward stage's inputs, shared by the tasks that fill its grid points.
pub(super) struct Stage<'a> {
    pub(super) p: &'a Problem,
    pub(super) g: &'a Grid,
    pub(super) kappa: f64,
    pub(super) full: [Run<'a>; 2],
    pub(super) pareto: [Run<'a>; 2],
    pub(super) prune: bool,
    pub(super) jn: [&'a [f64]; 2],
    pub(super) nodes: [Option<(f64, f64)>; 2],
    pub(super) start_fuel: f64,
    /// The battery weights and the step length, for a weighted objective.
    pub(super) battery: Option<(BatteryWeights, f64)>,
    /// The highest SoC the next stage stores (the window's top, or a band's).
    pub(super) top: f64,
}

impl Stage<'_> {
    /// Least cost of engine block `b` from grid point `j`, over its Pareto
    /// candidates when `pareto` (see [`Run::low_side_free`]).
    #[inline(always)]
    pub(super) fn block<L: Lanes>(
        &self,
        lanes: L,
        b: usize,
        j: usize,
        pareto: bool,
        scratch: &mut Scratch,
    ) -> f64 {
        let run = if pareto {
            &self.pareto[b]
        } else {
            &self.full[b]
        };
        run.best(
            lanes,
            self.p,
            self.g,
            j,
            self.kappa,
            self.jn[b],
            self.nodes[b],
            self.battery,
            scratch,
        )
    }

    /// `J_k` at grid points `j0..j0 + off.len()`, engine off (and on, with two
    /// states).
    #[inline(always)]
    pub(super) fn fill<L: Lanes>(
        &self,
        lanes: L,
        j0: usize,
        off: &mut [f64],
        on: Option<&mut [f64]>,
    ) {
        let scratch = &mut Scratch::new();
        // Where each block may use its Pareto candidates, for the whole chunk in
        // one straight loop (it vectorises) rather than point by point.
        let mut pareto = [[false; CHUNK]; 2];
        let len = off.len().min(CHUNK);
        if self.prune {
            for (b, flags) in pareto.iter_mut().enumerate() {
                for (l, f) in flags[..len].iter_mut().enumerate() {
                    *f = self.full[b].low_side_free(self.p, self.g, j0 + l, self.kappa, self.top);
                }
            }
        }
        match on {
            Some(on) => {
                for (l, (a, b)) in off.iter_mut().zip(on.iter_mut()).enumerate() {
                    let (c_off, c_on) = (
                        self.block(lanes, 0, j0 + l, pareto[0][l], scratch),
                        self.block(lanes, 1, j0 + l, pareto[1][l], scratch),
                    );
                    *a = min(c_on + self.start_fuel, c_off);
                    *b = min(c_on, c_off);
                }
            }
            None => {
                for (l, a) in off.iter_mut().enumerate() {
                    *a = min(
                        self.block(lanes, 0, j0 + l, pareto[0][l], scratch),
                        self.block(lanes, 1, j0 + l, pareto[1][l], scratch),
                    );
                }
            }
        }
    }

    /// The fill compiled for AVX2 + FMA, with the AVX2 kernel as the inner loop.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,fma")]
    fn fill_avx2(&self, t: simd::Avx2, j0: usize, off: &mut [f64], on: Option<&mut [f64]>) {
        self.fill(t, j0, off, on)
    }

    /// The fill compiled for AVX-512, with the AVX-512 kernel as the inner loop.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw,avx,avx2,fma")]
    fn fill_avx512(&self, t: simd::Avx512, j0: usize, off: &mut [f64], on: Option<&mut [f64]>) {
        self.fill(t, j0, off, on)
    }

    /// The fill compiled for NEON, with the NEON kernel as the inner loop.
    #[cfg(target_arch = "aarch64")]
    #[target_feature(enable = "neon")]
    fn fill_neon(&self, t: simd::Neon, j0: usize, off: &mut [f64], on: Option<&mut [f64]>) {
        self.fill(t, j0, off, on)
    }

    /// Fills grid points `j0..` of both engine states (`on` with the engine
    /// state) with the kernel of `token`.
    pub(super) fn run(&self, token: Token, j0: usize, off: &mut [f64], on: Option<&mut [f64]>) {
        // SAFETY (each `unsafe` below): the token exists only when run-time
        // detection found on this CPU every feature the fill is compiled for.
        #[allow(unsafe_code)]
        match token {
            Token::Portable => self.fill(Scalar, j0, off, on),
            #[cfg(target_arch = "x86_64")]
            Token::Avx2(t) => unsafe { self.fill_avx2(t, j0, off, on) },
            #[cfg(target_arch = "x86_64")]
            Token::Avx512(t) => unsafe { self.fill_avx512(t, j0, off, on) },
            #[cfg(target_arch = "aarch64")]
            Token::Neon(t) => unsafe { self.fill_neon(t, j0, off, on) },
        }
    }
}

#[cfg(test)]
mod tests {
    //! Every kernel this CPU has against the portable loop on the f64 result
    //! of each grid point (the solver's tests compare what it stores, in f32,
    //! which would hide a last-bit difference of the f64 recursion).
    use super::*;
    use crate::cycle;
    use crate::model::Model;
    use crate::vehicle::Vehicle;

    #[test]
    fn every_kernel_gives_the_portable_f64_bits_per_grid_point() {
        let model = Model::new(Vehicle::builtin());
        let c = cycle::builtin("us06").unwrap();
        let step = 0.004;
        let p = Problem::build(&model, &c, step).unwrap();
        let g = Grid::new(&p, step);
        // A cost-to-go that falls with SoC, +∞ below a third of the grid (edge
        // cells, the boundary node) and with an uneven last bit everywhere.
        let jn: Vec<f64> = (0..g.m)
            .map(|i| {
                if i < g.m / 3 {
                    f64::INFINITY
                } else {
                    900.0 - 0.731 * i as f64 + (i as f64 * 0.37).sin() * 1e-3
                }
            })
            .collect();
        let node = Some((g.soc[g.m / 3] - 0.3 * step, 901.0));
        let tokens: Vec<Token> = Kernel::available_kernels()
            .into_iter()
            .filter_map(|k| Kernel::select(Some(k)).ok())
            .collect();
        let mut padded = [Padded::default(), Padded::default()];
        let (mut s1, mut s2) = (Scratch::new(), Scratch::new());
        let weights = BatteryWeights {
            loss_g_per_kj: 0.13,
            wear_g_per_ah: 0.7,
        };
        let mut compared = 0usize;
        for st in p.steps.iter().step_by(7) {
            fill_padded(&mut padded, st);
            let kappa = p.battery.soc_per_amp(st.dt_s);
            for run in padded[0].runs().iter().chain(padded[1].runs().iter()) {
                for battery in [None, Some((weights, st.dt_s))] {
                    for j in 0..g.m {
                        let want = run.best(Scalar, &p, &g, j, kappa, &jn, node, battery, &mut s1);
                        for &t in &tokens {
                            let got = match t {
                                Token::Portable => {
                                    run.best(Scalar, &p, &g, j, kappa, &jn, node, battery, &mut s2)
                                }
                                #[cfg(target_arch = "x86_64")]
                                Token::Avx2(v) => {
                                    run.best(v, &p, &g, j, kappa, &jn, node, battery, &mut s2)
                                }
                                #[cfg(target_arch = "x86_64")]
                                Token::Avx512(v) => {
                                    run.best(v, &p, &g, j, kappa, &jn, node, battery, &mut s2)
                                }
                                #[cfg(target_arch = "aarch64")]
                                Token::Neon(v) => {
                                    run.best(v, &p, &g, j, kappa, &jn, node, battery, &mut s2)
                                }
                            };
                            assert_eq!(
                                got.to_bits(),
                                want.to_bits(),
                                "{}: {got} vs portable {want} at grid point {j}",
                                t.kernel()
                            );
                            compared += usize::from(want.is_finite());
                        }
                    }
                }
            }
        }
        assert!(compared > 1000, "only {compared} finite values compared");
    }
}
