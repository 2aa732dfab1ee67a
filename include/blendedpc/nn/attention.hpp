#pragma once
// Multi-head self-attention over a fused qkv buffer [T, 3W] (row-major).
//
// The two upstream layouts differ only in where head h finds its q, k, v:
//  * PerHeadFused (Point-E QKVMultiheadAttention, point_e/models/transformer.py):
//    the 3W vector is [heads, 3*dh]; head h reads q, k, v at 3*dh*h + {0, dh, 2dh}.
//  * Split (CLIP / nn.MultiheadAttention in_proj): [all q | all k | all v];
//    head h reads q at h*dh, k at W + h*dh, v at 2W + h*dh.
//  * CrossKvPerHead (Point-E QKVMultiheadCrossAttention, point_e/models/perceiver.py):
//    queries and keys/values come from two buffers (see cross_attention): q [Tq, W]
//    with head h at dh*h; kv [T, 2W] is [heads, 2*dh], head h reads k at 2*dh*h
//    and v at 2*dh*h + dh.
// Scores are q.k / sqrt(dh) (Point-E scales q and k by dh^-1/4 each: the same
// product up to rounding), softmax over keys in float32, optional causal mask.
//
// Work is split into (head, query block) tasks, a fixed decomposition run on
// the OpenMP threads, so the result does not depend on the thread count.
//
// Optional per-key log-weights let one key stand for several identical keys:
// a key with multiplicity m contributes m * exp(s) to the softmax, i.e. its
// score gets + log(m). (The upsampler's 256 identical grid tokens.)
#include <cstddef>
#include <vector>

namespace bpc::nn {

enum class QkvLayout { PerHeadFused, Split, CrossKvPerHead };

struct AttentionSpec {
  int width = 0;
  int heads = 0;
  QkvLayout layout = QkvLayout::PerHeadFused;
  bool causal = false;
  int head_dim() const { return width / heads; }
};

// Scratch for the blocked kernel: one [block, T] scores buffer per thread;
// grows on first use, then reused.
struct AttentionScratch {
  std::vector<float> scores;  // [threads, block, T]
  std::vector<float> packed;  // AVX-512 path: every head's keys and values, packed
  std::vector<float> sums;    // AVX-512 path: [threads, block] softmax denominators
  int slots = 0;
  std::size_t slot_size = 0;
  void reserve(int block, int t);
};

// out[Tq, W] (head-major concat, row stride ldo, default W) for the queries
// q_rows [q0, q0 + Tq) against all T keys.
// key_log_weight: optional [T] additive score bias (log multiplicity); null = none.
void attention(const AttentionSpec& spec, const float* qkv, int t, float* out,
               AttentionScratch& scratch, int q0 = 0, int tq = -1, const float* key_log_weight = nullptr,
               int ldo = 0);

// Cross-attention (spec.layout CrossKvPerHead, never causal): tq queries q
// (row stride ldq) against t keys/values kv (row stride ldkv); the same kernel
// as self-attention with the queries read from their own buffer.
void cross_attention(const AttentionSpec& spec, const float* q, int tq, int ldq, const float* kv, int t,
                     int ldkv, float* out, AttentionScratch& scratch, int ldo = 0);

}  // namespace bpc::nn
