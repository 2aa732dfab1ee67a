#pragma once
// What the web app (server.hpp) needs from the editing engine, behind one small
// interface so that the engine under it can change without touching the server:
//   load_shape   read and check a shape file, decide its category, sample the
//                model's points and segment them (parts shown before an edit)
//   find_part    the part a prompt names (shown before running)
//   run_edit     one edit, its outputs written atomically into a folder
// make_session_backend() implements it on one edit::EditSession: the models stay
// loaded and a shape's copy pass is reused across the prompts tried on it.
#include <atomic>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "blendedpc/core/progress.hpp"
#include "blendedpc/io/point_cloud.hpp"

namespace bpc::serve {

struct ShapeInfo {
  std::filesystem::path file;   // the checked shape file (kept for the edits)
  std::string name;             // the file name the user gave
  std::string category;
  std::string up = "y";         // y | z
  uint64_t seed = 0;            // FPS / OBJ-sampling seed
  int64_t source_points = 0;
  io::PointCloud model_points;  // the model's N points, in the file's frame
  std::vector<int32_t> labels;  // part label per model point
  std::vector<std::string> part_names;  // the category's parts, by label
};

struct PartFound {
  std::string part;             // "" when the prompt names none
  std::string how;              // one line: which word named it
  int points = 0;               // model points with that label
  std::string error;            // why no part (when part is "")
};

struct EditJob {
  std::string prompt;
  std::string part;             // "" = from the prompt
  int t_r = -1;                 // -1 = the default
  uint64_t seed = 0;
  std::string profile = "full"; // full | fast
  int steps = -1;               // base-stage steps (-1 = the default, 64)
  int upsample_steps = -1;      // upsampler steps (-1 = the profile's)
};

class Cancelled : public std::exception {
 public:
  const char* what() const noexcept override { return "cancelled"; }
};

class EditBackend {
 public:
  virtual ~EditBackend() = default;
  // InputError (its message shown to the user) for a bad file or category.
  virtual ShapeInfo load_shape(const std::filesystem::path& file, const std::string& name, const std::string& category,
                               const std::string& up, uint64_t seed) = 0;
  virtual PartFound find_part(const ShapeInfo& shape, const std::string& prompt, const std::string& part) = 0;
  // Writes the outputs into `out_dir` (which must not exist) only when the whole
  // edit succeeds; throws Cancelled when `cancel` is set during the run (checked at
  // every step), InputError / Error otherwise. Returns the files written.
  virtual std::vector<std::string> run_edit(const ShapeInfo& shape, const EditJob& job,
                                            const std::filesystem::path& out_dir, const ProgressCallback& progress,
                                            const std::atomic<bool>& cancel) = 0;
  virtual std::string description() const = 0;  // e.g. "edit::EditSession, models data/models"
  virtual int default_t_r() const = 0;
};

std::unique_ptr<EditBackend> make_session_backend(const std::filesystem::path& models_dir);

}  // namespace bpc::serve
