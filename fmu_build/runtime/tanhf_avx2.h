/* tanhf on 8 float32 lanes (AVX2), for the controller FMU's encoder and the agent's reservoir
 * kernel (agent/esn_kernel.cc includes it), in C99 (it compiles as C++17 too). glibc 2.36's scalar tanhf bit for bit: fdlibm's algorithm (tanh(x)
 * from expm1f(+-2|x|)), every branch computed for all lanes, each lane keeping its own
 * branch's value, every operation the scalar code's float operation in its order, no
 * product fused with the sum that follows it. cm_tanhf8_is_libm checks that against the
 * libm the FMU runs with (a newer glibc's correctly rounded tanhf differs on some inputs):
 * where it differs, the encoder calls the scalar tanhf.
 *
 * Included by reservoir_encoder.c on x86-64 only; every function is compiled for AVX2 by
 * its target attribute (the FMU is built without -march). */
#ifndef COGMECH_TANHF_AVX2_H
#define COGMECH_TANHF_AVX2_H

#include <immintrin.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#define CM_AVX2 __attribute__((target("avx2"))) static inline

CM_AVX2 __m256 tf_float(float value) { return _mm256_set1_ps(value); }
CM_AVX2 __m256i tf_int(int32_t value) { return _mm256_set1_epi32(value); }
CM_AVX2 __m256 tf_bits(int32_t bits) { return _mm256_castsi256_ps(_mm256_set1_epi32(bits)); }

/* a * b rounded to float, hidden from the compiler so that it cannot fuse it with the next add */
CM_AVX2 __m256 tf_mul(__m256 a, __m256 b) {
    __m256 product = _mm256_mul_ps(a, b);
    __asm__("" : "+x"(product));
    return product;
}

/* the lanes of mask (all ones or all zeros each) from when_set, the others from otherwise */
CM_AVX2 __m256 tf_select(__m256i mask, __m256 when_set, __m256 otherwise) {
    return _mm256_blendv_ps(otherwise, when_set, _mm256_castsi256_ps(mask));
}

/* lanes whose (non-negative) bit pattern is at least / below threshold's, as the scalar code compares words */
CM_AVX2 __m256i tf_at_least(__m256i bits, int32_t threshold) { return _mm256_cmpgt_epi32(bits, tf_int(threshold - 1)); }
CM_AVX2 __m256i tf_below(__m256i bits, int32_t threshold) { return _mm256_cmpgt_epi32(tf_int(threshold), bits); }

/* bit patterns of the scalar code's thresholds */
enum {
    TF_HALF_LN2 = 0x3eb17218, TF_THREE_HALVES_LN2 = 0x3f851592, TF_TWO_TO_MINUS_25 = 0x33000000,
    TF_TWO_TO_MINUS_55 = 0x24000000, TF_ONE = 0x3f800000, TF_TWENTY_TWO = 0x41b00000, TF_INFINITY = 0x7f800000
};

/* y with k added to its exponent (the scalar code's SET_FLOAT_WORD(y, i + (k << 23))) */
CM_AVX2 __m256 tf_scale(__m256 y, __m256i k) {
    return _mm256_castsi256_ps(_mm256_add_epi32(_mm256_castps_si256(y), _mm256_slli_epi32(k, 23)));
}

/* k of expm1f's reduction y = k ln2 + x + c: 0 below 0.5 ln2, -1 for negative y below 1.5 ln2, else rounded y / ln2 */
CM_AVX2 __m256i tf_reduction(__m256 y, __m256i magnitude, __m256i negative) {
    const __m256 half = _mm256_blendv_ps(tf_float(0.5f), tf_float(-0.5f), _mm256_castsi256_ps(negative));
    __m256i k = _mm256_cvttps_epi32(_mm256_add_ps(tf_mul(tf_float(1.4426950216e+00f), y), half));
    k = _mm256_blendv_epi8(k, tf_int(-1), _mm256_and_si256(tf_below(magnitude, TF_THREE_HALVES_LN2), negative));
    return _mm256_andnot_si256(tf_below(magnitude, TF_HALF_LN2 + 1), k);
}

/* expm1f(y) for the arguments tanhf gives it: y in [2, 44) (k = 3..63) or y in (-2, 0) (k = -3..0) */
CM_AVX2 __m256 tf_expm1f(__m256 y) {
    const __m256i magnitude = _mm256_and_si256(_mm256_castps_si256(y), tf_int(0x7fffffff));
    const __m256i negative = _mm256_srai_epi32(_mm256_castps_si256(y), 31);
    const __m256i k = tf_reduction(y, magnitude, negative);
    const __m256 t = _mm256_cvtepi32_ps(k), one = tf_float(1.0f);
    const __m256 hi = _mm256_sub_ps(y, tf_mul(t, tf_float(6.9313812256e-01f))); /* t * ln2_hi is exact */
    const __m256 lo = tf_mul(t, tf_float(9.0580006145e-06f));
    const __m256 x = _mm256_sub_ps(hi, lo), c = _mm256_sub_ps(_mm256_sub_ps(hi, x), lo);
    /* expm1 on the primary range |x| <= 0.5 ln2 (fdlibm's rational approximation, its constants) */
    const __m256 hfx = tf_mul(tf_float(0.5f), x), hxs = tf_mul(x, hfx);
    __m256 q = tf_mul(hxs, tf_float(-2.0109921195e-07f)), r1, u, e, at_zero, at_minus_one, e_minus_x;
    __m256 far, one_less, near, tiny_power, middle, result;
    q = tf_mul(hxs, _mm256_add_ps(tf_float(4.0082177293e-06f), q));
    q = tf_mul(hxs, _mm256_add_ps(tf_float(-7.9365076090e-05f), q));
    q = tf_mul(hxs, _mm256_add_ps(tf_float(1.5873016091e-03f), q));
    r1 = _mm256_add_ps(one, tf_mul(hxs, _mm256_add_ps(tf_float(-3.3333335072e-02f), q)));
    u = _mm256_sub_ps(tf_float(3.0f), tf_mul(r1, hfx));
    e = tf_mul(hxs, _mm256_div_ps(_mm256_sub_ps(r1, u), _mm256_sub_ps(tf_float(6.0f), tf_mul(x, u))));
    at_zero = _mm256_sub_ps(x, _mm256_sub_ps(tf_mul(x, e), hxs)); /* k = 0 */
    e = _mm256_sub_ps(_mm256_sub_ps(tf_mul(x, _mm256_sub_ps(e, c)), c), hxs);
    at_minus_one = _mm256_sub_ps(tf_mul(tf_float(0.5f), _mm256_sub_ps(x, e)), tf_float(0.5f));
    e_minus_x = _mm256_sub_ps(e, x);
    far = _mm256_sub_ps(tf_scale(_mm256_sub_ps(one, e_minus_x), k), one); /* k <= -2 or k > 56 */
    /* 2 <= k < 23: (1 - 2^-k) - (e - x), scaled (2^-k in units of 1's last place) */
    one_less = _mm256_castsi256_ps(_mm256_sub_epi32(tf_int(0x3f800000), _mm256_srlv_epi32(tf_int(0x1000000), k)));
    near = tf_scale(_mm256_sub_ps(one_less, e_minus_x), k);
    /* 23 <= k <= 56: (x - (e + 2^-k)) + 1, scaled */
    tiny_power = _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_sub_epi32(tf_int(0x7f), k), 23));
    middle = tf_scale(_mm256_add_ps(_mm256_sub_ps(x, _mm256_add_ps(e, tiny_power)), one), k);
    result = tf_select(_mm256_or_si256(_mm256_cmpgt_epi32(k, tf_int(56)), _mm256_cmpgt_epi32(tf_int(-1), k)), far,
                       tf_select(_mm256_cmpgt_epi32(tf_int(23), k), near, middle));
    result = tf_select(_mm256_cmpeq_epi32(k, tf_int(-1)), at_minus_one, result);
    result = tf_select(_mm256_cmpeq_epi32(k, tf_int(0)), at_zero, result);
    return tf_select(tf_below(magnitude, TF_TWO_TO_MINUS_25), y, result); /* |y| < 2^-25: y itself */
}

/* tanhf(x) on 8 lanes: glibc 2.36's scalar tanhf lane by lane */
CM_AVX2 __m256 cm_tanhf8(__m256 x) {
    const __m256i bits = _mm256_castps_si256(x), magnitude = _mm256_and_si256(bits, tf_int(0x7fffffff));
    const __m256 sign = _mm256_castsi256_ps(_mm256_andnot_si256(tf_int(0x7fffffff), bits));
    const __m256 ax = _mm256_castsi256_ps(magnitude), one = tf_float(1.0f), two = tf_float(2.0f);
    /* |x| >= 1: 1 - 2 / (expm1f(2|x|) + 2); below: -t / (t + 2) with t = expm1f(-2|x|) */
    const __m256i large = tf_at_least(magnitude, TF_ONE);
    const __m256 doubled = tf_mul(two, ax);
    const __m256 t = tf_expm1f(tf_select(large, doubled, _mm256_xor_ps(doubled, tf_bits(INT32_MIN))));
    /* one division for both branches: each lane divides its own branch's numerator */
    const __m256 quotient = _mm256_div_ps(tf_select(large, two, _mm256_xor_ps(t, tf_bits(INT32_MIN))), _mm256_add_ps(t, two));
    __m256 z = tf_select(large, _mm256_sub_ps(one, quotient), quotient);
    __m256 result;
    z = tf_select(tf_at_least(magnitude, TF_TWENTY_TWO), one, z); /* |x| >= 22 and +-inf: +-1 */
    result = _mm256_or_ps(z, sign);
    result = tf_select(tf_below(magnitude, TF_TWO_TO_MINUS_55), tf_mul(x, _mm256_add_ps(one, x)), result); /* and +-0 */
    return tf_select(tf_at_least(magnitude, TF_INFINITY + 1), _mm256_add_ps(x, x), result); /* NaN: x quieted */
}

/* whether the 8 floats at `inputs` give the libm's tanhf in every bit */
CM_AVX2 int tf_agrees(const float *inputs) {
    float vector[8];
    int j;
    _mm256_storeu_ps(vector, cm_tanhf8(_mm256_loadu_ps(inputs)));
    for (j = 0; j < 8; j++) {
        const float scalar = tanhf(inputs[j]);
        if (memcmp(&scalar, vector + j, sizeof scalar) != 0) return 0;
    }
    return 1;
}

/* 1 if cm_tanhf8 is this libm's tanhf on the agent's check set: both signs of the 64 floats
 * either side of every branch boundary of tanhf and of expm1f on its arguments and of the
 * special values, and every `stride`-th float of [-25, 25] (about 1 ms at 65521) */
CM_AVX2 int cm_tanhf8_is_libm(uint32_t stride) {
    static const uint32_t fixed[] = {0x00000000, 0x00400000, 0x00800000, 0x24000000, 0x32800000, 0x3e317218,
                                     0x3f051592, 0x3f800000, 0x41b00000, 0x7f7fffff, 0x7f800000, 0x7fc00000};
    float batch[8];
    int n = 0, k, d;
    uint32_t b, bits;
    for (k = -3 - (int)(sizeof fixed / sizeof *fixed); k <= 63; k++) {
        uint32_t boundary = k < -3 ? fixed[k + 3 + sizeof fixed / sizeof *fixed] : 0;
        if (k >= -3) { /* 2|x| = (k + 1/2) ln 2: expm1f's k changes */
            const float x = fabsf(((float)k + 0.5f) * 0.693147182f / 2.0f);
            memcpy(&boundary, &x, sizeof boundary);
        }
        for (d = -64; d <= 64; d++) {
            const int64_t near = (int64_t)boundary + d;
            if (near < 0 || near > 0x7fffffff) continue;
            for (b = 0; b < 2; b++) {
                bits = (uint32_t)near | (b ? 0x80000000u : 0u);
                memcpy(batch + n++, &bits, sizeof bits);
                if (n == 8 && !tf_agrees(batch)) return 0;
                n %= 8;
            }
        }
    }
    for (bits = 0; bits <= 0x41c80000u; bits += stride) { /* 0x41c80000 = 25 */
        for (b = 0; b < 2; b++) {
            const uint32_t signed_bits = bits | (b ? 0x80000000u : 0u);
            memcpy(batch + n++, &signed_bits, sizeof signed_bits);
            if (n == 8 && !tf_agrees(batch)) return 0;
            n %= 8;
        }
    }
    for (; n > 0 && n < 8; n++) batch[n] = 0.0f;
    return tf_agrees(batch);
}

#undef CM_AVX2
#endif
