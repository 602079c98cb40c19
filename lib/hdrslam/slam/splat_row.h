// Internal to slam/: the innermost loop of view prediction's splatting (prediction.cc), one row of one disc's
// bounding box z-buffered into the row's inverse depth, centre distance and winner. Two versions that give the
// same bits: a scalar one, and one of 4 pixels per step in SSE2 (part of the baseline x86-64 target, so no
// run-time dispatch). In scalar code GCC turns the row's selects into branches on which disc wins a pixel,
// data-dependent noise to the branch predictor; the SSE2 version has none. Each lane computes exactly the
// scalar expressions (same operations, same order, no contraction), so the results are identical.
#pragma once

#include <cstdint>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace hdrslam::internal {

// The quantities of one splat row: pixel u of the row takes the disc when, with s = ray_x[u] - xc,
//   q = (a s + linear) s + constant <= 0 and inv_z = row_inv_z + ds s > min_inv_z   (its ray meets the disc)
// and inv_z > current * nearer_factor, or inv_z >= current * same_factor with s^2 + t2 < current distance^2.
struct SplatRowTerms {
  float xc, a, linear, constant;
  float row_inv_z, ds, min_inv_z, t2;
  float nearer_factor, same_factor;
  std::int32_t entry;
};

// Pixels [u0, u1] of the row.
inline void SplatRowScalar(const SplatRowTerms& k, const float* ray_x, int u0, int u1, float* inv_z_row,
                           float* distance_row, std::int32_t* winner_row) {
  for (int u = u0; u <= u1; ++u) {
    const float s = ray_x[u] - k.xc;
    const float q = (k.a * s + k.linear) * s + k.constant;
    const float inv_z = k.row_inv_z + k.ds * s;
    const float distance2 = s * s + k.t2;
    const float current = inv_z_row[u], current_distance2 = distance_row[u];
    const bool inside = (q <= 0.0f) & (inv_z > k.min_inv_z);
    const bool nearer = (inv_z > current * k.nearer_factor) |
                        ((inv_z >= current * k.same_factor) & (distance2 < current_distance2));
    const bool take = inside & nearer;
    inv_z_row[u] = take ? inv_z : current;
    distance_row[u] = take ? distance2 : current_distance2;
    winner_row[u] = take ? k.entry : winner_row[u];
  }
}

// The same for a row of `width` pixels: 4 at a time while they lie in the row (lanes past u1 are masked and
// store back what they loaded, pixels of the same row: never another thread's), the rest by SplatRowScalar.
inline void SplatRow(const SplatRowTerms& k, const float* ray_x, int u0, int u1, int width, float* inv_z_row,
                     float* distance_row, std::int32_t* winner_row) {
  int u = u0;
#if defined(__SSE2__)
  const __m128 xc = _mm_set1_ps(k.xc), a = _mm_set1_ps(k.a), linear = _mm_set1_ps(k.linear);
  const __m128 constant = _mm_set1_ps(k.constant), row_inv_z = _mm_set1_ps(k.row_inv_z), ds = _mm_set1_ps(k.ds);
  const __m128 min_inv_z = _mm_set1_ps(k.min_inv_z), t2 = _mm_set1_ps(k.t2), zero = _mm_setzero_ps();
  const __m128 nearer_factor = _mm_set1_ps(k.nearer_factor), same_factor = _mm_set1_ps(k.same_factor);
  const __m128i entry = _mm_set1_epi32(k.entry), end = _mm_set1_epi32(u1 + 1);
  for (; u <= u1 && u + 4 <= width; u += 4) {
    const __m128 s = _mm_sub_ps(_mm_loadu_ps(ray_x + u), xc);
    const __m128 q = _mm_add_ps(_mm_mul_ps(_mm_add_ps(_mm_mul_ps(a, s), linear), s), constant);
    const __m128 inv_z = _mm_add_ps(row_inv_z, _mm_mul_ps(ds, s));
    const __m128 distance2 = _mm_add_ps(_mm_mul_ps(s, s), t2);
    const __m128 current = _mm_loadu_ps(inv_z_row + u), current_distance2 = _mm_loadu_ps(distance_row + u);
    const __m128i winner = _mm_loadu_si128(reinterpret_cast<const __m128i*>(winner_row + u));
    // Ordered comparisons, false on NaN like the scalar ones.
    const __m128 inside = _mm_and_ps(_mm_cmple_ps(q, zero), _mm_cmpgt_ps(inv_z, min_inv_z));
    const __m128 nearer =
        _mm_or_ps(_mm_cmpgt_ps(inv_z, _mm_mul_ps(current, nearer_factor)),
                  _mm_and_ps(_mm_cmpge_ps(inv_z, _mm_mul_ps(current, same_factor)),
                             _mm_cmplt_ps(distance2, current_distance2)));
    const __m128i in_box = _mm_cmplt_epi32(_mm_add_epi32(_mm_set1_epi32(u), _mm_setr_epi32(0, 1, 2, 3)), end);
    const __m128 take = _mm_and_ps(_mm_and_ps(inside, nearer), _mm_castsi128_ps(in_box));
    const __m128i take_i = _mm_castps_si128(take);
    _mm_storeu_ps(inv_z_row + u, _mm_or_ps(_mm_and_ps(take, inv_z), _mm_andnot_ps(take, current)));
    _mm_storeu_ps(distance_row + u, _mm_or_ps(_mm_and_ps(take, distance2), _mm_andnot_ps(take, current_distance2)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(winner_row + u),
                     _mm_or_si128(_mm_and_si128(take_i, entry), _mm_andnot_si128(take_i, winner)));
  }
#endif
  static_cast<void>(width);
  SplatRowScalar(k, ray_x, u, u1, inv_z_row, distance_row, winner_row);
}

}  // namespace hdrslam::internal
