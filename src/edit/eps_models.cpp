#include "blendedpc/edit/eps_models.hpp"

#include <algorithm>
#include <cstring>

#include "blendedpc/core/error.hpp"

namespace bpc::edit {

namespace {
constexpr float kScale[6] = {2.f, 2.f, 2.f, 0.007843137255f, 0.007843137255f, 0.007843137255f};
constexpr float kBias[6] = {0.f, 0.f, 0.f, -1.f, -1.f, -1.f};
}  // namespace

void unscale_channels(std::span<float> x, int n) {
  for (int c = 0; c < 6; ++c)
    for (int j = 0; j < n; ++j) {
      float& v = x[size_t(c) * n + j];
      v = (v - kBias[c]) / kScale[c];
    }
}

void scale_channels(std::span<float> x, int n) {
  for (int c = 0; c < 6; ++c)
    for (int j = 0; j < n; ++j) {
      float& v = x[size_t(c) * n + j];
      v = v * kScale[c] + kBias[c];
    }
}

InpaintEEps::InpaintEEps(model::InpaintE& model, std::span<const float> guidance, std::span<const float> text,
                         bool classifier_free_guidance)
    : model_(model), n_(model.config().n_points), cfg_(classifier_free_guidance) {
  const size_t sz = size_t(6) * n_;
  if (guidance.size() != sz)
    throw InputError("inpaint-e", "guidance has " + std::to_string(guidance.size() / 6) +
                                      " points, the model takes " + std::to_string(n_));
  model_.prepare_guidance(guidance, cache_);
  const int b = cfg_ ? 2 : 1;
  const int d = model.config().clip_dim;
  x2_.resize(sz * b);
  emb_.assign(size_t(d) * b, 0.f);  // row 1 stays zero: the unconditional branch
  out_.resize(sz * b);
  t2_.assign(size_t(b), 0);
  cloud_of_.assign(size_t(b), 0);
  set_text(text);
}

void InpaintEEps::set_text(std::span<const float> text) {
  const int d = model_.config().clip_dim;
  if (int(text.size()) != d)
    throw InputError("inpaint-e", "text vector has " + std::to_string(text.size()) + " values, expected " +
                                      std::to_string(d));
  std::copy(text.begin(), text.end(), emb_.begin());
}

void InpaintEEps::predict_eps(const float* x_in, int64_t t, float* eps_cond, float* eps_uncond) {
  const size_t sz = size_t(6) * n_;
  const int b = cfg_ ? 2 : 1;
  for (int i = 0; i < b; ++i) {
    std::memcpy(x2_.data() + i * sz, x_in, sz * sizeof(float));
    t2_[size_t(i)] = int(t);
  }
  model_.forward(x2_, t2_, emb_, cache_, cloud_of_, out_, /*out_channels=*/6);
  std::memcpy(eps_cond, out_.data(), sz * sizeof(float));
  if (eps_uncond) {
    if (!cfg_) throw Error("inpaint-e", "unconditional branch requested without classifier-free guidance");
    std::memcpy(eps_uncond, out_.data() + sz, sz * sizeof(float));
  }
}

UpsamplerEps::UpsamplerEps(model::Upsampler& model, std::span<const float> low_res)
    : model_(model), low_res_(low_res.begin(), low_res.end()), n_(model.config().n_points), t1_(1, 0) {
  if (low_res.size() != size_t(6) * model.config().cond_points)
    throw InputError("upsampler", "low-res cloud has " + std::to_string(low_res.size() / 6) +
                                      " points, the model is conditioned on " +
                                      std::to_string(model.config().cond_points));
}

void UpsamplerEps::predict_eps(const float* x_in, int64_t t, float* eps_cond, float* eps_uncond) {
  if (eps_uncond) throw Error("upsampler", "the upsampler runs without classifier-free guidance");
  t1_[0] = int(t);
  model_.forward(std::span<const float>(x_in, size_t(6) * n_), t1_, low_res_,
                 std::span<float>(eps_cond, size_t(6) * n_), /*out_channels=*/6);
}

}  // namespace bpc::edit
