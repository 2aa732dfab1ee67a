#pragma once
// The metrics of one evaluated row (source cloud -> edited cloud), computed
// with whatever models the models folder holds; a metric whose model is
// absent, or that is undefined for the row, is skipped with a reason (as
// `blendedpc metrics` reports them). Models are loaded once and kept.
//
// Both clouds are in the ShapeTalk frame, unnormalised (edit/session.hpp maps
// its outputs back to the input's frame; changeit3d evaluate_change_it_3d.py: no normalisation before GD).
// Every metric uses both clouds farthest-point-sampled to 2048 points
// (metrics::fps_downsample, start from geometry::fps_start_index(N, seed)), as the
// paper does for every method:
//   gd             Chamfer (ChangeIt3D's union mean of squared NN distances) x 1000
//   lgd            the paper's l-GD: Chamfer outside the edited part x 1000, the
//                  part found by BlendedPC's PointNet segmentation of each cloud
//                  (pointnet-seg-<class>.safetensors)
//   lgd_changeit3d ChangeIt3D's masked l-GD x 1000 of the row, when
//                  changeit3d-partseg-<class>.safetensors (fxia22 PointNetDenseCls,
//                  ChangeIt3D's best_seg_model_<class>) is present and the row is
//                  not ignored by its rules (no part referred, empty white list,
//                  referred parts predicted in neither cloud)
//   cd             |p(class | edited) - p(class | source)|, ShapeTalk's classifier
//                  (pointnet-cls-shapetalk.safetensors); its fc2 features of both
//                  clouds are kept for FPD, a per-class set metric the report computes
//   clip_sim, clip_dir  CLIP ViT-B/32 (clip-vit-b32.safetensors, or
//                  clip-vit-b32-vision.safetensors + clip-vit-b32-text.safetensors):
//                  renders of the edited cloud and of the source FPS'd to the edited
//                  cloud's point count, the descriptive prompt, "a <class>".
#include <Eigen/Core>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::eval {

// Metric names in report order, and their headings.
const std::vector<std::string>& metric_names();  // clip_sim clip_dir gd cd fpd lgd lgd_changeit3d
std::string metric_heading(const std::string& name);

struct RowMetricInputs {
  std::string category;        // source_object_class (a BlendedPC category)
  std::vector<std::string> parts;  // the edited part(s) (the category's part names)
  std::string sentence;        // utterance_spelled (ChangeIt3D's referred parts)
  std::string descriptive;     // CLIP prompt (metrics::descriptive_prompt_for_row)
  const io::Coords* source = nullptr;  // ShapeTalk frame
  const io::Coords* edited = nullptr;  // ShapeTalk frame
  uint64_t seed = 0;
};

struct RowMetricValues {
  std::map<std::string, double> values;        // metric -> value
  std::map<std::string, std::string> skipped;  // metric -> why it was not computed
  std::map<std::string, double> seconds;       // metric (or "fps") -> seconds spent
  std::vector<float> fc2_source, fc2_edited;   // FPD features (empty without the classifier)
};

class RowMetrics {
 public:
  explicit RowMetrics(std::filesystem::path models_dir);
  ~RowMetrics();
  RowMetrics(const RowMetrics&) = delete;
  RowMetrics& operator=(const RowMetrics&) = delete;

  RowMetricValues compute(const RowMetricInputs& in);

 private:
  struct Models;
  std::filesystem::path dir_;
  std::unique_ptr<Models> m_;
};

}  // namespace bpc::eval
