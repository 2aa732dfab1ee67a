#include "blendedpc/nn/attention.hpp"

#include <algorithm>
#include <cmath>

#include "blendedpc/nn/ops.hpp"

#include <omp.h>

namespace bpc::nn {

namespace {
constexpr int kQueryBlock = 128;  // scores block [128, T] stays cache-resident
}

void AttentionScratch::reserve(int block, int t) {
  const int threads = std::max(1, omp_get_max_threads());
  const size_t per = size_t(block) * size_t(t);
  if (slots >= threads && slot_size >= per) return;
  slots = std::max(slots, threads);
  slot_size = std::max(slot_size, per);
  scores.resize(size_t(slots) * slot_size);
}

void attention(const AttentionSpec& spec, const float* qkv, int t, float* out,
               AttentionScratch& scratch, int q0, int tq, const float* key_log_weight, int ldo) {
  const int w = spec.width, heads = spec.heads, dh = spec.head_dim();
  const int ld = 3 * w;
  if (tq < 0) tq = t - q0;
  if (!ldo) ldo = w;
  const float scale = 1.f / std::sqrt(float(dh));
  const int block = std::min(kQueryBlock, std::max(tq, 1));
  scratch.reserve(block, t);
  const int nblocks = (tq + block - 1) / block;
  const int tasks = heads * nblocks;
  auto task = [&](int ti, float* s) {
    const int h = ti / nblocks, b0 = (ti % nblocks) * block;
    int qo, ko, vo;
    if (spec.layout == QkvLayout::PerHeadFused) {
      qo = 3 * dh * h;  // per-head [q|k|v], point_e/models/transformer.py QKVMultiheadAttention
      ko = qo + dh;
      vo = qo + 2 * dh;
    } else {
      qo = h * dh;  // [all q | all k | all v], torch nn.MultiheadAttention in_proj
      ko = w + h * dh;
      vo = 2 * w + h * dh;
    }
    const int nb = std::min(block, tq - b0);
    const int qrow = q0 + b0;
    // Causal: queries qrow..qrow+nb-1 see keys < qrow+nb at most.
    const int nk = spec.causal ? std::min(t, qrow + nb) : t;
    gemm(false, true, nb, nk, dh, scale, qkv + size_t(qrow) * ld + qo, ld, qkv + ko, ld, 0.f, s, nk);
    for (int r = 0; r < nb; ++r) {
      float* sr = s + size_t(r) * nk;
      if (key_log_weight)
        for (int j = 0; j < nk; ++j) sr[j] += key_log_weight[j];
      if (spec.causal)
        for (int j = qrow + r + 1; j < nk; ++j) sr[j] = -INFINITY;
    }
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

}  // namespace bpc::nn
