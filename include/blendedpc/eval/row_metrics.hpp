#pragma once
// The metrics of one edit (source cloud -> edited cloud): the one code path of
// `blendedpc metrics` and of every `blendedpc eval` row. Each metric is
// computed with whatever models the models folder holds; a metric whose model
// is absent, or that is undefined for the pair, is skipped with one reason
// wording for both commands. Models are loaded once and kept.
//
// Both clouds are in the ShapeTalk frame, unnormalised (edit/session.hpp maps
// its outputs back to the input's frame; changeit3d evaluate_change_it_3d.py:
// no normalisation before GD). Two protocols bring the clouds to 2048 points:
//  * BlendedPC's (the paper's columns): farthest-point sampling
//    (metrics::fps_downsample, start geometry::fps_start_index(N, seed)); `subsample`
//    can switch it to ChangeIt3D's rule or to none (blendedpc metrics --subsample);
//  * ChangeIt3D's (the *_changeit3d columns), as evaluate_change_it_3d.py does:
//    the source always through pc_loader_from_npz's uniform_subsample
//    (np.random.seed(2022) then choice), the edited cloud only when its point
//    count differs from 2048 (same rule).
// Metrics:
//   gd             Chamfer (ChangeIt3D's union mean of squared NN distances) x 1000, BlendedPC's protocol
//   gd_changeit3d  the same on ChangeIt3D's protocol
//   lgd            the paper's l-GD: Chamfer outside the edited part x 1000 (BlendedPC's protocol),
//                  the part from a per-source-point mask when given, else found by BlendedPC's
//                  PointNet segmentation of each cloud (pointnet-seg-<class>.safetensors)
//   lgd_changeit3d ChangeIt3D's masked l-GD x 1000 (its protocol), with its part predictor
//                  changeit3d-partseg-<class>.safetensors (fxia22 PointNetDenseCls of ChangeIt3D's
//                  best_seg_model_<class>, scripts/convert.py changeit3d-partseg), its keyword rule
//                  on the sentence and its ignore rules (no part referred, empty white list,
//                  referred parts predicted in neither cloud)
//   cd             |p(class | edited) - p(class | source)|, ShapeTalk's classifier
//                  (pointnet-cls-shapetalk.safetensors), BlendedPC's protocol; its fc2 features of
//                  both clouds are kept for FPD, a per-class set metric the report computes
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
// clip_sim clip_dir gd cd fpd lgd gd_changeit3d lgd_changeit3d
const std::vector<std::string>& metric_names();
std::string metric_heading(const std::string& name);
// "BlendedPC (FPS 2048)" or "ChangeIt3D (uniform_subsample 2048, seed 2022)": the protocol of a column.
std::string metric_protocol(const std::string& name);

// How the paper-style metrics bring the clouds to `points`.
enum class Subsample { fps, changeit3d, none };
Subsample parse_subsample(const std::string& name);  // fps | changeit3d | none; InputError otherwise

struct RowMetricInputs {
  std::string category;             // ShapeTalk class ("" = unknown: class-based metrics are skipped)
  std::vector<std::string> parts;   // the edited part(s) (the category's part names); may be empty
  std::string sentence;             // utterance_spelled (ChangeIt3D's referred parts); may be empty
  std::string descriptive;          // CLIP prompt (metrics::descriptive_prompt_for_row); "" skips CLIP
  const io::Coords* source = nullptr;  // ShapeTalk frame
  const io::Coords* edited = nullptr;  // ShapeTalk frame
  // Optional: the edited part as 0/1 per source point (io::read_point_mask). The edited
  // cloud's points take the value of the same index when it has as many points as the
  // source (BlendedPC keeps point order), else that of their nearest source point.
  const std::vector<uint8_t>* source_mask = nullptr;
  std::string mask_name = "--mask";
  uint64_t seed = 0;                // FPS starts
  Subsample subsample = Subsample::fps;
  int points = 2048;
};

struct RowMetricValues {
  std::map<std::string, double> values;        // metric -> value
  std::map<std::string, std::string> skipped;  // metric -> why it was not computed
  std::map<std::string, double> seconds;       // metric (or "fps") -> seconds spent
  std::map<std::string, double> details;       // supporting numbers (kept points, probabilities, ...)
  std::string lgd_labels;                      // where the paper l-GD's part labels came from
  std::vector<int> referred_changeit3d;        // ChangeIt3D's referred part indices
  std::vector<float> fc2_source, fc2_edited;   // FPD features (empty without the classifier)
  int64_t points_source = 0, points_edited = 0;  // compared points, BlendedPC's protocol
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

// ChangeIt3D's protocol for one pair (evaluate_change_it_3d.py): the indices of the
// source points kept (uniform_subsample_indices(N, n, seed)) and of the edited points
// (the same rule when its count differs from n, else 0..n-1).
struct ChangeIt3dSubsample {
  std::vector<int64_t> source, edited;
};
ChangeIt3dSubsample changeit3d_subsample(int64_t source_points, int64_t edited_points, int64_t n = 2048);

}  // namespace bpc::eval
