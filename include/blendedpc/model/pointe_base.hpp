#pragma once
// Plain Point-E base40M-textvec (point_e/models/transformer.py
// CLIPImagePointDiffusionTransformer, kind "pointe-base"): the text-to-point-
// cloud base model, run by InpaintE::forward_plain (the same trunk and blocks,
// no control blocks). Token order [text, time, points].
#include <cstdint>
#include <filesystem>

#include "blendedpc/model/inpaint_e.hpp"

namespace bpc::model {

// Every tensor checked by name and shape, no other tensor allowed. heads and
// n_points from LoadOptions when > 0, else the file's config (n_points is not
// in the tensors: the model takes any number of points).
InpaintE load_pointe_base(const std::filesystem::path& path, const LoadOptions& options = {});

// The loader behind load_pointe_base, on any tensor source (synth/random_weights.hpp
// generates through it): the upstream state_dict order of CLIPImagePointDiffusionTransformer.
namespace detail {
class TensorSource;
InpaintEWeights load_pointe_base_weights(TensorSource& src, const InpaintEConfig& cfg);
}  // namespace detail

}  // namespace bpc::model
