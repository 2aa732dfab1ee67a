// EditBackend on edit::run_pipeline: the adapter the server uses until it runs on
// a long-lived edit::EditSession. Each edit is one run_pipeline call (models
// loaded per edit, no copy-pass reuse); the shape's model points and their
// segmentation are computed here exactly as run_pipeline computes them (same
// reader options, frame rule, FPS starts), so the parts shown are the parts edited.
#include <map>
#include <mutex>

#include "blendedpc/core/error.hpp"
#include "blendedpc/edit/pipeline.hpp"
#include "blendedpc/edit/prepare.hpp"
#include "blendedpc/io/fps.hpp"
#include "blendedpc/io/read.hpp"
#include "blendedpc/model/inpaint_e.hpp"
#include "blendedpc/nn/ops.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/segment/segment.hpp"
#include "blendedpc/serve/backend.hpp"

namespace bpc::serve {

namespace fs = std::filesystem;

namespace {

// --profile fast of `blendedpc edit` (tools/blendedpc/edit.cpp): bf16 products, 32 upsampler steps.
constexpr int kFastUpsampleSteps = 32;

class PipelineBackend : public EditBackend {
 public:
  explicit PipelineBackend(fs::path models) : models_(std::move(models)) {
    if (!fs::is_directory(models_)) throw InputError(models_.string(), "models folder not found");
  }

  ShapeInfo load_shape(const fs::path& file, const std::string& name, const std::string& category,
                       const std::string& up, uint64_t seed) override {
    if (up != "y" && up != "z") throw InputError("up", "expected y or z, got '" + up + "'");
    std::string cat_name = category.empty() ? edit::category_from_path(name) : category;
    if (cat_name.empty())
      throw InputError(name, "cannot tell the shape category from the file name; pick one (" +
                                 segment::segmentable_categories_list() + ")");
    const segment::Category& cat = segment::segmentable_category(cat_name);
    io::ReadOptions ro;
    ro.obj_seed = seed;  // run_pipeline: obj_samples default, obj_seed = seed
    io::PointCloud cloud = io::read_point_cloud(file, ro);
    const edit::InputFrame frame = edit::detect_frame(file, up);
    const int n = model_points(cat.name);
    edit::Prepared prep =
        edit::prepare_input(cloud, frame, n, io::fps_start_index(cloud.size(), seed),
                            io::fps_start_index(std::min<int64_t>(cloud.size(), edit::kFirstFpsPoints), seed + 1));
    ShapeInfo s;
    s.file = file;
    s.name = name;
    s.category = cat.name;
    s.up = up;
    s.seed = seed;
    s.source_points = cloud.size();
    s.model_points.coords = prep.to_source(prep.model_coords);
    s.part_names = cat.parts;
    std::vector<int> labels;
    {
      std::lock_guard<std::mutex> lock(models_mutex_);
      auto it = segmenters_.find(cat.name);
      if (it == segmenters_.end()) it = segmenters_.emplace(cat.name, segment::load_segmenter(models_, cat.name)).first;
      labels = segment::segment_pointcloud(it->second, cat.name, prep.model_coords).labels;
    }
    s.labels.assign(labels.begin(), labels.end());
    return s;
  }

  PartFound find_part(const ShapeInfo& shape, const std::string& prompt, const std::string& part) override {
    PartFound f;
    try {
      const segment::PartChoice c = segment::resolve_part(shape.category, prompt, part);
      f.part = c.part;
      f.how = c.explicit_part ? "chosen" : "from the prompt word '" + c.word + "'";
      if (c.mentioned.size() > 1) {
        std::string all;
        for (auto& m : c.mentioned) all += (all.empty() ? "" : ", ") + m;
        f.how += "; the prompt names " + all + ": the first named wins";
      }
      for (int32_t l : shape.labels) f.points += l == c.label;
      if (f.points == 0) f.error = "no point is labelled '" + c.part + "': nothing to edit (pick another part)";
    } catch (const InputError& e) {
      f.part.clear();
      f.error = e.what();
    }
    return f;
  }

  std::vector<std::string> run_edit(const ShapeInfo& shape, const EditJob& job, const fs::path& out_dir,
                                    const ProgressCallback& progress, const std::atomic<bool>& cancel) override {
    edit::PipelineOptions p;
    p.input = shape.file;
    p.prompt = job.prompt;
    p.category = shape.category;
    p.part = job.part;
    p.out_dir = out_dir;
    p.models_dir = models_;
    p.up = shape.up;
    p.seed = job.seed;
    if (shape.seed != job.seed)  // the shape's model points were sampled with its own seed
      throw InputError("seed", "this backend samples the shape with the edit's seed: load the shape again with seed " +
                                   std::to_string(job.seed));
    if (job.t_r >= 0) p.edit.t_r = job.t_r;
    if (job.steps > 0) p.edit.steps = job.steps;
    // The bundled demo models have no upsampler: edit their base points (as `edit --no-upsample`).
    p.edit.upsample = fs::exists(models_ / "upsampler.safetensors");
    const nn::Precision before = nn::precision();
    if (job.profile == "fast") {
      nn::set_precision(nn::Precision::BF16);
      p.edit.upsample_steps = kFastUpsampleSteps;
    } else if (job.profile != "full") {
      throw InputError("profile", "expected full or fast, got '" + job.profile + "'");
    }
    if (job.upsample_steps > 0) p.edit.upsample_steps = job.upsample_steps;
    auto watch = [&](const ProgressEvent& ev) {
      if (cancel.load()) throw Cancelled();  // from the sampler's step loop: nothing written yet
      if (progress) progress(ev);
    };
    try {
      edit::PipelineSummary s = edit::run_pipeline(p, watch);
      nn::set_precision(before);
      return s.files;
    } catch (...) {
      nn::set_precision(before);
      throw;
    }
  }

  std::string description() const override { return "edit::run_pipeline, models " + models_.string(); }
  int default_t_r() const override { return edit::EditOptions{}.t_r; }

 private:
  int model_points(const std::string& category) {
    std::lock_guard<std::mutex> lock(models_mutex_);
    auto it = n_points_.find(category);
    if (it != n_points_.end()) return it->second;
    const fs::path f = models_ / ("inpaint-e-" + category + ".safetensors");
    if (!fs::exists(f)) throw InputError(f.string(), "model file not found: no " + category + " model in this models folder");
    model::LoadOptions lo;
    lo.max_batch = 1;
    const int n = model::InpaintE::load(f, lo).config().n_points;
    n_points_[category] = n;
    return n;
  }

  fs::path models_;
  std::mutex models_mutex_;
  std::map<std::string, int> n_points_;
  std::map<std::string, segment::PointNetSeg> segmenters_;
};

}  // namespace

std::unique_ptr<EditBackend> make_pipeline_backend(const fs::path& models_dir) {
  return std::make_unique<PipelineBackend>(models_dir);
}

}  // namespace bpc::serve
