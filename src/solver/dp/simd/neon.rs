//! The [`Simd`] operations on AArch64 NEON (2 lanes of f64), behind the
//! [`Neon`] token that only run-time detection makes.
#![allow(unsafe_code)]

use std::arch::aarch64::*;

use super::Simd;

/// Proof that this CPU has NEON (AdvSIMD): made only by [`Neon::detect`].
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct Neon(());

impl Neon {
    /// The token, when this CPU has NEON.
    pub(super) fn detect() -> Option<Self> {
        std::arch::is_aarch64_feature_detected!("neon").then_some(Neon(()))
    }
}

// SAFETY (every `unsafe` block below): a `Neon` exists only when `detect`
// found NEON on this CPU, and each intrinsic needs no more; the loads and
// stores are bounds checked first; the gather reads through checked indexing.
impl Simd for Neon {
    type V = float64x2_t;
    type M = uint64x2_t;
    type I = [usize; 2];
    const N: usize = 2;

    #[inline(always)]
    fn splat(self, v: f64) -> float64x2_t {
        unsafe { vdupq_n_f64(v) }
    }
    #[inline(always)]
    fn load(self, s: &[f64], at: usize) -> float64x2_t {
        let s = &s[at..at + 2];
        unsafe { vld1q_f64(s.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, v: float64x2_t, out: &mut [f64; 8]) {
        unsafe { vst1q_f64(out.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn add(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vaddq_f64(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vsubq_f64(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vmulq_f64(a, b) }
    }
    #[inline(always)]
    fn div(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vdivq_f64(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: float64x2_t) -> float64x2_t {
        unsafe { vsqrtq_f64(a) }
    }
    #[inline(always)]
    fn abs(self, a: float64x2_t) -> float64x2_t {
        unsafe { vabsq_f64(a) }
    }
    #[inline(always)]
    fn max(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        // FMAXNM: the number where one operand is NaN, as `f64::max`.
        unsafe { vmaxnmq_f64(a, b) }
    }
    #[inline(always)]
    fn min(self, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vminnmq_f64(a, b) }
    }
    #[inline(always)]
    fn lt(self, a: float64x2_t, b: float64x2_t) -> uint64x2_t {
        unsafe { vcltq_f64(a, b) }
    }
    #[inline(always)]
    fn le(self, a: float64x2_t, b: float64x2_t) -> uint64x2_t {
        unsafe { vcleq_f64(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: float64x2_t, b: float64x2_t) -> uint64x2_t {
        unsafe { vcgeq_f64(a, b) }
    }
    #[inline(always)]
    fn and(self, a: uint64x2_t, b: uint64x2_t) -> uint64x2_t {
        unsafe { vandq_u64(a, b) }
    }
    #[inline(always)]
    fn and_not(self, a: uint64x2_t, b: uint64x2_t) -> uint64x2_t {
        unsafe { vbicq_u64(a, b) }
    }
    #[inline(always)]
    fn bits(self, m: uint64x2_t) -> u32 {
        unsafe { (vgetq_lane_u64::<0>(m) & 1) as u32 | ((vgetq_lane_u64::<1>(m) & 1) << 1) as u32 }
    }
    #[inline(always)]
    fn select(self, m: uint64x2_t, a: float64x2_t, b: float64x2_t) -> float64x2_t {
        unsafe { vbslq_f64(m, a, b) }
    }
    #[inline(always)]
    fn cell(self, x: float64x2_t, last: usize) -> ([usize; 2], float64x2_t) {
        // FCVTZU truncates and saturates (a too large x gives u64::MAX).
        unsafe {
            let u = vcvtq_u64_f64(x);
            let i = [
                (vgetq_lane_u64::<0>(u) as usize).min(last),
                (vgetq_lane_u64::<1>(u) as usize).min(last),
            ];
            let f = vsetq_lane_f64::<1>(i[1] as f64, vdupq_n_f64(i[0] as f64));
            (i, f)
        }
    }
    #[inline(always)]
    fn gather(self, s: &[f64], cell: [usize; 2]) -> float64x2_t {
        let pair = [s[cell[0]], s[cell[1]]];
        unsafe { vld1q_f64(pair.as_ptr()) }
    }
    #[inline(always)]
    fn reduce_min(self, v: float64x2_t) -> f64 {
        unsafe { vminnmvq_f64(v) }
    }
}
