// The echo state network's window features as an XLA FFI handler (agent/esn_kernel.py builds it).
//
// For every seed b and window w: h_0 = 0, h_l = tanh(W_r h_{l-1} + W_i u_l), and the
// feature s = mean_l h_l^2 (paper, Methods). W_r is 10 % dense: its nonzeros are stored
// in slices of 16 rows by groups of 32 columns (AVX-512) or 8 (other builds). Slot k of
// block (slice, group) holds, for each of the slice's 16 rows, one nonzero of that row in
// the group (value and column within the group; rows with fewer nonzeros pad with 0). One
// slot is then one table lookup of h (the group's entries, in registers) and one fused
// multiply-add for 16 rows at once: a quarter of the bytes a dense row-major W_r streams.
// Many windows of a seed (pre-learning's) go 16 (AVX-512) or 8 (AVX2) at a time, one window
// per lane: each weight then meets as many windows' h in one multiply-add, with every row's
// sums in the order of the one-window path, so that both give the same features bit for bit.
//
// Buffers (row-major, batch first):
//   windows          f32 (B, W, N_l, N_s)  standardised samples
//   input_weights_t  f32 (B, N_s, N_p)     W_i transposed, rows padded to N_p = 16 ceil(N / 16)
//   values           f32 (B, T, 16)        slot values
//   lanes            u8  (B, T, L)         slot columns within their group: L = 16, a byte per
//                                          row (groups of 32); L = 8, 3 bits per row (groups of 8):
//                                          rows 0-7 then 8-15 in two little-endian 32-bit words,
//                                          row r at bits 3 (r % 8) to 3 (r % 8) + 2, and the slot's
//                                          group in the words' top bytes (low byte first)
//   offsets          s32 (B, S G + 1)      first slot of block (slice s, group g) at s G + g
//   features         f32 (B, W, N)         the result
// with S = N_p / 16 slices, G = ceil(N / group) groups, T slots per seed (padded to the largest).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#if defined(__AVX512F__) && !defined(COGMECH_PORTABLE)
#define COGMECH_AVX512 1
#include <immintrin.h>
// glibc's libmvec: tanhf on 16 lanes, within 4 ulp like the scalar libm tanhf
extern "C" __m512 _ZGVeN16v_tanhf(__m512);
#elif defined(__AVX2__) && defined(__FMA__) && !defined(COGMECH_PORTABLE)
// The portable loops' sums in 8-lane registers: the same fused multiply-adds in the same
// order, so the same features bit for bit as the portable build; its scalar tanhf 8 lanes at
// a time where tanhf_avx2.h reproduces this libm's (checked at load), else lane by lane.
// tanhf_avx2.h is the controller FMU's (fmu_build/runtime/), so that both compute one tanh
#define COGMECH_AVX2 1
#include <immintrin.h>

#include "tanhf_avx2.h"
#endif

#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

namespace {

constexpr int64_t kSlice = 16;  // rows per slice (one 512-bit register of float32)
#if defined(COGMECH_AVX512)
constexpr int64_t kGroup = 32;  // columns per group: two registers, one two-register permute per slot
#else
// one 8-lane register, one permute per 8 rows of a slot (the portable loops read the same
// layout); a row's terms stay in column order, so the group's width changes no sum
constexpr int64_t kGroup = 8;
#endif

struct Shapes {
  int64_t batch, windows, samples, sensors, neurons, padded, slots, groups;
};

#if defined(COGMECH_AVX512)
constexpr int64_t kLaneBytes = 16;  // a byte per row
#else
// 3 bits per row: the AVX2 slot reads each half's 8 columns with one broadcast load and one
// variable shift (vpermps reads an index's low 3 bits), not two byte-to-int widenings
constexpr int64_t kLaneBytes = 8;

// slot k's 3-bit columns of rows 8 half .. 8 half + 7
inline uint32_t LaneWord(const uint8_t* lanes, int64_t k, int64_t half) {
  const uint8_t* at = lanes + kLaneBytes * k + 4 * half;
  return at[0] | (uint32_t{at[1]} << 8) | (uint32_t{at[2]} << 16) | (uint32_t{at[3]} << 24);
}

// row r's column (0..7) within slot k's group
inline int64_t Lane(const uint8_t* lanes, int64_t k, int64_t r) { return (LaneWord(lanes, k, r / 8) >> (3 * (r % 8))) & 7; }

// the first column of slot k's group (the lane words' top bytes), clamped to the last group
// so that no lanes array reads outside h
inline int64_t SlotColumn(const Shapes& n, const uint8_t* lanes, int64_t k) {
  const uint8_t* words = lanes + kLaneBytes * k;
  return kGroup * std::min<int64_t>(words[3] | (int64_t{words[7]} << 8), n.groups - 1);
}
#endif

// column groups of W_r h worth summing at sample l: none at the first, where h_0 = 0 and
// every product is zero (skipping them changes no feature's bits)
inline int64_t RecurrentGroups(const Shapes& n, int64_t l) { return l == 0 ? 0 : n.groups; }

#if defined(COGMECH_AVX512)
inline __m512 Slot(const float* values, const uint8_t* lanes, int64_t k, __m512 low, __m512 high, __m512 sum) {
  __m512i index = _mm512_cvtepu8_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(lanes + kSlice * k)));
  return _mm512_fmadd_ps(_mm512_loadu_ps(values + kSlice * k), _mm512_permutex2var_ps(low, index, high), sum);
}

// h_next for the 16 rows of slice s; four accumulators keep four fused multiply-adds in flight
void SliceStep(const Shapes& n, int64_t s, const float* values, const uint8_t* lanes, const int32_t* offsets,
               const float* input_t, const float* sample, const float* h, float* h_next, int64_t groups) {
  __m512 a0 = _mm512_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;
  for (int64_t g = 0; g < groups; ++g) {
    const __m512 low = _mm512_loadu_ps(h + kGroup * g), high = _mm512_loadu_ps(h + kGroup * g + kSlice);
    int64_t k = offsets[s * n.groups + g];
    const int64_t end = offsets[s * n.groups + g + 1];
    for (; k + 3 < end; k += 4) {
      a0 = Slot(values, lanes, k, low, high, a0);
      a1 = Slot(values, lanes, k + 1, low, high, a1);
      a2 = Slot(values, lanes, k + 2, low, high, a2);
      a3 = Slot(values, lanes, k + 3, low, high, a3);
    }
    for (; k < end; ++k) {
      a0 = Slot(values, lanes, k, low, high, a0);
      const __m512 first = a0;  // rotate, so that the next remainder slot starts another chain
      a0 = a1, a1 = a2, a2 = a3, a3 = first;
    }
  }
  __m512 drive = _mm512_add_ps(_mm512_add_ps(a0, a1), _mm512_add_ps(a2, a3));
  for (int64_t q = 0; q < n.sensors; ++q) {
    drive = _mm512_fmadd_ps(_mm512_loadu_ps(input_t + q * n.padded + kSlice * s), _mm512_set1_ps(sample[q]), drive);
  }
  _mm512_storeu_ps(h_next + kSlice * s, _ZGVeN16v_tanhf(drive));
}
#elif defined(COGMECH_AVX2)
// whether tanhf_avx2.h's tanhf equals this libm's (fdlibm's, as glibc 2.36's), on its edge
// cases and every 65521st float of [-25, 25]: decided once, when the library is loaded (~1 ms)
const bool kVectorTanhIsLibm = cm_tanhf8_is_libm(65521) != 0;

// tanh of 8 drives as the portable build's std::tanh computes them
inline __m256 Tanh(__m256 drive) {
  if (kVectorTanhIsLibm) return cm_tanhf8(drive);
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, drive);
  for (float& lane : lanes) lane = std::tanh(lane);
  return _mm256_load_ps(lanes);
}

// the portable loops' `+= a * b`, which g++ contracts into a fused multiply-add (-ffp-contract=fast)
inline __m256 MulAdd(__m256 a, __m256 b, __m256 sum) { return _mm256_fmadd_ps(a, b, sum); }

// slot k's term for the 16 rows of its slice, in two halves of 8
// (h[8 g + lane] for 8 rows: one permute of the group's register)
inline void Slot(const Shapes& n, const float* values, const uint8_t* lanes, int64_t k, const float* h, __m256& upper,
                 __m256& lower) {
  const __m256i shifts = _mm256_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21);  // row r's 3 bits to the bottom
  const uint8_t* words = lanes + kLaneBytes * k;
  const __m256 group = _mm256_loadu_ps(h + SlotColumn(n, lanes, k));
  // each word broadcast straight from memory (a load, no shuffle), then row r's bits shifted down
  const __m256i low = _mm256_srlv_epi32(_mm256_broadcastd_epi32(_mm_loadu_si32(words)), shifts);
  const __m256i high = _mm256_srlv_epi32(_mm256_broadcastd_epi32(_mm_loadu_si32(words + 4)), shifts);
  const __m256 first = _mm256_permutevar8x32_ps(group, low);
  const __m256 second = _mm256_permutevar8x32_ps(group, high);
  upper = MulAdd(_mm256_loadu_ps(values + kSlice * k), first, upper);
  lower = MulAdd(_mm256_loadu_ps(values + kSlice * k + 8), second, lower);
}

// h_next for the 16 rows of slice s, each row's terms in slot order as in the portable loops.
// The slice's slots run as one flat loop, each slot's group named in its lane words: a loop
// per block (0-5 slots, at random) would cost a mispredicted branch per block
// (not inlined: inside its caller the loop ran out of registers and reloaded its pointers)
__attribute__((noinline)) void SliceStep(const Shapes& n, int64_t s, const float* values, const uint8_t* lanes,
                                         const int32_t* offsets, const float* input_t, const float* sample,
                                         const float* h, float* h_next, int64_t groups) {
  __m256 upper = _mm256_setzero_ps(), lower = upper;
  const int64_t end = offsets[s * n.groups + groups];
  for (int64_t k = offsets[s * n.groups]; k < end; ++k) {
    Slot(n, values, lanes, k, h, upper, lower);
  }
  for (int64_t q = 0; q < n.sensors; ++q) {
    const __m256 value = _mm256_set1_ps(sample[q]);
    upper = MulAdd(_mm256_loadu_ps(input_t + q * n.padded + kSlice * s), value, upper);
    lower = MulAdd(_mm256_loadu_ps(input_t + q * n.padded + kSlice * s + 8), value, lower);
  }
  _mm256_storeu_ps(h_next + kSlice * s, Tanh(upper));
  _mm256_storeu_ps(h_next + kSlice * s + 8, Tanh(lower));
}
#else
void SliceStep(const Shapes& n, int64_t s, const float* values, const uint8_t* lanes, const int32_t* offsets,
               const float* input_t, const float* sample, const float* h, float* h_next, int64_t groups) {
  float drive[kSlice] = {0.0f};
  const int64_t end = offsets[s * n.groups + groups];
  for (int64_t k = offsets[s * n.groups]; k < end; ++k) {
    const int64_t column = SlotColumn(n, lanes, k);
    for (int64_t r = 0; r < kSlice; ++r) drive[r] += values[kSlice * k + r] * h[column + Lane(lanes, k, r)];
  }
  for (int64_t r = 0; r < kSlice; ++r) {
    for (int64_t q = 0; q < n.sensors; ++q) drive[r] += input_t[q * n.padded + kSlice * s + r] * sample[q];
    h_next[kSlice * s + r] = std::tanh(drive[r]);
  }
}
#endif

#if defined(COGMECH_AVX512)
constexpr int64_t kLanes = 16, kRowsPerStep = 4;  // windows per block (one per lane), rows per RowsStep

// One row's four accumulators, 16 windows each (a struct, not an array, so that they stay in registers)
struct Chains {
  __m512 c0, c1, c2, c3;
};

inline __m512 Term(const float* values, const uint8_t* lanes, const float* group_h, int64_t at, __m512 sum) {
  return _mm512_fmadd_ps(_mm512_set1_ps(values[at]), _mm512_loadu_ps(group_h + kSlice * lanes[at]), sum);
}

// slots k..k+3 of one row (at = its index within slot k), one per accumulator as in SliceStep
inline void FourSlots(Chains& a, const float* values, const uint8_t* lanes, const float* group_h, int64_t at) {
  a.c0 = Term(values, lanes, group_h, at, a.c0);
  a.c1 = Term(values, lanes, group_h, at + kSlice, a.c1);
  a.c2 = Term(values, lanes, group_h, at + 2 * kSlice, a.c2);
  a.c3 = Term(values, lanes, group_h, at + 3 * kSlice, a.c3);
}

// a remainder slot, then SliceStep's rotation of the accumulators
inline void OneSlot(Chains& a, const float* values, const uint8_t* lanes, const float* group_h, int64_t at) {
  const __m512 first = Term(values, lanes, group_h, at, a.c0);
  a.c0 = a.c1, a.c1 = a.c2, a.c2 = a.c3, a.c3 = first;
}

inline __m512 Drive(const Shapes& n, const Chains& a, int64_t i, const float* input_t, const float* samples) {
  __m512 drive = _mm512_add_ps(_mm512_add_ps(a.c0, a.c1), _mm512_add_ps(a.c2, a.c3));
  for (int64_t q = 0; q < n.sensors; ++q) {
    drive = _mm512_fmadd_ps(_mm512_set1_ps(input_t[q * n.padded + i]), _mm512_loadu_ps(samples + kSlice * q), drive);
  }
  return drive;
}

// Rows r0..r0+3 of slice s for 16 windows at once (one window per lane), each row with its
// own four accumulators fed the same slots, in the same order and with the same rotation
// as SliceStep's lanes: the same sums, rounding for rounding, as one window at a time.
// Four rows keep 16 chains of fused multiply-adds in flight.
void RowsStep(const Shapes& n, int64_t s, int64_t r0, const float* values, const uint8_t* lanes,
              const int32_t* offsets, const float* input_t, const float* samples, const float* h, float* h_next,
              int64_t groups) {
  const __m512 zero = _mm512_setzero_ps();
  Chains a{zero, zero, zero, zero}, b = a, c = a, d = a;
  for (int64_t g = 0; g < groups; ++g) {
    const float* group_h = h + kSlice * kGroup * g;  // the group's 32 entries, 16 windows each
    int64_t k = offsets[s * n.groups + g];
    const int64_t end = offsets[s * n.groups + g + 1];
    for (; k + 3 < end; k += 4) {
      const int64_t at = kSlice * k + r0;
      FourSlots(a, values, lanes, group_h, at);
      FourSlots(b, values, lanes, group_h, at + 1);
      FourSlots(c, values, lanes, group_h, at + 2);
      FourSlots(d, values, lanes, group_h, at + 3);
    }
    for (; k < end; ++k) {
      const int64_t at = kSlice * k + r0;
      OneSlot(a, values, lanes, group_h, at);
      OneSlot(b, values, lanes, group_h, at + 1);
      OneSlot(c, values, lanes, group_h, at + 2);
      OneSlot(d, values, lanes, group_h, at + 3);
    }
  }
  // every drive before the first tanh: the vector tanh is a call, and accumulators live
  // across it would be kept on the stack for the whole loop
  const int64_t i = kSlice * s + r0;
  const __m512 drive[4] = {Drive(n, a, i, input_t, samples), Drive(n, b, i + 1, input_t, samples),
                           Drive(n, c, i + 2, input_t, samples), Drive(n, d, i + 3, input_t, samples)};
  for (int64_t r = 0; r < 4; ++r) _mm512_storeu_ps(h_next + kSlice * (i + r), _ZGVeN16v_tanhf(drive[r]));
}
#elif defined(COGMECH_AVX2)
constexpr int64_t kLanes = 8, kRowsPerStep = 8;  // windows per block (one per lane), rows per RowsStep

// W_r for pre-learning's blocks, by rows: each row's nonzeros in slot order (the order in which
// SliceStep sums them), the blocks' padding dropped, 8 rows side by side padded to the longest
// of the 8 (about 80 % of the terms are nonzeros, against about 30 % of a slice's slots). A
// padding term adds 0 to its row's sum: the features are SliceStep's bit for bit
struct RowLists {
  std::vector<int64_t> start;    // row group q's terms k = start[q] .. start[q + 1] - 1
  std::vector<float> values;     // row 8 q + r's term k at 8 k + r
  std::vector<int32_t> columns;  // its column of h, times kLanes (h is (neuron, window))
};

RowLists ListRows(const Shapes& n, const float* values, const uint8_t* lanes, const int32_t* offsets) {
  RowLists rows;
  rows.start.push_back(0);
  std::vector<float> row_values[kRowsPerStep];
  std::vector<int32_t> row_columns[kRowsPerStep];
  for (int64_t q = 0; q < n.padded / kRowsPerStep; ++q) {
    const int64_t s = q / 2, half = q % 2;  // two row groups per slice
    size_t longest = 0;
    for (int64_t r = 0; r < kRowsPerStep; ++r) {
      row_values[r].clear(), row_columns[r].clear();
      for (int64_t k = offsets[s * n.groups]; k < offsets[(s + 1) * n.groups]; ++k) {
        const float value = values[kSlice * k + kRowsPerStep * half + r];
        if (value == 0.0f) continue;
        row_values[r].push_back(value);
        const int64_t column = SlotColumn(n, lanes, k);
        row_columns[r].push_back(static_cast<int32_t>(kLanes * (column + Lane(lanes, k, kRowsPerStep * half + r))));
      }
      longest = std::max(longest, row_values[r].size());
    }
    for (size_t k = 0; k < longest; ++k) {
      for (int64_t r = 0; r < kRowsPerStep; ++r) {
        rows.values.push_back(k < row_values[r].size() ? row_values[r][k] : 0.0f);
        rows.columns.push_back(k < row_columns[r].size() ? row_columns[r][k] : 0);
      }
    }
    rows.start.push_back(rows.start.back() + static_cast<int64_t>(longest));
  }
  return rows;
}

// Rows 8 q .. 8 q + 7 for 8 windows at once (one window per lane), each row's terms in slot
// order as in SliceStep: the same sums, rounding for rounding, as one window at a time;
// eight rows keep eight chains of fused multiply-adds in flight
__attribute__((noinline)) void RowsStep(const Shapes& n, int64_t q, const RowLists& rows, const float* input_t,
                                        const float* samples, const float* h, float* h_next, bool recurrent) {
  __m256 a[kRowsPerStep];
  for (auto& chain : a) chain = _mm256_setzero_ps();
  const float* values = rows.values.data();
  const int32_t* columns = rows.columns.data();
  const int64_t end = recurrent ? rows.start[q + 1] : rows.start[q];
  for (int64_t k = rows.start[q]; k < end; ++k) {
#pragma GCC unroll 8
    for (int64_t r = 0; r < kRowsPerStep; ++r) {
      const int64_t at = kRowsPerStep * k + r;
      a[r] = _mm256_fmadd_ps(_mm256_set1_ps(values[at]), _mm256_loadu_ps(h + columns[at]), a[r]);
    }
  }
  const int64_t i = kRowsPerStep * q;
  for (int64_t r = 0; r < kRowsPerStep; ++r) {
    for (int64_t p = 0; p < n.sensors; ++p) {
      a[r] = _mm256_fmadd_ps(_mm256_set1_ps(input_t[p * n.padded + i + r]), _mm256_loadu_ps(samples + kLanes * p), a[r]);
    }
    _mm256_storeu_ps(h_next + kLanes * (i + r), Tanh(a[r]));
  }
}
#endif

#if defined(COGMECH_AVX512) || defined(COGMECH_AVX2)
// Features of windows w0..w0+kLanes-1 (the pre-learning's many windows): h is (neuron, window),
// so each weight meets kLanes windows' states in one fused multiply-add; step(l, samples, h,
// h_next) is one sample's h_next for every row
template <typename Step>
void BlockFeatures(const Shapes& n, int64_t w0, const float* windows, const Step& step, float* features) {
  const int64_t rows = std::max(kGroup * n.groups, n.padded);
  std::vector<float> h(rows * kLanes, 0.0f), h_next(rows * kLanes, 0.0f), total(n.padded * kLanes, 0.0f);
  std::vector<float> samples(n.sensors * kLanes);
  for (int64_t l = 0; l < n.samples; ++l) {
    for (int64_t j = 0; j < kLanes; ++j) {
      for (int64_t q = 0; q < n.sensors; ++q) {
        samples[kLanes * q + j] = windows[((w0 + j) * n.samples + l) * n.sensors + q];
      }
    }
    step(l, samples.data(), h.data(), h_next.data());
    for (int64_t i = 0; i < n.padded; ++i) {
      for (int64_t j = 0; j < kLanes; ++j) {
        const float next = h_next[kLanes * i + j];
        h[kLanes * i + j] = next;
        total[kLanes * i + j] += next * next;
      }
    }
  }
  for (int64_t j = 0; j < kLanes; ++j) {
    for (int64_t i = 0; i < n.neurons; ++i) {
      features[(w0 + j) * n.neurons + i] = total[kLanes * i + j] / static_cast<float>(n.samples);
    }
  }
}
#endif

// one seed's features (W, N) from its windows (W, N_l, N_s)
void SeedFeatures(const Shapes& n, const float* windows, const float* input_t, const float* values,
                  const uint8_t* lanes, const int32_t* offsets, float* features) {
  const int64_t slices = n.padded / kSlice;
  int64_t w = 0;
#if defined(COGMECH_AVX512)
  const auto step = [&](int64_t l, const float* samples, const float* h, float* h_next) {
    for (int64_t s = 0; s < slices; ++s) {
      for (int64_t r0 = 0; r0 < kSlice; r0 += kRowsPerStep) {
        RowsStep(n, s, r0, values, lanes, offsets, input_t, samples, h, h_next, RecurrentGroups(n, l));
      }
    }
  };
  for (; w + kLanes <= n.windows; w += kLanes) BlockFeatures(n, w, windows, step, features);
#elif defined(COGMECH_AVX2)
  if (n.windows >= kLanes) {
    const RowLists rows = ListRows(n, values, lanes, offsets);
    const auto step = [&](int64_t l, const float* samples, const float* h, float* h_next) {
      for (int64_t q = 0; q < n.padded / kRowsPerStep; ++q) RowsStep(n, q, rows, input_t, samples, h, h_next, l > 0);
    };
    for (; w + kLanes <= n.windows; w += kLanes) BlockFeatures(n, w, windows, step, features);
  }
#endif
  // h is padded to whole groups; the padding rows have no weights, so they stay tanh(0) = 0
  const int64_t rows = std::max(kGroup * n.groups, n.padded);  // h read by whole groups, written by slices
  std::vector<float> h(rows), h_next(rows, 0.0f), total(n.padded);
  for (; w < n.windows; ++w) {
    std::fill(h.begin(), h.end(), 0.0f);
    std::fill(total.begin(), total.end(), 0.0f);
    for (int64_t l = 0; l < n.samples; ++l) {
      const float* sample = windows + (w * n.samples + l) * n.sensors;
      for (int64_t s = 0; s < slices; ++s) {
        SliceStep(n, s, values, lanes, offsets, input_t, sample, h.data(), h_next.data(), RecurrentGroups(n, l));
      }
      for (int64_t i = 0; i < n.padded; ++i) {
        h[i] = h_next[i];
        total[i] += h_next[i] * h_next[i];
      }
    }
    for (int64_t i = 0; i < n.neurons; ++i) features[w * n.neurons + i] = total[i] / static_cast<float>(n.samples);
  }
}

std::string Dims(ffi::Span<const int64_t> dims) {
  std::string out = "(";
  for (size_t i = 0; i < dims.size(); ++i) out += (i ? ", " : "") + std::to_string(dims[i]);
  return out + ")";
}

ffi::Error EsnFeaturesImpl(ffi::Buffer<ffi::F32> windows, ffi::Buffer<ffi::F32> input_weights_t,
                           ffi::Buffer<ffi::F32> values, ffi::Buffer<ffi::U8> lanes, ffi::Buffer<ffi::S32> offsets,
                           ffi::ResultBuffer<ffi::F32> features) {
  const auto u = windows.dimensions(), wi = input_weights_t.dimensions(), v = values.dimensions();
  const auto c = lanes.dimensions(), o = offsets.dimensions(), f = features->dimensions();
  if (u.size() != 4 || wi.size() != 3 || v.size() != 3 || c.size() != 3 || o.size() != 2 || f.size() != 3) {
    return ffi::Error::InvalidArgument("cogmech_esn_features: expected windows (B, W, N_l, N_s), input weights "
                                       "(B, N_s, N_p), values (B, T, 16), lanes (B, T, " + std::to_string(kLaneBytes) +
                                       "), offsets (B, S G + 1), "
                                       "features (B, W, N)");
  }
  Shapes n{u[0], u[1], u[2], u[3], f[2], wi[2], v[1], (f[2] + kGroup - 1) / kGroup};
  const int64_t slices = n.padded / kSlice;
  const bool consistent = wi[0] == n.batch && wi[1] == n.sensors && n.padded % kSlice == 0 &&
                          n.padded >= n.neurons && n.padded < n.neurons + kSlice && v[0] == n.batch &&
                          v[2] == kSlice && c[0] == n.batch && c[1] == n.slots && c[2] == kLaneBytes &&
                          o[0] == n.batch && o[1] == slices * n.groups + 1 && f[0] == n.batch && f[1] == n.windows;
  if (!consistent) {
    return ffi::Error::InvalidArgument("cogmech_esn_features: inconsistent shapes: windows " + Dims(u) +
                                       ", input weights " + Dims(wi) + ", values " + Dims(v) + ", lanes " + Dims(c) +
                                       ", offsets " + Dims(o) + ", features " + Dims(f));
  }
  for (int64_t b = 0; b < n.batch; ++b) {
    const int32_t* seed_offsets = offsets.typed_data() + b * o[1];
    for (int64_t i = 0; i + 1 < o[1]; ++i) {
      if (seed_offsets[i] < 0 || seed_offsets[i] > seed_offsets[i + 1] || seed_offsets[i + 1] > n.slots) {
        return ffi::Error::InvalidArgument("cogmech_esn_features: offsets of seed " + std::to_string(b) +
                                           " are not slot ranges within the " + std::to_string(n.slots) + " slots");
      }
    }
    SeedFeatures(n, windows.typed_data() + b * n.windows * n.samples * n.sensors,
                 input_weights_t.typed_data() + b * n.sensors * n.padded, values.typed_data() + b * n.slots * kSlice,
                 lanes.typed_data() + b * n.slots * kLaneBytes, seed_offsets,
                 features->typed_data() + b * n.windows * n.neurons);
  }
  return ffi::Error::Success();
}

}  // namespace

// which tanh the kernel runs: "libmvec" (AVX-512), "avx2" (tanhf_avx2.h, equal to this libm's
// tanhf) or "libm" (the scalar tanhf, lane by lane)
extern "C" const char* CogmechEsnTanh() {
#if defined(COGMECH_AVX512)
  return "libmvec";
#elif defined(COGMECH_AVX2)
  return kVectorTanhIsLibm ? "avx2" : "libm";
#else
  return "libm";
#endif
}

XLA_FFI_DEFINE_HANDLER_SYMBOL(CogmechEsnFeatures, EsnFeaturesImpl,
                              ffi::Ffi::Bind()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::U8>>()
                                  .Arg<ffi::Buffer<ffi::S32>>()
                                  .Ret<ffi::Buffer<ffi::F32>>());

// the kernel's columns per group, which agent/esn_kernel.py's pack must use
extern "C" int64_t CogmechEsnGroupColumns() { return kGroup; }
