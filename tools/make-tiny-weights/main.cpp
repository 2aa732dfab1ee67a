// make-tiny-weights --out DIR [--seed S] [--categories chair,table,lamp | --all-categories]
// Writes deterministic tiny model files of every kind the edit needs, with the
// layout of real converted files: inpaint-e-<C>, upsampler, pointe-base40m-textvec, sdf, clip-vit-l14-text
// (with a small BPE vocabulary learned from a prompt corpus), pointnet-seg-<C>.
// They have random weights: their edits are not meaningful. For CLI tests, CI
// and the demo until real models are converted.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "blendedpc/core/error.hpp"
#include "blendedpc/model/clip_vision.hpp"
#include "blendedpc/model/shape_classifier.hpp"
#include "blendedpc/synth/random_weights.hpp"
#include "blendedpc/model/pointe_base.hpp"
#include "blendedpc/model/sdf.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/model/pointnet.hpp"
#include "blendedpc/synth/pointnet.hpp"
#include "blendedpc/synth/tiny_clip.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  CLI::App app{"Write deterministic tiny blendedpc model files (random weights, for tests)"};
  std::string out;
  uint64_t seed = 1;
  std::string categories = "chair,table,lamp";
  bool all = false;
  int width = 32, layers = 2, heads = 2, points = 1024, up_points = 3072;
  int sdf_points = 1024;
  int clip_width = 32, clip_layers = 2, clip_heads = 2, merges = 256;
  app.add_option("--out", out, "Models folder to write")->required();
  app.add_option("--seed", seed, "Seed of every tensor")->capture_default_str();
  app.add_option("--categories", categories, "Categories for inpaint-e and pointnet-seg")->capture_default_str();
  app.add_flag("--all-categories", all, "Every category with a segmenter");
  app.add_option("--width", width, "Inpaint-E / upsampler width")->capture_default_str();
  app.add_option("--layers", layers)->capture_default_str();
  app.add_option("--heads", heads)->capture_default_str();
  app.add_option("--points", points, "Base points (the upsampler is conditioned on them)")->capture_default_str();
  app.add_option("--upsample-points", up_points, "New points the upsampler adds")->capture_default_str();
  app.add_option("--sdf-points", sdf_points, "Context (cloud points) of the SDF model")->capture_default_str();
  app.add_option("--clip-width", clip_width)->capture_default_str();
  app.add_option("--clip-layers", clip_layers)->capture_default_str();
  app.add_option("--clip-heads", clip_heads)->capture_default_str();
  app.add_option("--merges", merges, "BPE merges learned for the tiny vocabulary")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    fs::create_directories(out);
    std::vector<std::string> cats;
    if (all) {
      for (auto& c : bpc::segment::all_categories())
        if (c.has_segmenter) cats.push_back(c.name);
    } else {
      std::stringstream ss(categories);
      for (std::string c; std::getline(ss, c, ',');)
        if (!c.empty()) cats.push_back(bpc::segment::segmentable_category(c).name);
    }
    auto write = [&](const bpc::weights::SafeTensorsWriter& w, const std::string& name) {
      w.write(fs::path(out) / name);
      std::printf("wrote %s\n", (fs::path(out) / name).c_str());
    };
    uint64_t k = 0;
    for (auto& c : cats) {
      auto cfg = bpc::synth::inpaint_e_config(width, layers, heads, points);
      auto w = bpc::synth::tiny_inpaint_e_weights(cfg, seed * 1000 + (++k));
      write(w, "inpaint-e-" + c + ".safetensors");
      const auto& cat = bpc::segment::find_category(c);
      write(bpc::synth::tiny_pointnet_seg_weights(cat.num_parts(), seed * 1000 + 100 + k, c, bpc::weights::DType::F16),
            "pointnet-seg-" + c + ".safetensors");
    }
    write(bpc::synth::tiny_upsampler_weights(bpc::synth::upsampler_config(width, layers, heads, up_points, points), seed * 1000 + 500),
          "upsampler.safetensors");
    // Plain Point-E base40M-textvec (generate): the Inpaint-E trunk without control blocks.
    write(bpc::synth::tiny_pointe_base_weights(bpc::synth::inpaint_e_config(width, layers, heads, points), seed * 1000 + 540),
          "pointe-base40m-textvec.safetensors");
    // Point-E's SDF model (mesh): tiny width and context, the real layer layout.
    write(bpc::synth::tiny_sdf_weights(bpc::synth::sdf_config(width, layers, heads, layers, heads, sdf_points),
                                       seed * 1000 + 550),
          "sdf.safetensors");
    std::string m = bpc::synth::learn_bpe_merges(bpc::synth::default_prompt_corpus(), merges);
    write(bpc::synth::tiny_clip_text_weights(clip_width, clip_layers, clip_heads, 768, m, seed * 1000 + 600),
          "clip-vit-l14-text.safetensors");
    // Evaluation models: the ShapeTalk classifier (fixed architecture, F16) and a
    // tiny CLIP with both towers in one file (CLIP-sim / CLIP-dir).
    write(bpc::synth::tiny_pointnet_cls_weights(seed * 1000 + 700, bpc::model::shapetalk_classes(), bpc::weights::DType::F16),
          "pointnet-cls-shapetalk.safetensors");
    {
      auto w = bpc::synth::tiny_clip_text_weights(clip_width, clip_layers, clip_heads, 64, m, seed * 1000 + 800);
      bpc::model::ClipVisionConfig vc;
      vc.width = clip_width;
      vc.layers = clip_layers;
      vc.heads = clip_heads;
      vc.patch = 32;
      vc.grid = 7;
      vc.resolution = 224;
      vc.embed_dim = 64;
      bpc::synth::add_tiny_clip_vision_tensors(w, vc, seed * 1000 + 900);
      w.set_model("clip", {{"heads", clip_heads}, {"embed_dim", 64}});
      write(w, "clip-vit-b32.safetensors");
    }
    std::printf("NOTE: these are tiny models with random weights; their edits are not meaningful.\n");
  } catch (const bpc::InputError& e) {
    std::fprintf(stderr, "make-tiny-weights: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make-tiny-weights: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
