//! The DP's vector kernels: one inner loop ([`block`]) written once over a small
//! vector abstraction ([`Simd`]), compiled for x86-64 AVX2 + FMA, x86-64
//! AVX-512 and AArch64 NEON, beside the portable loop of `kernel.rs`, which is
//! the reference. Which one runs is chosen per solve ([`Kernel`]): the best the
//! CPU has, or the one `EMSBENCH_SIMD` (or [`DpSettings::kernel`]) forces.
//!
//! **Same bits on every kernel.** Each vector operation is the portable loop's
//! operation lane by lane, in the same order: IEEE add, subtract, multiply,
//! divide and square root (all correctly rounded, so equal on every
//! instruction set); no fused multiply-add anywhere (Rust never contracts a
//! multiply and an add into an FMA, and the kernels call no FMA intrinsic; the
//! AVX2 kernel is compiled with FMA enabled only because every CPU it targets
//! has it and detection asks for the pair); truncating conversions; and the
//! minimum of NaN-free values, which does not depend on the order it is taken
//! in. tests/dp_simd.rs checks this over every kernel the CPU has.
//!
//! [`DpSettings::kernel`]: super::DpSettings::kernel

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
#[cfg(target_arch = "aarch64")]
mod neon;

#[cfg(target_arch = "x86_64")]
pub(super) use avx2::Avx2;
#[cfg(target_arch = "x86_64")]
pub(super) use avx512::Avx512;
#[cfg(target_arch = "aarch64")]
pub(super) use neon::Neon;

use super::super::problem::Problem;
use super::grid::Grid;
use crate::vehicle::BatteryWeights;

/// The environment variable that forces a kernel (`portable`, `avx2`, `avx512`,
/// `neon`), for tests and benchmarks.
pub const ENV: &str = "EMSBENCH_SIMD";

/// A build of the DP's inner loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// The portable loop (the reference; every machine).
    Portable,
    /// x86-64 with AVX2 and FMA (4 lanes).
    Avx2,
    /// x86-64 with AVX-512 F/DQ/VL/BW (8 lanes).
    Avx512,
    /// AArch64 NEON (2 lanes).
    Neon,
}

/// Why a kernel cannot run: a name that is none, or a CPU without it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KernelError {
    /// Not a kernel's name.
    #[error(
        "{ENV}={0:?} is not a kernel: use portable, avx2, avx512 or neon (or unset it for the \
         best this CPU has)"
    )]
    Unknown(String),
    /// This CPU lacks what the kernel needs.
    #[error(
        "the {kernel} kernel was asked for ({source_of_request}) but this CPU lacks {needs}; \
         kernels this CPU has: {available} (unset {ENV} for the best of them)"
    )]
    Unavailable {
        /// The kernel asked for.
        kernel: &'static str,
        /// Where the request came from (`EMSBENCH_SIMD=…` or the settings).
        source_of_request: String,
        /// The instruction sets it needs.
        needs: &'static str,
        /// The kernels this CPU runs, comma-separated.
        available: String,
    },
}

impl Kernel {
    /// Every kernel, portable first.
    pub const ALL: [Kernel; 4] = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512, Kernel::Neon];

    /// The name `dp --json` reports as `simd` and `EMSBENCH_SIMD` takes.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
            Kernel::Neon => "neon",
        }
    }

    /// The kernel of a name (`EMSBENCH_SIMD`'s values), case-insensitive.
    pub fn parse(name: &str) -> Result<Kernel, KernelError> {
        let n = name.trim().to_ascii_lowercase();
        Kernel::ALL
            .into_iter()
            .find(|k| k.name() == n)
            .ok_or_else(|| KernelError::Unknown(name.to_string()))
    }

    /// What the kernel needs of the CPU, for messages.
    fn needs(self) -> &'static str {
        match self {
            Kernel::Portable => "nothing",
            Kernel::Avx2 => "x86-64 AVX2 and FMA",
            Kernel::Avx512 => "x86-64 AVX-512 (F, DQ, VL, BW)",
            Kernel::Neon => "AArch64 NEON",
        }
    }

    /// Whether this CPU runs the kernel (run-time detection).
    pub fn available(self) -> bool {
        Token::detect(self).is_some()
    }

    /// The kernels this CPU runs, portable first.
    pub fn available_kernels() -> Vec<Kernel> {
        Kernel::ALL.into_iter().filter(|k| k.available()).collect()
    }

    /// The fastest kernel this CPU runs.
    pub fn best() -> Kernel {
        [Kernel::Avx512, Kernel::Avx2, Kernel::Neon]
            .into_iter()
            .find(|k| k.available())
            .unwrap_or(Kernel::Portable)
    }

    /// The kernel `EMSBENCH_SIMD` forces, if set (an unknown name or one this
    /// CPU lacks is an error that says what to do).
    pub fn from_env() -> Result<Option<Kernel>, KernelError> {
        let Some(v) = std::env::var_os(ENV) else {
            return Ok(None);
        };
        let v = v.to_string_lossy();
        if v.trim().is_empty() {
            return Ok(None);
        }
        let k = Kernel::parse(&v)?;
        k.check(&format!("{ENV}={v}"))?;
        Ok(Some(k))
    }

    /// `Ok` when this CPU runs the kernel; else why not, naming `source`.
    fn check(self, source: &str) -> Result<(), KernelError> {
        if self.available() {
            return Ok(());
        }
        Err(KernelError::Unavailable {
            kernel: self.name(),
            source_of_request: source.to_string(),
            needs: self.needs(),
            available: Kernel::available_kernels()
                .iter()
                .map(|k| k.name())
                .collect::<Vec<_>>()
                .join(", "),
        })
    }

    /// The kernel a solve with `forced` (the settings' choice) runs: that one,
    /// else `EMSBENCH_SIMD`'s, else the best this CPU has; with its token.
    pub(super) fn select(forced: Option<Kernel>) -> Result<Token, KernelError> {
        let kernel = match forced {
            Some(k) => {
                k.check("by the DP settings")?;
                k
            }
            None => Kernel::from_env()?.unwrap_or_else(Kernel::best),
        };
        Ok(Token::detect(kernel).unwrap_or(Token::Portable))
    }
}

impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Proof that this CPU runs a kernel: the vector kernels' tokens are made only
/// by [`Token::detect`] after run-time feature detection, so no vector
/// instruction can be reached on a CPU without it.
#[derive(Debug, Clone, Copy)]
pub(super) enum Token {
    /// The portable loop.
    Portable,
    /// AVX2 + FMA.
    #[cfg(target_arch = "x86_64")]
    Avx2(avx2::Avx2),
    /// AVX-512.
    #[cfg(target_arch = "x86_64")]
    Avx512(avx512::Avx512),
    /// NEON.
    #[cfg(target_arch = "aarch64")]
    Neon(neon::Neon),
}

impl Token {
    /// The token of `kernel` when this CPU runs it.
    fn detect(kernel: Kernel) -> Option<Token> {
        match kernel {
            Kernel::Portable => Some(Token::Portable),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => avx2::Avx2::detect().map(Token::Avx2),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => avx512::Avx512::detect().map(Token::Avx512),
            #[cfg(target_arch = "aarch64")]
            Kernel::Neon => neon::Neon::detect().map(Token::Neon),
            #[allow(unreachable_patterns)]
            _ => None,
        }
    }

    /// The token for a grid of `m` points: the AVX2 kernel's 32-bit cell
    /// indices hold fewer than 2³¹ points (a grid beyond that, far past any
    /// memory limit, runs the portable loop, and reports it).
    pub(super) fn for_grid(self, m: usize) -> Token {
        let _ = m; // (read on x86-64 only)
        match self {
            #[cfg(target_arch = "x86_64")]
            Token::Avx2(_) if m > i32::MAX as usize => Token::Portable,
            t => t,
        }
    }

    /// The kernel this token runs.
    pub(super) fn kernel(self) -> Kernel {
        match self {
            Token::Portable => Kernel::Portable,
            #[cfg(target_arch = "x86_64")]
            Token::Avx2(_) => Kernel::Avx2,
            #[cfg(target_arch = "x86_64")]
            Token::Avx512(_) => Kernel::Avx512,
            #[cfg(target_arch = "aarch64")]
            Token::Neon(_) => Kernel::Neon,
        }
    }
}

/// What the inner loop needs of a vector instruction set: `N` lanes of f64 and
/// their comparison masks. Implemented only by the detection tokens, whose
/// existence proves the instructions run, so the methods are safe to call.
/// Every method is `#[inline(always)]`: it is compiled into the caller's
/// `#[target_feature]` function (the fills of `kernel.rs`).
pub(super) trait Simd: Copy {
    /// A vector of f64.
    type V: Copy;
    /// A lane mask (the result of a comparison).
    type M: Copy;
    /// A vector of grid cell indices.
    type I: Copy;
    /// Lanes per vector (≤ 8, dividing [`LANES`](super::kernel::LANES)).
    const N: usize;

    fn splat(self, v: f64) -> Self::V;
    /// `N` values from `s[at..at + N]` (bounds checked).
    fn load(self, s: &[f64], at: usize) -> Self::V;
    /// The lanes into `out[..N]`.
    fn store(self, v: Self::V, out: &mut [f64; 8]);
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    fn sub(self, a: Self::V, b: Self::V) -> Self::V;
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    fn div(self, a: Self::V, b: Self::V) -> Self::V;
    fn sqrt(self, a: Self::V) -> Self::V;
    /// `|a|` (the sign bit cleared, as `f64::abs`).
    fn abs(self, a: Self::V) -> Self::V;
    /// Lane-wise `max(a, b)` for non-NaN `a` (`f64::max` then agrees; a NaN
    /// `a` gives `b`, as `f64::max(NaN, b)`).
    fn max(self, a: Self::V, b: Self::V) -> Self::V;
    /// Lane-wise `min(a, b)` for non-NaN `a` (as `max`).
    fn min(self, a: Self::V, b: Self::V) -> Self::V;
    fn lt(self, a: Self::V, b: Self::V) -> Self::M;
    fn le(self, a: Self::V, b: Self::V) -> Self::M;
    fn ge(self, a: Self::V, b: Self::V) -> Self::M;
    fn and(self, a: Self::M, b: Self::M) -> Self::M;
    /// `a & !b`.
    fn and_not(self, a: Self::M, b: Self::M) -> Self::M;
    /// Lane `t` of the mask as bit `t`.
    fn bits(self, m: Self::M) -> u32;
    /// `m ? a : b` lane-wise.
    fn select(self, m: Self::M, a: Self::V, b: Self::V) -> Self::V;
    /// The cell of `x ≥ 0` (already clamped below): `min(trunc(x), last)` as
    /// indices and as f64 (the portable `(x as usize).min(last)`).
    fn cell(self, x: Self::V, last: usize) -> (Self::I, Self::V);
    /// `s[cell]` lane-wise; every index is ≤ `last` < `s.len()` (the caller's
    /// `cell` guarantees it; checked in debug builds).
    fn gather(self, s: &[f64], cell: Self::I) -> Self::V;
    /// The least lane.
    fn reduce_min(self, v: Self::V) -> f64;
}

/// The whole of the portable `Run::best` (`kernel.rs`) for whole vectors of
/// `S::N` candidates of a run (`(power_w, fuel_g)`, padded): the battery transition, the weighted objective's battery
/// price where there are weights, the lookups and the minimum in registers.
/// Returns the least cost and how many candidates it did (all of a padded run;
/// the portable loop does any rest). Each step is the portable loop's, lane by
/// lane, in its order (see the module's note).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn block<S: Simd>(
    s: S,
    p: &Problem,
    g: &Grid,
    j: usize,
    kappa: f64,
    run: (&[f64], &[f64]),
    jn: &[f64],
    node: Option<(f64, f64)>,
    battery: Option<(BatteryWeights, f64)>,
) -> (f64, usize) {
    match battery {
        None => block_of::<S, false>(s, p, g, j, kappa, run, jn, node, (0.0, 0.0, 0.0)),
        Some((w, dt)) => block_of::<S, true>(
            s,
            p,
            g,
            j,
            kappa,
            run,
            jn,
            node,
            (w.loss_g_per_kj, w.wear_g_per_ah, dt),
        ),
    }
}

/// [`block`] without (`W = false`) or with the battery weights `(loss g/kJ,
/// wear g/Ah, Δt s)`: two loops, no test per vector.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn block_of<S: Simd, const W: bool>(
    s: S,
    p: &Problem,
    g: &Grid,
    j: usize,
    kappa: f64,
    (power_w, fuel_g): (&[f64], &[f64]),
    jn: &[f64],
    node: Option<(f64, f64)>,
    (loss, wear, dt): (f64, f64, f64),
) -> (f64, usize) {
    let b = &p.battery;
    let n = power_w.len().min(fuel_g.len());
    let last = jn.len() - 2;
    let (lo, hi) = (&jn[..=last], &jn[1..]);
    let voc_v = g.voc[j];
    let set = |v: f64| s.splat(v);
    let (soc, voc, vv) = (set(g.soc[j]), set(voc_v), set(voc_v * voc_v));
    let (r_chg, r_dis, k) = (set(g.r_chg[j]), set(g.r_dis[j]), set(kappa));
    let (i_dis, i_chg) = (set(b.current_max_discharge_a), set(-b.current_max_charge_a));
    let (s_min, s_max) = (set(b.soc_min), set(b.soc_max));
    let (vmin, vinv) = (set(g.min), set(g.inv_step));
    let (zero, one, two, four, inf) = (set(0.0), set(1.0), set(2.0), set(4.0), set(f64::INFINITY));
    let (loss_v, wear_v, dt_v, kj, hour) = (set(loss), set(wear), set(dt), set(1e3), set(3600.0));
    let mut least = inf;
    let mut edge_best = f64::INFINITY;
    let mut l = 0;
    while l + S::N <= n {
        let (pw, f) = (s.load(power_w, l), s.load(fuel_g, l));
        // The battery transition (`Battery::transition_unchecked`): the
        // resistance by the power's sign, `disc = Voc² − 4·R·P`, `i = 2P/(Voc +
        // √max(disc, 0))`; `−i ≤ I_chg` is tested as `i ≥ −I_chg` (the same for
        // every non-NaN `i`).
        let r = s.select(s.lt(pw, zero), r_chg, r_dis);
        let disc = s.sub(vv, s.mul(s.mul(four, r), pw));
        let root = s.sqrt(s.max(disc, zero));
        let i = s.div(s.mul(two, pw), s.add(voc, root));
        let s1 = s.sub(soc, s.mul(i, k));
        let ok = s.and(
            s.and(
                s.and(s.ge(disc, zero), s.le(i, i_dis)),
                s.and(s.ge(i, i_chg), s.ge(s1, s_min)),
            ),
            s.le(s1, s_max),
        );
        // The lookups (`lookups`): cell, weight, both ends; a cell with an
        // infinite end is masked (zeros, so no NaN) and settled below.
        let x = s.mul(s.sub(s1, vmin), vinv);
        let (cell, cell_f) = s.cell(s.max(x, zero), last);
        let w = s.min(s.max(s.sub(x, cell_f), zero), one);
        let (a, bb) = (s.gather(lo, cell), s.gather(hi, cell));
        let finite = s.and(s.lt(a, inf), s.lt(bb, inf));
        let (a0, b0) = (s.select(finite, a, zero), s.select(finite, bb, zero));
        let v = s.add(a0, s.mul(w, s.sub(b0, a0)));
        let mut cost = s.select(s.and(ok, finite), s.add(f, v), inf);
        // The weighted objective's battery price (`BatteryWeights::cost_g` of
        // the loss `R·i²` and the current), added after the lookup as the
        // portable loop adds it.
        let extra = if W {
            let loss_w = s.mul(s.mul(r, i), i);
            let e = s.add(
                s.mul(loss_v, s.div(s.mul(loss_w, dt_v), kj)),
                s.mul(wear_v, s.div(s.mul(s.abs(i), dt_v), hour)),
            );
            cost = s.add(cost, e);
            Some(e)
        } else {
            None
        };
        least = s.min(cost, least);
        let edges = s.bits(s.and_not(ok, finite));
        if edges != 0 {
            // A cell with an infinite end: settled by `interp_edge` (rare).
            let (mut next, mut ex) = ([0.0; 8], [0.0; 8]);
            s.store(s1, &mut next);
            if let Some(e) = extra {
                s.store(e, &mut ex);
            }
            for (t, &s1) in next[..S::N].iter().enumerate() {
                if (edges >> t) & 1 == 1 {
                    let mut cost = fuel_g[l + t] + g.interp(jn, s1, node);
                    if W {
                        cost += ex[t];
                    }
                    if cost < edge_best {
                        edge_best = cost;
                    }
                }
            }
        }
        l += S::N;
    }
    let best = s.reduce_min(least);
    (if edge_best < best { edge_best } else { best }, l)
}
