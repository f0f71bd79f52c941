//! The [`Simd`] operations on x86-64 AVX2 (4 lanes of f64), behind the
//! [`Avx2`] token that only run-time detection of AVX2 and FMA makes.
#![allow(unsafe_code)]

use std::arch::x86_64::*;

use super::Simd;

/// Proof that this CPU has AVX2 and FMA: made only by [`Avx2::detect`].
#[derive(Debug, Clone, Copy)]
pub(in super::super) struct Avx2(());

impl Avx2 {
    /// The token, when this CPU has every feature the AVX2 kernel is compiled
    /// for.
    pub(super) fn detect() -> Option<Self> {
        (is_x86_feature_detected!("avx")
            && is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma"))
        .then_some(Avx2(()))
    }
}

// SAFETY (every `unsafe` block below): an `Avx2` exists only when `detect`
// found AVX and AVX2 on this CPU, and each intrinsic needs no more; the loads
// and stores are bounds checked first; the gather's indices are ≤ the slice's
// last index (the `cell` contract, checked in debug builds).
impl Simd for Avx2 {
    type V = __m256d;
    type M = __m256d;
    type I = __m128i;
    const N: usize = 4;

    #[inline(always)]
    fn splat(self, v: f64) -> __m256d {
        unsafe { _mm256_set1_pd(v) }
    }
    #[inline(always)]
    fn load(self, s: &[f64], at: usize) -> __m256d {
        let s = &s[at..at + 4];
        unsafe { _mm256_loadu_pd(s.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, v: __m256d, out: &mut [f64; 8]) {
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn add(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_add_pd(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_sub_pd(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_mul_pd(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_div_pd(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m256d) -> __m256d {
        unsafe { _mm256_sqrt_pd(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m256d) -> __m256d {
        unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), a) }
    }
    #[inline(always)]
    fn max(self, a: __m256d, b: __m256d) -> __m256d {
        // maxpd gives its second operand where the first is NaN.
        unsafe { _mm256_max_pd(a, b) }
    }
    #[inline(always)]
    fn min(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_min_pd(a, b) }
    }
    #[inline(always)]
    fn lt(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_cmp_pd::<_CMP_GE_OQ>(a, b) }
    }
    #[inline(always)]
    fn and(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_and_pd(a, b) }
    }
    #[inline(always)]
    fn and_not(self, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_andnot_pd(b, a) }
    }
    #[inline(always)]
    fn bits(self, m: __m256d) -> u32 {
        unsafe { _mm256_movemask_pd(m) as u32 }
    }
    #[inline(always)]
    fn select(self, m: __m256d, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_blendv_pd(b, a, m) }
    }
    #[inline(always)]
    fn cell(self, x: __m256d, last: usize) -> (__m128i, __m256d) {
        // Clamped in f64 before the 32-bit conversion: min(trunc(x), last) =
        // trunc(min(x, last)) for x ≥ 0. The grid has fewer than 2³¹ points
        // (`Stage::run` falls back to the portable loop otherwise).
        debug_assert!(last <= i32::MAX as usize);
        unsafe {
            let i = _mm256_cvttpd_epi32(_mm256_min_pd(x, _mm256_set1_pd(last as f64)));
            (i, _mm256_cvtepi32_pd(i))
        }
    }
    #[inline(always)]
    fn gather(self, s: &[f64], cell: __m128i) -> __m256d {
        #[cfg(debug_assertions)]
        {
            let mut idx = [0i32; 4];
            unsafe { _mm_storeu_si128(idx.as_mut_ptr().cast(), cell) };
            assert!(idx.iter().all(|&i| i >= 0 && (i as usize) < s.len()));
        }
        unsafe { _mm256_i32gather_pd::<8>(s.as_ptr(), cell) }
    }
    #[inline(always)]
    fn reduce_min(self, v: __m256d) -> f64 {
        unsafe {
            let m = _mm_min_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd::<1>(v));
            _mm_cvtsd_f64(_mm_min_sd(m, _mm_unpackhi_pd(m, m)))
        }
    }
}
