//! The backward pass's inner loop: a step's candidates padded to whole vectors,
//! the battery transition and the lookups of the cost-to-go, in a portable build
//! and an AVX-512 build that gives the same bits. The AVX-512 path is reached
//! only through an [`Avx512`] token, which run-time feature detection alone can
//! create.

use super::super::problem::{Problem, SolverStep};
use super::grid::{min, Grid};
use super::{BATCH, CHUNK};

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
    pub(super) fn best<const SIMD: bool>(
        &self,
        p: &Problem,
        g: &Grid,
        j: usize,
        kappa: f64,
        jn: &[f64],
        node: Option<(f64, f64)>,
        battery: Option<(crate::vehicle::BatteryWeights, f64)>,
        scratch: &mut Scratch,
    ) -> f64 {
        let (s, voc, r_chg, r_dis) = (g.soc[j], g.voc[j], g.r_chg[j], g.r_dis[j]);
        // (A weighted stage never gets the SIMD token: see `backward`.)
        let (mut best, done) = if SIMD && battery.is_none() {
            block_simd(p, g, j, kappa, self, jn, node)
        } else {
            (f64::INFINITY, 0)
        };
        let Scratch {
            next,
            extra,
            allowed,
            edge,
            cost,
        } = scratch;
        let (lo_j, hi_j) = (&jn[..jn.len() - 1], &jn[1..]);
        // The portable loop (and any remainder of the vector kernel; the padded
        // blocks leave none): two passes per batch, the battery transition for a batch of candidates (straight-
        // line arithmetic, the resistance chosen by the power's sign), then the
        // interpolation lookups.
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

/// The whole of [`Run::best`] for whole vectors of eight candidates with AVX-512:
/// the battery transition, the lookups and the minimum in registers. Returns the
/// least cost and how many candidates it did (a multiple of 8; the portable loop
/// does the rest). Every operation is the portable one lane-wise, in the same
/// order (no fused multiply-add; truncating conversion; `x ≥ −c` for `−x ≤ c`,
/// the same for every non-NaN `x`), and the minimum of NaN-free values does not
/// depend on their order, so the result is the same bits (tested).
#[inline(always)]
pub(super) fn block_simd(
    p: &Problem,
    g: &Grid,
    j: usize,
    kappa: f64,
    run: &Run,
    jn: &[f64],
    node: Option<(f64, f64)>,
) -> (f64, usize) {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: called only with SIMD = true, i.e. from `Stage::fill_avx512`,
        // which runs only when `simd_available()` found AVX-512F/DQ on this CPU.
        debug_assert!(simd_available());
        #[allow(unsafe_code)]
        unsafe {
            block_avx512(p, g, j, kappa, run, jn, node)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (p, g, j, kappa, run, jn, node);
        (f64::INFINITY, 0)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
#[allow(unsafe_code)]
pub(super) unsafe fn block_avx512(
    p: &Problem,
    g: &Grid,
    j: usize,
    kappa: f64,
    run: &Run,
    jn: &[f64],
    node: Option<(f64, f64)>,
) -> (f64, usize) {
    use std::arch::x86_64::*;
    let b = &p.battery;
    let n = run.power_w.len().min(run.fuel_g.len());
    let last = jn.len() - 2;
    let (lo, hi) = (&jn[..=last], &jn[1..]);
    let set = |v: f64| _mm512_set1_pd(v);
    let voc_v = g.voc[j];
    let (soc, voc, vv) = (set(g.soc[j]), set(voc_v), set(voc_v * voc_v));
    let (r_chg, r_dis, k) = (set(g.r_chg[j]), set(g.r_dis[j]), set(kappa));
    let (i_dis, i_chg) = (set(b.current_max_discharge_a), set(-b.current_max_charge_a));
    let (s_min, s_max) = (set(b.soc_min), set(b.soc_max));
    let (vmin, vinv) = (set(g.min), set(g.inv_step));
    let (zero, one, two, four, inf) = (
        _mm512_setzero_pd(),
        set(1.0),
        set(2.0),
        set(4.0),
        set(f64::INFINITY),
    );
    let vlast = _mm512_set1_epi64(last as i64);
    let mut least = inf;
    let mut edge_best = f64::INFINITY;
    let mut l = 0;
    while l + 8 <= n {
        // SAFETY: l + 8 ≤ n bounds the loads; the gather indices are clamped to
        // `last`, inside both `lo` and `hi`.
        let (pw, f) = unsafe {
            (
                _mm512_loadu_pd(run.power_w.as_ptr().add(l)),
                _mm512_loadu_pd(run.fuel_g.as_ptr().add(l)),
            )
        };
        // The battery transition (`Battery::transition_unchecked`).
        let charging = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(pw, zero);
        let r = _mm512_mask_blend_pd(charging, r_dis, r_chg);
        let disc = _mm512_sub_pd(vv, _mm512_mul_pd(_mm512_mul_pd(four, r), pw));
        let root = _mm512_sqrt_pd(_mm512_max_pd(disc, zero));
        let i = _mm512_div_pd(_mm512_mul_pd(two, pw), _mm512_add_pd(voc, root));
        let s1 = _mm512_sub_pd(soc, _mm512_mul_pd(i, k));
        let ok = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(disc, zero)
            & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(i, i_dis)
            & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(i, i_chg)
            & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(s1, s_min)
            & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(s1, s_max);
        // The lookups (`lookups`).
        let x = _mm512_mul_pd(_mm512_sub_pd(s1, vmin), vinv);
        let cell = _mm512_min_epu64(_mm512_cvttpd_epu64(_mm512_max_pd(x, zero)), vlast);
        let w = _mm512_min_pd(
            _mm512_max_pd(_mm512_sub_pd(x, _mm512_cvtepu64_pd(cell)), zero),
            one,
        );
        let (a, bb) = unsafe {
            (
                _mm512_i64gather_pd::<8>(cell, lo.as_ptr()),
                _mm512_i64gather_pd::<8>(cell, hi.as_ptr()),
            )
        };
        let finite =
            _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, inf) & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(bb, inf);
        let (a0, b0) = (
            _mm512_maskz_mov_pd(finite, a),
            _mm512_maskz_mov_pd(finite, bb),
        );
        let v = _mm512_add_pd(a0, _mm512_mul_pd(w, _mm512_sub_pd(b0, a0)));
        least = _mm512_min_pd(
            least,
            _mm512_mask_blend_pd(ok & finite, inf, _mm512_add_pd(f, v)),
        );
        let edges = ok & !finite;
        if edges != 0 {
            // A cell with an infinite end: settled by `interp_edge` (rare).
            let mut next = [0.0; 8];
            // SAFETY: `next` holds eight f64.
            unsafe { _mm512_storeu_pd(next.as_mut_ptr(), s1) };
            for (t, &s1) in next.iter().enumerate() {
                if (edges >> t) & 1 == 1 {
                    let cost = run.fuel_g[l + t] + g.interp(jn, s1, node);
                    if cost < edge_best {
                        edge_best = cost;
                    }
                }
            }
        }
        l += 8;
    }
    let best = _mm512_reduce_min_pd(least);
    (if edge_best < best { edge_best } else { best }, l)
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
    pub(super) battery: Option<(crate::vehicle::BatteryWeights, f64)>,
    /// The highest SoC the next stage stores (the window's top, or a band's).
    pub(super) top: f64,
}

impl Stage<'_> {
    /// Least cost of engine block `b` from grid point `j`, over its Pareto
    /// candidates when `pareto` (see [`Run::low_side_free`]).
    #[inline(always)]
    pub(super) fn block<const SIMD: bool>(
        &self,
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
        run.best::<SIMD>(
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
    pub(super) fn fill<const SIMD: bool>(
        &self,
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
                        self.block::<SIMD>(0, j0 + l, pareto[0][l], scratch),
                        self.block::<SIMD>(1, j0 + l, pareto[1][l], scratch),
                    );
                    *a = min(c_on + self.start_fuel, c_off);
                    *b = min(c_on, c_off);
                }
            }
            None => {
                for (l, a) in off.iter_mut().enumerate() {
                    *a = min(
                        self.block::<SIMD>(0, j0 + l, pareto[0][l], scratch),
                        self.block::<SIMD>(1, j0 + l, pareto[1][l], scratch),
                    );
                }
            }
        }
    }

    /// The fill compiled for AVX-512, with [`block_avx512`] as the inner loop
    /// (the same operations lane for lane as the portable build, so the same
    /// bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    pub(super) fn fill_avx512(&self, j0: usize, off: &mut [f64], on: Option<&mut [f64]>) {
        self.fill::<true>(j0, off, on)
    }

    /// Fills grid points `j0..` of both engine states (`on` with the engine
    /// state), with the AVX-512 build when given the token.
    pub(super) fn run(
        &self,
        simd: Option<Avx512>,
        j0: usize,
        off: &mut [f64],
        on: Option<&mut [f64]>,
    ) {
        #[cfg(target_arch = "x86_64")]
        if let Some(Avx512(())) = simd {
            // SAFETY: an `Avx512` exists only when `Avx512::detect` found every
            // feature `fill_avx512` is compiled for on this CPU.
            #[allow(unsafe_code)]
            unsafe {
                self.fill_avx512(j0, off, on)
            };
            return;
        }
        let _ = simd;
        self.fill::<false>(j0, off, on)
    }
}

/// Proof that this CPU runs [`Stage::fill_avx512`]: only [`Avx512::detect`]
/// makes one, so the AVX-512 path cannot be reached on a CPU without it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Avx512(());

impl Avx512 {
    /// The token, when run-time detection finds every feature the kernel needs.
    pub(super) fn detect() -> Option<Self> {
        simd_available().then_some(Avx512(()))
    }
}

/// Whether this CPU has every feature [`Stage::fill_avx512`] is compiled for.
fn simd_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("bmi1")
            && std::arch::is_x86_feature_detected!("bmi2")
            && std::arch::is_x86_feature_detected!("lzcnt")
            && std::arch::is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
