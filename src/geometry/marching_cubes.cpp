#include "blendedpc/geometry/marching_cubes.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "blendedpc/core/error.hpp"
#include "lewiner_tables.hpp"

// Cell numbering (Lewiner et al.), in a cell frame (u, v, w) where u runs
// along volume axis 2, v along axis 1 and w along axis 0, as skimage
// iterates (axis 0 outermost, axis 2 innermost):
//   corner k at (u, v, w): 0 (0,0,0) 1 (1,0,0) 2 (1,1,0) 3 (0,1,0)
//                          4 (0,0,1) 5 (1,0,1) 6 (1,1,1) 7 (0,1,1)
//   edge e joins corners kEdge[e]; edge 12 is the cell's interior vertex.
// Corner values have the level subtracted; a corner is "inside" (bit set in
// the case index) when its value is > 0.

namespace bpc::geometry {

namespace {

namespace lw = lewiner;

constexpr int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                               {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
constexpr int kEdge[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                              {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
// skimage's epsilon (np.spacing(1.0)) in the weights and the ambiguity tests.
constexpr double kEps = 2.220446049250313e-16;

// Faces for the face test, as corner quadruples (A, B, C, D) in the paper's order.
constexpr int kFace[6][4] = {{0, 4, 5, 1}, {1, 5, 6, 2}, {2, 6, 7, 3},
                             {3, 7, 4, 0}, {0, 3, 2, 1}, {4, 7, 6, 5}};
// The interior test's reference edge e = (a, b) and the three edges parallel
// to it, as (start, end) corners, in the paper's order B, C, D.
constexpr int kParallel[12][3][2] = {
    {{3, 2}, {7, 6}, {4, 5}}, {{0, 3}, {4, 7}, {5, 6}}, {{1, 0}, {5, 4}, {6, 7}}, {{2, 1}, {6, 5}, {7, 4}},
    {{7, 6}, {3, 2}, {0, 1}}, {{4, 7}, {0, 3}, {1, 2}}, {{5, 4}, {1, 0}, {2, 3}}, {{6, 5}, {2, 1}, {3, 0}},
    {{3, 7}, {2, 6}, {1, 5}}, {{0, 4}, {3, 7}, {2, 6}}, {{1, 5}, {0, 4}, {3, 7}}, {{2, 6}, {1, 5}, {0, 4}}};

// skimage (_marching_cubes_lewiner_cy.pyx) indexes its per-corner gradients
// with corners numbered u + 2v + 4w, which swaps corners 2<->3 and 6<->7
// against the numbering above; the normals reproduce that.
constexpr int kGradientCorner[8] = {0, 1, 3, 2, 4, 5, 7, 6};

inline int row(const int8_t* table, int stride, int i, int j) { return table[i * stride + j]; }

class Extractor {
 public:
  Extractor(const float* vol, int n0, int n1, int n2, double level)
      : vol_(vol), n0_(n0), n1_(n1), n2_(n2), level_(level) {
    const size_t plane = size_t(n1) * n2;
    for (auto* l : {&low_u_, &low_v_, &high_u_, &high_v_, &vertical_}) l->assign(plane, -1);
  }

  void run() {
    for (int w = 0; w + 1 < n0_; ++w) {
      if (w > 0) {  // the old top layer becomes the bottom one
        std::swap(low_u_, high_u_);
        std::swap(low_v_, high_v_);
        std::fill(high_u_.begin(), high_u_.end(), -1);
        std::fill(high_v_.begin(), high_v_.end(), -1);
        std::fill(vertical_.begin(), vertical_.end(), -1);
      }
      for (int v = 0; v + 1 < n1_; ++v)
        for (int u = 0; u + 1 < n2_; ++u) cell(w, v, u);
    }
  }

  std::vector<float> verts;   // cell frame (u, v, w)
  std::vector<float> normals; // accumulated, cell frame
  std::vector<int32_t> faces; // table order

 private:
  float at(int w, int v, int u) const { return vol_[(size_t(w) * n1_ + v) * n2_ + u]; }

  void cell(int w, int v, int u) {
    w_ = w;
    v_ = v;
    u_ = u;
    int index = 0;
    for (int k = 0; k < 8; ++k) {
      c_[k] = double(at(w + kCorner[k][2], v + kCorner[k][1], u + kCorner[k][0])) - level_;
      if (c_[k] > 0.0) index |= 1 << k;
    }
    const int cs = row(lw::cases, 2, index, 0);
    if (cs <= 0) return;
    center_ = -1;
    gradients_ready_ = false;
    dispatch(cs, row(lw::cases, 2, index, 1));
  }

  // The paper's face test: true if the face's saddle joins the inside corners.
  bool test_face(int face) const {
    const int* q = kFace[std::abs(face) - 1];
    const double a = c_[q[0]], b = c_[q[1]], c = c_[q[2]], d = c_[q[3]];
    const double det = a * c - b * d;
    if (det > -kEps && det < kEps) return face >= 0;
    return face * a * det >= 0;
  }

  // The paper's interior test (skimage's variant: epsilons in the divisions).
  bool test_interior(int cs, int config, int sub, int s) const {
    double at = 0, bt = 0, ct = 0, dt = 0;
    if (cs == 4 || cs == 10) {
      const double a = (c_[4] - c_[0]) * (c_[6] - c_[2]) - (c_[7] - c_[3]) * (c_[5] - c_[1]);
      const double b = c_[2] * (c_[4] - c_[0]) + c_[0] * (c_[6] - c_[2]) - c_[1] * (c_[7] - c_[3]) -
                       c_[3] * (c_[5] - c_[1]);
      const double t = -b / (2 * a + kEps);
      if (t < 0 || t > 1) return s > 0;
      at = c_[0] + (c_[4] - c_[0]) * t;
      bt = c_[3] + (c_[7] - c_[3]) * t;
      ct = c_[2] + (c_[6] - c_[2]) * t;
      dt = c_[1] + (c_[5] - c_[1]) * t;
    } else {
      int edge = 0;
      if (cs == 6) edge = row(lw::test6, 3, config, 2);
      else if (cs == 7) edge = row(lw::test7, 5, config, 4);
      else if (cs == 12) edge = row(lw::test12, 4, config, 3);
      else edge = lw::tiling13_5_1[(config * 4 + sub) * 18];  // case 13: first edge of the tiling
      const int a = kEdge[edge][0], b = kEdge[edge][1];
      const double t = c_[a] / (c_[a] - c_[b] + kEps);
      auto along = [&](int i) {
        const int p = kParallel[edge][i][0], q = kParallel[edge][i][1];
        return c_[p] + (c_[q] - c_[p]) * t;
      };
      at = 0;
      bt = along(0);
      ct = along(1);
      dt = along(2);
    }
    int test = 0;
    if (at >= 0) test += 1;
    if (bt >= 0) test += 2;
    if (ct >= 0) test += 4;
    if (dt >= 0) test += 8;
    switch (test) {
      case 0: case 1: case 2: case 3: case 4: case 6: case 8: case 9: case 12:
        return s > 0;
      // skimage returns 0 (false) when these two fall through, whatever s is
      // (_marching_cubes_lewiner_cy.pyx test_internal reaches its end without a return).
      case 5:
        return at * ct - bt * dt < kEps && s > 0;
      case 10:
        return at * ct - bt * dt >= kEps && s > 0;
      default:
        return s < 0;
    }
  }

  void dispatch(int cs, int config) {
    switch (cs) {
      case 1: emit(lw::tiling1, 3, config, 1); break;
      case 2: emit(lw::tiling2, 6, config, 2); break;
      case 3:
        if (test_face(lw::test3[config])) emit(lw::tiling3_2, 12, config, 4);
        else emit(lw::tiling3_1, 6, config, 2);
        break;
      case 4:
        if (test_interior(cs, config, 0, lw::test4[config])) emit(lw::tiling4_1, 6, config, 2);
        else emit(lw::tiling4_2, 18, config, 6);
        break;
      case 5: emit(lw::tiling5, 9, config, 3); break;
      case 6:
        if (test_face(row(lw::test6, 3, config, 0))) emit(lw::tiling6_2, 15, config, 5);
        else if (test_interior(cs, config, 0, row(lw::test6, 3, config, 1))) emit(lw::tiling6_1_1, 9, config, 3);
        else emit(lw::tiling6_1_2, 27, config, 9);
        break;
      case 7: {
        int sub = 0;
        for (int i = 0; i < 3; ++i)
          if (test_face(row(lw::test7, 5, config, i))) sub += 1 << i;
        switch (sub) {
          case 0: emit(lw::tiling7_1, 9, config, 3); break;
          case 1: emit(lw::tiling7_2 + 15 * (3 * config + 0), 0, 0, 5); break;
          case 2: emit(lw::tiling7_2 + 15 * (3 * config + 1), 0, 0, 5); break;
          case 4: emit(lw::tiling7_2 + 15 * (3 * config + 2), 0, 0, 5); break;
          case 3: emit(lw::tiling7_3 + 27 * (3 * config + 0), 0, 0, 9); break;
          case 5: emit(lw::tiling7_3 + 27 * (3 * config + 1), 0, 0, 9); break;
          case 6: emit(lw::tiling7_3 + 27 * (3 * config + 2), 0, 0, 9); break;
          default:
            if (test_interior(cs, config, sub, row(lw::test7, 5, config, 3))) emit(lw::tiling7_4_2, 27, config, 9);
            else emit(lw::tiling7_4_1, 15, config, 5);
        }
        break;
      }
      case 8: emit(lw::tiling8, 6, config, 2); break;
      case 9: emit(lw::tiling9, 12, config, 4); break;
      case 10: two_faces(cs, config, lw::test10, 3, lw::tiling10_1_1_alt, lw::tiling10_2, lw::tiling10_2_alt,
                         lw::tiling10_1_1, lw::tiling10_1_2);
        break;
      case 11: emit(lw::tiling11, 12, config, 4); break;
      case 12: two_faces(cs, config, lw::test12, 4, lw::tiling12_1_1_alt, lw::tiling12_2, lw::tiling12_2_alt,
                         lw::tiling12_1_1, lw::tiling12_1_2);
        break;
      case 13: case13(config); break;
      case 14: emit(lw::tiling14, 12, config, 4); break;
      default: break;
    }
  }

  // Cases 10 and 12: two face tests, then the interior test.
  void two_faces(int cs, int config, const int8_t* test, int test_stride, const int8_t* both,
                 const int8_t* first_only, const int8_t* second_only, const int8_t* none_joined,
                 const int8_t* none_split) {
    const bool f0 = test_face(row(test, test_stride, config, 0));
    const bool f1 = test_face(row(test, test_stride, config, 1));
    if (f0 && f1) emit(both, 12, config, 4);
    else if (f0) emit(first_only, 24, config, 8);
    else if (f1) emit(second_only, 24, config, 8);
    else if (test_interior(cs, config, 0, row(test, test_stride, config, 2))) emit(none_joined, 12, config, 4);
    else emit(none_split, 24, config, 8);
  }

  void case13(int config) {
    int bits = 0;
    for (int i = 0; i < 6; ++i)
      if (test_face(row(lw::test13, 7, config, i))) bits += 1 << i;
    const int sub = lw::subconfig13[bits];
    if (sub == 0) emit(lw::tiling13_1, 12, config, 4);
    else if (sub <= 6) emit(lw::tiling13_2 + 18 * (6 * config + sub - 1), 0, 0, 6);
    else if (sub <= 18) emit(lw::tiling13_3 + 30 * (12 * config + sub - 7), 0, 0, 10);
    else if (sub <= 22) emit(lw::tiling13_4 + 36 * (4 * config + sub - 19), 0, 0, 12);
    else if (sub <= 26) {
      const int k = sub - 23;
      if (test_interior(13, config, k, row(lw::test13, 7, config, 6)))
        emit(lw::tiling13_5_1 + 18 * (4 * config + k), 0, 0, 6);
      else
        emit(lw::tiling13_5_2 + 30 * (4 * config + k), 0, 0, 10);
    } else if (sub <= 38) emit(lw::tiling13_3_alt + 30 * (12 * config + sub - 27), 0, 0, 10);
    else if (sub <= 44) emit(lw::tiling13_2_alt + 18 * (6 * config + sub - 39), 0, 0, 6);
    else if (sub == 45) emit(lw::tiling13_1_alt, 12, config, 4);
  }

  void prepare_gradients() {
    if (gradients_ready_) return;
    const double* c = c_;
    const double g[8][3] = {
        {c[0] - c[1], c[0] - c[3], c[0] - c[4]}, {c[0] - c[1], c[1] - c[2], c[1] - c[5]},
        {c[3] - c[2], c[1] - c[2], c[2] - c[6]}, {c[3] - c[2], c[0] - c[3], c[3] - c[7]},
        {c[4] - c[5], c[4] - c[7], c[0] - c[4]}, {c[4] - c[5], c[5] - c[6], c[1] - c[5]},
        {c[7] - c[6], c[5] - c[6], c[2] - c[6]}, {c[7] - c[6], c[4] - c[7], c[3] - c[7]}};
    std::memcpy(grad_, g, sizeof g);
    gradients_ready_ = true;
  }

  // The triangles rows[0 .. 3 nt) of table row `config` (stride; 0 = rows given directly).
  void emit(const int8_t* table, int stride, int config, int nt) {
    prepare_gradients();
    const int8_t* r = table + size_t(config) * stride;
    for (int i = 0; i < 3 * nt; ++i) faces.push_back(vertex(r[i]));
  }

  void add_normal(int32_t vi, double gx, double gy, double gz) {
    normals[size_t(vi) * 3 + 0] += float(gx);
    normals[size_t(vi) * 3 + 1] += float(gy);
    normals[size_t(vi) * 3 + 2] += float(gz);
  }

  int32_t new_vertex(double u, double v, double w) {
    verts.push_back(float(u));
    verts.push_back(float(v));
    verts.push_back(float(w));
    normals.insert(normals.end(), 3, 0.f);
    return int32_t(verts.size() / 3 - 1);
  }

  // The vertex of edge e of the current cell (created on first use), with
  // its normal contribution for this reference.
  int32_t vertex(int e) {
    if (e == 12) return interior_vertex();
    const int a = kEdge[e][0], b = kEdge[e][1];
    int32_t& slot = edge_slot(e);
    const double wa = 1.0 / (kEps + std::fabs(c_[a])), wb = 1.0 / (kEps + std::fabs(c_[b]));
    if (slot < 0) {
      double p[3];
      for (int ax = 0; ax < 3; ++ax) {
        const double f = double(kCorner[a][ax]) * wa + double(kCorner[b][ax]) * wb;
        p[ax] = f / (wa + wb);
      }
      slot = new_vertex(u_ + p[0], v_ + p[1], w_ + p[2]);
    }
    const double* ga = grad_[kGradientCorner[a]];
    const double* gb = grad_[kGradientCorner[b]];
    add_normal(slot, ga[0] * wa, ga[1] * wa, ga[2] * wa);
    add_normal(slot, gb[0] * wb, gb[1] * wb, gb[2] * wb);
    return slot;
  }

  int32_t interior_vertex() {
    double wt[8];
    double f[3] = {0, 0, 0}, sum = 0, g[3] = {0, 0, 0};
    for (int k = 0; k < 8; ++k) {
      wt[k] = 1.0 / (kEps + std::fabs(c_[k]));
      for (int ax = 0; ax < 3; ++ax) f[ax] += double(kCorner[k][ax]) * wt[k];
      sum += wt[k];
    }
    for (int ax = 0; ax < 3; ++ax) {
      g[ax] = wt[0] * grad_[0][ax];
      for (int k = 1; k < 8; ++k) g[ax] += wt[k] * grad_[k][ax];
    }
    if (center_ < 0) center_ = new_vertex(u_ + f[0] / sum, v_ + f[1] / sum, w_ + f[2] / sum);
    add_normal(center_, g[0], g[1], g[2]);
    return center_;
  }

  // The shared slot of edge e: edges along u and v live in the bottom (w)
  // or top (w + 1) layer at their start corner; edges along w in the
  // vertical layer.
  int32_t& edge_slot(int e) {
    const size_t n2 = size_t(n2_);
    const size_t here = size_t(v_) * n2 + u_;
    switch (e) {
      case 0: return low_u_[here];
      case 1: return low_v_[here + 1];
      case 2: return low_u_[here + n2];
      case 3: return low_v_[here];
      case 4: return high_u_[here];
      case 5: return high_v_[here + 1];
      case 6: return high_u_[here + n2];
      case 7: return high_v_[here];
      case 8: return vertical_[here];
      case 9: return vertical_[here + 1];
      case 10: return vertical_[here + n2 + 1];
      default: return vertical_[here + n2];
    }
  }

  const float* vol_;
  int n0_, n1_, n2_;
  double level_;
  int w_ = 0, v_ = 0, u_ = 0;
  double c_[8] = {};
  double grad_[8][3] = {};
  bool gradients_ready_ = false;
  int32_t center_ = -1;
  std::vector<int32_t> low_u_, low_v_, high_u_, high_v_, vertical_;
};

}  // namespace

Mesh marching_cubes(std::span<const float> volume, std::array<int, 3> shape, const MarchingCubesOptions& o) {
  for (int n : shape)
    if (n < 2)
      throw InputError("volume", "shape [" + std::to_string(shape[0]) + ", " + std::to_string(shape[1]) + ", " +
                                     std::to_string(shape[2]) + "]: every side must be at least 2");
  const size_t count = size_t(shape[0]) * shape[1] * shape[2];
  if (volume.size() != count)
    throw InputError("volume", "got " + std::to_string(volume.size()) + " values, expected " + std::to_string(count));
  auto [lo, hi] = std::minmax_element(volume.begin(), volume.end());
  if (!(o.level >= double(*lo) && o.level <= double(*hi)))
    throw InputError("volume", "the level " + std::to_string(o.level) + " is outside the values [" +
                                   std::to_string(*lo) + ", " + std::to_string(*hi) + "]");
  Extractor ex(volume.data(), shape[0], shape[1], shape[2], o.level);
  ex.run();
  const size_t nv = ex.verts.size() / 3;
  if (nv == 0) throw Error("volume", "no surface found at level " + std::to_string(o.level));

  Mesh m;
  m.verts.resize(nv * 3);
  m.normals.resize(nv * 3);
  for (size_t i = 0; i < nv; ++i) {
    const float* p = &ex.verts[i * 3];
    const float* n = &ex.normals[i * 3];
    double len = 0;
    for (int j = 0; j < 3; ++j) len += double(n[j]) * double(n[j]);
    if (len > 0.0) len = 1.0 / std::sqrt(len);
    for (int ax = 0; ax < 3; ++ax) {
      // cell frame (u, v, w) = volume axes (2, 1, 0)
      m.verts[i * 3 + ax] = float(double(p[2 - ax]) * o.spacing[ax]);
      m.normals[i * 3 + ax] = float(double(n[2 - ax]) * len);
    }
  }
  const size_t nf = ex.faces.size() / 3;
  m.faces.resize(nf * 3);
  for (size_t f = 0; f < nf; ++f)
    for (int j = 0; j < 3; ++j) m.faces[f * 3 + j] = ex.faces[f * 3 + (o.descent ? 2 - j : j)];
  if (o.allow_degenerate) return m;

  // remove_degenerate_faces: merge bit-identical vertices of a face, drop it.
  std::vector<int32_t> map(nv);
  for (size_t i = 0; i < nv; ++i) map[i] = int32_t(i);
  std::vector<char> keep(nf, 1);
  auto same = [&](int32_t a, int32_t b) {
    const float* p = &m.verts[size_t(a) * 3];
    const float* q = &m.verts[size_t(b) * 3];
    return p[0] == q[0] && p[1] == q[1] && p[2] == q[2];
  };
  for (size_t f = 0; f < nf; ++f) {
    const int32_t* t = &m.faces[f * 3];
    for (auto [i, j] : {std::pair{0, 1}, std::pair{0, 2}, std::pair{1, 2}})
      if (same(t[i], t[j])) {
        map[t[i]] = map[t[j]] = std::min(map[t[i]], map[t[j]]);
        keep[f] = 0;
      }
  }
  std::vector<int32_t> renum(nv, -1);
  Mesh out;
  for (size_t i = 0; i < nv; ++i)
    if (map[i] == int32_t(i)) {
      renum[i] = int32_t(out.verts.size() / 3);
      out.verts.insert(out.verts.end(), &m.verts[i * 3], &m.verts[i * 3] + 3);
      out.normals.insert(out.normals.end(), &m.normals[i * 3], &m.normals[i * 3] + 3);
    }
  // numpy's cumsum(ok) - 1 at a merged (not kept) vertex is the rank of the
  // kept vertices before it; faces then read map2[map1[f]].
  std::vector<int32_t> rank(nv);
  int32_t r = -1;
  for (size_t i = 0; i < nv; ++i) {
    if (map[i] == int32_t(i)) ++r;
    rank[i] = r;
  }
  for (size_t f = 0; f < nf; ++f) {
    if (!keep[f]) continue;
    for (int j = 0; j < 3; ++j) out.faces.push_back(rank[map[m.faces[f * 3 + j]]]);
  }
  return out;
}

size_t boundary_edge_count(const Mesh& m) {
  std::map<std::pair<int32_t, int32_t>, int> uses;
  for (size_t f = 0; f < m.face_count(); ++f)
    for (int j = 0; j < 3; ++j) {
      int32_t a = m.faces[f * 3 + j], b = m.faces[f * 3 + (j + 1) % 3];
      if (a > b) std::swap(a, b);
      ++uses[{a, b}];
    }
  size_t n = 0;
  for (auto& [e, k] : uses) n += k == 1;
  return n;
}

}  // namespace bpc::geometry
