#pragma once
// The whole `blendedpc edit` job as a library call: read the input, bring it
// into the model frame, farthest-point-sample, find the part, build the mask,
// encode the prompt, run BlendedPC (blended.hpp), upsample, map back to the
// input's frame and scale, write the outputs atomically.
//
// Frame rule (documented in the README):
//  * a ShapeTalk NPZ (key `pointcloud`, Y up, already at ShapeTalk's scale) is
//    mapped with P = (-z, x, y) and not rescaled, exactly as BlendedPC loads it;
//  * any other file is treated as Y-up (ShapeNet, Sweet Home 3D and most
//    meshes; `up = "z"` for Z-up clouds such as Point-E's own), centred at its
//    bounding-box centre and scaled so its largest distance from that centre is
//    kShapeTalkRadius (ShapeTalk clouds lie in a sphere of radius ~0.37-0.42),
//    then mapped to the Point-E frame.
// Outputs are mapped back by the exact inverse, so output.ply overlays the input.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "blendedpc/core/progress.hpp"
#include "blendedpc/edit/blended.hpp"
#include "blendedpc/io/point_cloud.hpp"

namespace bpc::edit {

inline constexpr float kShapeTalkRadius = 0.4f;

struct PipelineOptions {
  std::filesystem::path input;
  std::string prompt;
  std::string copy_prompt = "COPY";
  std::string category;            // "" = from a ShapeTalk uid-like path
  std::string part;                // --part (wins over the prompt)
  std::filesystem::path mask;      // --mask: 0/1 (or labels with --part) per point of the input or of the N
  std::filesystem::path labels;    // --labels: part labels per point (with --part or the prompt's part)
  std::filesystem::path out_dir;   // "" = ./blendedpc-out/<stem>-<prompt-slug>
  std::filesystem::path models_dir;
  std::filesystem::path noise_replay;  // --noise FILE: replay recorded draws
  std::filesystem::path noise_record;  // --record-noise FILE: save this run's draws
  std::string up = "y";            // input up axis for non-ShapeTalk files: y | z
  uint64_t seed = 0;
  bool postprocess = false;
  bool npz = false;
  // PNG previews beside the clouds: input.png, copy.png, masked.png, output.png (the official
  // run_inference.py's four renders, BlendedPC's camera and position colormap) and
  // before_after.png (input | output); one scale, fitted to the input, for all of them.
  bool render = false;
  int render_size = 740;
  int obj_samples = 16384;
  EditOptions edit;
};

struct PipelineSummary {
  std::filesystem::path out_dir;
  std::string category, part;
  std::vector<std::string> parts_mentioned;
  std::string part_source;  // "--part", "prompt", "--mask"
  int points_masked = 0, points_total = 0;
  std::vector<std::string> files;
  double seconds_total = 0;
};

// InputError for bad input or options, Error for runtime failures. Nothing is
// written to out_dir unless the whole run succeeds.
PipelineSummary run_pipeline(const PipelineOptions& opt, const ProgressCallback& progress = {},
                             const std::function<void(const std::string&)>& info = {});

// "shorter legs!" -> "shorter-legs"
std::string prompt_slug(const std::string& prompt);
// ".../chair/ShapeNet/<id>.npz" -> "chair" ("" when the path names no known category).
std::string category_from_path(const std::filesystem::path& p);

// A NoiseSource with an independent seeded stream per (run, stage), so that
// e.g. upsampling the copy pass does not change the edit's draws.
class StageSeededNoise : public diffusion::NoiseSource {
 public:
  explicit StageSeededNoise(uint64_t seed) : seed_(seed) {}
  void randn(float* out, size_t n, const diffusion::NoiseRole& role) override;
  void skip(size_t n, const diffusion::NoiseRole& role) override;

 private:
  diffusion::SeededNoise& stream(const diffusion::NoiseRole& role);
  uint64_t seed_;
  std::vector<std::pair<std::string, std::unique_ptr<diffusion::SeededNoise>>> streams_;
};

}  // namespace bpc::edit
