//! The [`Simd`] operations on x86-64 AVX-512 (8 lanes of f64, mask
//! registers), behind the [`Avx512`] token that only run-time detection makes.
#![allow(unsafe_code)]

use std::arch::x86_64::*;

use super::Simd;

/// Proof that this CPU has AVX-512 F/DQ/VL/BW (and the AVX2 generation the
/// kernel is compiled with): made only by [`Avx512::detect`].
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct Avx512(());

impl Avx512 {
    /// The token, when this CPU has every feature the AVX-512 kernel is
    /// compiled for.
    pub(super) fn detect() -> Option<Self> {
        (is_x86_feature_detected!("avx512f")
            && is_x86_feature_detected!("avx512dq")
            && is_x86_feature_detected!("avx512vl")
            && is_x86_feature_detected!("avx512bw")
            && is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma"))
        .then_some(Avx512(()))
    }
}

// SAFETY (every `unsafe` block below): an `Avx512` exists only when `detect`
// found AVX-512 F and DQ (the only extensions these intrinsics use) on this
// CPU; the loads and stores are bounds checked first; the gather's indices are
// ≤ the slice's last index (the `cell` contract, checked in debug builds).
impl Simd for Avx512 {
    type V = __m512d;
    type M = __mmask8;
    type I = __m512i;
    const N: usize = 8;

    #[inline(always)]
    fn splat(self, v: f64) -> __m512d {
        unsafe { _mm512_set1_pd(v) }
    }
    #[inline(always)]
    fn load(self, s: &[f64], at: usize) -> __m512d {
        let s = &s[at..at + 8];
        unsafe { _mm512_loadu_pd(s.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, v: __m512d, out: &mut [f64; 8]) {
        unsafe { _mm512_storeu_pd(out.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn add(self, a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_add_pd(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_sub_pd(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_mul_pd(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_div_pd(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m512d) -> __m512d {
        unsafe { _mm512_sqrt_pd(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m512d) -> __m512d {
        unsafe { _mm512_abs_pd(a) }
    }
    #[inline(always)]
    fn max(self, a: __m512d, b: __m512d) -> __m512d {
        // vmaxpd gives its second operand where the first is NaN.
        unsafe { _mm512_max_pd(a, b) }
    }
    #[inline(always)]
    fn min(self, a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_min_pd(a, b) }
    }
    #[inline(always)]
    fn lt(self, a: __m512d, b: __m512d) -> __mmask8 {
        unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m512d, b: __m512d) -> __mmask8 {
        unsafe { _mm512_cmp_pd_mask::<_CMP_LE_OQ>(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: __m512d, b: __m512d) -> __mmask8 {
        unsafe { _mm512_cmp_pd_mask::<_CMP_GE_OQ>(a, b) }
    }
    #[inline(always)]
    fn and(self, a: __mmask8, b: __mmask8) -> __mmask8 {
        a & b
    }
    #[inline(always)]
    fn and_not(self, a: __mmask8, b: __mmask8) -> __mmask8 {
        a & !b
    }
    #[inline(always)]
    fn bits(self, m: __mmask8) -> u32 {
        u32::from(m)
    }
    #[inline(always)]
    fn select(self, m: __mmask8, a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_mask_blend_pd(m, b, a) }
    }
    #[inline(always)]
    fn cell(self, x: __m512d, last: usize) -> (__m512i, __m512d) {
        // Truncation saturates (a too large x gives u64::MAX), then the clamp.
        unsafe {
            let i = _mm512_min_epu64(_mm512_cvttpd_epu64(x), _mm512_set1_epi64(last as i64));
            (i, _mm512_cvtepu64_pd(i))
        }
    }
    #[inline(always)]
    fn gather(self, s: &[f64], cell: __m512i) -> __m512d {
        #[cfg(debug_assertions)]
        {
            let mut idx = [0u64; 8];
            unsafe { _mm512_storeu_si512(idx.as_mut_ptr().cast(), cell) };
            assert!(idx.iter().all(|&i| (i as usize) < s.len()));
        }
        unsafe { _mm512_i64gather_pd::<8>(cell, s.as_ptr()) }
    }
    #[inline(always)]
    fn reduce_min(self, v: __m512d) -> f64 {
        unsafe { _mm512_reduce_min_pd(v) }
    }
}
