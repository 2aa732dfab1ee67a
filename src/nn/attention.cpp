#include "blendedpc/nn/attention.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "blendedpc/nn/ops.hpp"
#include "gemm_avx512.hpp"
#include "gemm_bf16.hpp"

#include <omp.h>

namespace bpc::nn {

namespace {
constexpr int kQueryBlock = 128;  // BLAS path: scores block [128, T]

int task_offsets(const AttentionSpec& spec, int h, int& ko, int& vo) {
  const int w = spec.width, dh = spec.head_dim();
  if (spec.layout == QkvLayout::PerHeadFused) {
    const int qo = 3 * dh * h;  // per-head [q|k|v], point_e/models/transformer.py QKVMultiheadAttention
    ko = qo + dh;
    vo = qo + 2 * dh;
    return qo;
  }
  if (spec.layout == QkvLayout::CrossKvPerHead) {
    ko = 2 * dh * h;  // per-head [k|v], point_e/models/perceiver.py QKVMultiheadCrossAttention
    vo = ko + dh;
    return h * dh;
  }
  ko = w + h * dh;  // [all q | all k | all v], torch nn.MultiheadAttention in_proj
  vo = 2 * w + h * dh;
  return h * dh;
}

// Where the queries and the keys/values live: one fused buffer for
// self-attention, two for cross-attention.
struct Operands {
  const float* q;
  int ldq;
  const float* kv;
  int ldkv;
};

// Scores [nb, nk] (row stride ld) of queries qrow.. : + per-key log weights, causal mask.
void bias_and_mask(float* s, int nb, int nk, int ld, int qrow, const float* key_log_weight, bool causal) {
  for (int r = 0; r < nb; ++r) {
    float* sr = s + size_t(r) * ld;
    if (key_log_weight)
      for (int j = 0; j < nk; ++j) sr[j] += key_log_weight[j];
    if (causal)
      for (int j = qrow + r + 1; j < nk; ++j) sr[j] = -INFINITY;
  }
}

// Keys and values of every head packed once, shared by all query blocks; per
// block: scores = q.k^T * scale (+ log weights, causal mask), exp without the
// division, times the packed values, then each output row / its sum.
// kern: the packed fp32 kernels of the path in effect (avx512 or avx2); bf16
// (avx512 only) through gemm_bf16.
void attention_packed(const detail::Fp32Kernels& kern, const AttentionSpec& spec, const Operands& op, int t,
                      float* out, AttentionScratch& scratch, int q0, int tq, const float* key_log_weight, int ldo) {
  using namespace detail;
  const int heads = spec.heads, dh = spec.head_dim(), ld = op.ldkv, ldq = op.ldq;
  const float* qkv = op.kv;
  const float scale = 1.f / std::sqrt(float(dh));
  const int block = std::min(kern.query_block, std::max(tq, 1));
  // Scores row stride: rows a multiple of 4 KiB apart share L1 sets, and the value
  // product reads six score rows at once. Padded by 16 floats for such key counts; with
  // 4096 keys (the SDF decoder) the grid took 7-18 % less time on a Zen 3 (avx2).
  const int ls = t % 1024 == 0 ? t + 16 : t;
  scratch.reserve(block, ls);
  const bool bf16 = precision() == Precision::BF16;
  // per head: packed K then packed V, in floats (bf16: two elements a float)
  const size_t kfl = bf16 ? (bf16_packed_elems(t, dh) + 1) / 2 : kern.packed_b_floats(t, dh);
  const size_t vfl = bf16 ? (bf16_packed_elems(dh, t) + 1) / 2 : kern.packed_b_floats(dh, t);
  const size_t per_head = kfl + vfl;
  if (scratch.packed.size() < per_head * heads) scratch.packed.resize(per_head * heads);
  if (scratch.sums.size() < size_t(scratch.slots) * block) scratch.sums.resize(size_t(scratch.slots) * block);
  float* packed = scratch.packed.data();
  const bool serial = omp_in_parallel();
  auto pack_head = [&](int h) {
    int ko, vo;
    task_offsets(spec, h, ko, vo);
    float* kp = packed + per_head * h;
    if (bf16) {
      bf16_pack_b(true, t, dh, qkv + ko, ld, reinterpret_cast<uint16_t*>(kp));
      bf16_pack_b(false, dh, t, qkv + vo, ld, reinterpret_cast<uint16_t*>(kp + kfl));
      return;
    }
    kern.pack_b(true, t, dh, qkv + ko, ld, kp);         // op(B) = K^T [dh, t]
    kern.pack_b(false, dh, t, qkv + vo, ld, kp + kfl);  // op(B) = V [t, dh]
  };
  const int nblocks = (tq + block - 1) / block;
  const int tasks = heads * nblocks;
  auto task = [&](int ti, int slot) {
    const int h = ti / nblocks, b0 = (ti % nblocks) * block;
    int ko, vo;
    const int qo = task_offsets(spec, h, ko, vo);
    const int nb = std::min(block, tq - b0);
    const int qrow = q0 + b0;
    const int nk = spec.causal ? std::min(t, qrow + nb) : t;
    float* s = scratch.scores.data() + size_t(slot) * scratch.slot_size;
    float* sums = scratch.sums.data() + size_t(slot) * block;
    const PackedB kb{packed + per_head * h, t, dh}, vb{packed + per_head * h + kfl, dh, t};
    const uint16_t* kh = reinterpret_cast<const uint16_t*>(packed + per_head * h);
    const uint16_t* vh = reinterpret_cast<const uint16_t*>(packed + per_head * h + kfl);
    if (bf16)
      bf16_gemm_prepacked(nb, nk, dh, t, dh, scale, op.q + size_t(qrow) * ldq + qo, ldq, kh, 0.f, s, ls);
    else
      kern.gemm_prepacked(nb, nk, dh, scale, op.q + size_t(qrow) * ldq + qo, ldq, kb, 0.f, s, ls);
    // the log weights are added inside the exp pass (one pass fewer over the scores) unless masked
    if (spec.causal) bias_and_mask(s, nb, nk, ls, qrow, key_log_weight, true);
    kern.exp_rows_unnormalised(s, nb, nk, ls, sums, spec.causal ? nullptr : key_log_weight);
    float* o = out + size_t(b0) * ldo + h * dh;
    if (bf16)
      bf16_gemm_prepacked(nb, dh, nk, dh, t, 1.f, s, ls, vh, 0.f, o, ldo);
    else
      kern.gemm_prepacked(nb, dh, nk, 1.f, s, ls, vb, 0.f, o, ldo);
    for (int r = 0; r < nb; ++r) {
      const float inv = 1.f / sums[r];
      float* orow = o + size_t(r) * ldo;
      for (int c = 0; c < dh; ++c) orow[c] *= inv;
    }
  };
  if (serial) {
    for (int h = 0; h < heads; ++h) pack_head(h);
    for (int ti = 0; ti < tasks; ++ti) task(ti, 0);
    return;
  }
#pragma omp parallel
  {
#pragma omp for schedule(dynamic, 1)
    for (int h = 0; h < heads; ++h) pack_head(h);
#pragma omp for schedule(dynamic, 1)
    for (int ti = 0; ti < tasks; ++ti) task(ti, omp_get_thread_num());
  }
}
}  // namespace

void AttentionScratch::reserve(int block, int t) {
  const int threads = std::max(1, omp_get_max_threads());
  const size_t per = size_t(block) * size_t(t);
  if (slots >= threads && slot_size >= per) return;
  slots = std::max(slots, threads);
  slot_size = std::max(slot_size, per);
  scores.resize(size_t(slots) * slot_size);
}

namespace {
void attention_impl(const AttentionSpec& spec, const Operands& op, int t, float* out, AttentionScratch& scratch,
                    int q0, int tq, const float* key_log_weight, int ldo) {
  const int w = spec.width, heads = spec.heads, dh = spec.head_dim();
  const int ld = op.ldkv, ldq = op.ldq;
  const float* qkv = op.kv;
  if (tq < 0) tq = t - q0;
  if (!ldo) ldo = w;
  if (const auto* kern = detail::attention_kernels()) {
    attention_packed(*kern, spec, op, t, out, scratch, q0, tq, key_log_weight, ldo);
    return;
  }
  const float scale = 1.f / std::sqrt(float(dh));
  const int block = std::min(kQueryBlock, std::max(tq, 1));
  scratch.reserve(block, t);
  const int nblocks = (tq + block - 1) / block;
  const int tasks = heads * nblocks;
  auto task = [&](int ti, float* s) {
    const int h = ti / nblocks, b0 = (ti % nblocks) * block;
    int ko, vo;
    const int qo = task_offsets(spec, h, ko, vo);
    const int nb = std::min(block, tq - b0);
    const int qrow = q0 + b0;
    // Causal: queries qrow..qrow+nb-1 see keys < qrow+nb at most.
    const int nk = spec.causal ? std::min(t, qrow + nb) : t;
    gemm(false, true, nb, nk, dh, scale, op.q + size_t(qrow) * ldq + qo, ldq, qkv + ko, ld, 0.f, s, nk);
    bias_and_mask(s, nb, nk, nk, qrow, key_log_weight, spec.causal);
    softmax_rows(s, nb, nk);
    gemm(false, false, nb, dh, nk, 1.f, s, nk, qkv + vo, ld, 0.f, out + size_t(b0) * ldo + h * dh, ldo);
  };
  if (tasks == 1 || omp_in_parallel()) {
    for (int ti = 0; ti < tasks; ++ti) task(ti, scratch.scores.data());
    return;
  }
#pragma omp parallel for schedule(dynamic, 1)
  for (int ti = 0; ti < tasks; ++ti) task(ti, scratch.scores.data() + size_t(omp_get_thread_num()) * scratch.slot_size);
}
}  // namespace

void attention(const AttentionSpec& spec, const float* qkv, int t, float* out,
               AttentionScratch& scratch, int q0, int tq, const float* key_log_weight, int ldo) {
  if (spec.layout == QkvLayout::CrossKvPerHead)
    throw std::invalid_argument("attention: the cross layout needs cross_attention()");
  attention_impl(spec, {qkv, 3 * spec.width, qkv, 3 * spec.width}, t, out, scratch, q0, tq, key_log_weight, ldo);
}

void cross_attention(const AttentionSpec& spec, const float* q, int tq, int ldq, const float* kv, int t,
                     int ldkv, float* out, AttentionScratch& scratch, int ldo) {
  if (spec.layout != QkvLayout::CrossKvPerHead || spec.causal)
    throw std::invalid_argument("cross_attention: expects the non-causal CrossKvPerHead layout");
  attention_impl(spec, {q, ldq, kv, ldkv}, t, out, scratch, 0, tq, nullptr, ldo);
}

}  // namespace bpc::nn
