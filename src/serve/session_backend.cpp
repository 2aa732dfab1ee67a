// EditBackend on one long-lived edit::EditSession: the models are loaded once,
// a shape is prepared (category, frame, FPS) and segmented once when it is
// loaded, and every prompt tried on it reuses its copy pass (the session's
// cache). The server runs one edit at a time; the mutex guards the session
// against the part look-ups that come in between.
#include <map>
#include <mutex>

#include "blendedpc/core/error.hpp"
#include "blendedpc/edit/outputs.hpp"
#include "blendedpc/edit/session.hpp"
#include "blendedpc/nn/ops.hpp"
#include "blendedpc/segment/parts.hpp"
#include "blendedpc/serve/backend.hpp"

namespace bpc::serve {

namespace fs = std::filesystem;

namespace {

// --profile fast of `blendedpc edit` (tools/blendedpc/edit.cpp): bf16 products, 32 upsampler steps.
constexpr int kFastUpsampleSteps = 32;

class SessionBackend : public EditBackend {
 public:
  explicit SessionBackend(fs::path models) : models_(std::move(models)) {
    if (!fs::is_directory(models_)) throw InputError(models_.string(), "models folder not found");
    edit::SessionOptions so;
    so.models_dir = models_;
    session_ = std::make_unique<edit::EditSession>(so);
  }

  ShapeInfo load_shape(const fs::path& file, const std::string& name, const std::string& category,
                       const std::string& up, uint64_t seed) override {
    edit::InputReadOptions ro;
    ro.up = up;
    ro.seed = seed;
    edit::InputShape in = edit::read_input_shape(file, ro);
    std::lock_guard<std::mutex> lock(mutex_);
    // The user's file name decides the category when it names one (the upload's own path does not).
    const std::string cat = category.empty() ? edit::category_from_path(name) : category;
    edit::PreparedShape s = session_->prepare(in, seed, cat);
    const segment::Category& c = segment::segmentable_category(s.category);
    ShapeInfo info;
    info.file = file;
    info.name = name;
    info.category = s.category;
    info.up = up;
    info.seed = seed;
    info.source_points = s.cloud.size();
    info.model_points.coords = s.prep.to_source(s.prep.model_coords);
    info.part_names = c.parts;
    const auto& labels = session_->segment(s);
    info.labels.assign(labels.begin(), labels.end());
    shapes_[key(info)] = std::move(s);
    return info;
  }

  PartFound find_part(const ShapeInfo& shape, const std::string& prompt, const std::string& part) override {
    PartFound f;
    try {
      std::lock_guard<std::mutex> lock(mutex_);
      edit::EditRequest req;
      req.prompt = prompt.empty() ? part : prompt;
      if (!part.empty()) req.parts = {part};
      auto pm = session_->resolve_part_mask(prepared(shape), req);
      for (auto& p : pm.parts) f.part += (f.part.empty() ? "" : ", ") + p;
      f.how = part.empty() ? pm.how : "chosen";
      f.points = int(pm.indices.size());
    } catch (const InputError& e) {
      f.part.clear();
      f.error = e.what();
    }
    return f;
  }

  std::vector<std::string> run_edit(const ShapeInfo& shape, const EditJob& job, const fs::path& out_dir,
                                    const ProgressCallback& progress, const std::atomic<bool>& cancel) override {
    std::lock_guard<std::mutex> lock(mutex_);
    const edit::PreparedShape* s = &prepared(shape);
    edit::PreparedShape reseeded;
    if (job.seed != shape.seed) {  // FPS starts follow the seed, as in `blendedpc edit --seed`
      edit::InputReadOptions ro;
      ro.up = shape.up;
      ro.seed = job.seed;
      reseeded = session_->prepare(edit::read_input_shape(shape.file, ro), job.seed, shape.category);
      s = &reseeded;
    }
    edit::EditRequest req;
    req.prompt = job.prompt;
    if (!job.part.empty()) req.parts = {job.part};
    req.seed = job.seed;
    if (job.t_r >= 0) req.edit.t_r = job.t_r;
    if (job.steps > 0) req.edit.steps = job.steps;
    const nn::Precision before = nn::precision();
    if (job.profile == "fast") {
      nn::set_precision(nn::Precision::BF16);
      req.edit.upsample_steps = kFastUpsampleSteps;
    } else if (job.profile != "full") {
      throw InputError("profile", "expected full or fast, got '" + job.profile + "'");
    }
    if (job.upsample_steps > 0) req.edit.upsample_steps = job.upsample_steps;
    auto watch = [&](const ProgressEvent& ev) {
      if (cancel.load()) throw Cancelled();  // from the sampler's step loop: nothing written yet
      if (progress) progress(ev);
    };
    try {
      edit::EditOutcome r = session_->run(*s, req, watch);
      auto files = edit::write_edit_outputs(out_dir, *s, req, r, *session_, {});
      nn::set_precision(before);
      return files;
    } catch (...) {
      nn::set_precision(before);
      throw;
    }
  }

  std::string description() const override { return "edit::EditSession, models " + models_.string(); }
  int default_t_r() const override { return edit::EditOptions{}.t_r; }

 private:
  static std::string key(const ShapeInfo& s) { return s.file.string() + "|" + s.up + "|" + std::to_string(s.seed); }
  const edit::PreparedShape& prepared(const ShapeInfo& s) {
    auto it = shapes_.find(key(s));
    if (it == shapes_.end()) throw InputError(s.name, "this shape is no longer loaded; load it again");
    return it->second;
  }

  fs::path models_;
  std::mutex mutex_;
  std::unique_ptr<edit::EditSession> session_;
  std::map<std::string, edit::PreparedShape> shapes_;
};

}  // namespace

std::unique_ptr<EditBackend> make_session_backend(const fs::path& models_dir) {
  return std::make_unique<SessionBackend>(models_dir);
}

}  // namespace bpc::serve
