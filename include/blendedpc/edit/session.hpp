#pragma once
// EditSession: the models of a models folder loaded once, and the steps of one
// edit as separate calls on it, so that many edits (prompts, t_r values, parts,
// rows of an evaluation, requests of a server) share the loading and the copy
// pass.
//
//   EditSession s({.models_dir = dir});
//   InputShape in = read_input_shape("chair.ply", {});        // file, frame, chained metadata
//   PreparedShape shape = s.prepare(in, seed);                 // category, frame, FPS
//   EditOutcome r = s.run(shape, request);                     // mask, prompt, passes, upsample
//   write_edit_outputs(out_dir, shape, request, r, s, {});     // outputs.hpp
//
// The copy pass is cached in memory by its key (copy_key: model file hash,
// the prepared points, copy prompt, guidance, steps, noise, precision) and can
// be saved to and loaded from a file (save_copy_pass / load_copy_pass).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "blendedpc/core/progress.hpp"
#include "blendedpc/edit/blended.hpp"
#include "blendedpc/edit/prepare.hpp"
#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/model/sdf.hpp"
#include <nlohmann/json.hpp>

namespace bpc::edit {

struct SessionOptions {
  std::filesystem::path models_dir;
  // The upsampler is loaded when the folder has one. require_upsampler (the
  // CLI's --upsample) makes its absence an error instead of a base-stage edit.
  bool require_upsampler = false;
  // Copy passes kept in memory (least recently used dropped first).
  int copy_cache_entries = 16;
};

struct InputReadOptions {
  std::string up = "y";     // y | z for files other than ShapeTalk NPZs
  int obj_samples = 16384;  // points sampled from an OBJ mesh
  uint64_t seed = 0;        // OBJ sampling seed
};

// Where an input came from and how to bring it into the model frame.
struct InputShape {
  std::filesystem::path path;   // "" for an in-memory cloud
  io::PointCloud cloud;         // as read (source frame)
  InputFrame frame = InputFrame::y_up;
  // Set when the input is an earlier edit's output (a folder or a file beside
  // its metadata.json): its frame and scale are reused, not recomputed.
  std::optional<geometry::Normalization> fixed_normalization;
  nlohmann::ordered_json chain = nlohmann::ordered_json::array();  // earlier edits, oldest first
  std::string chained_category;  // the earlier edit's category
  InputReadOptions read;         // how it was read (recorded in metadata)
};


// Reads a file or an earlier edit's folder (its output.ply). InputError for bad input.
InputShape read_input_shape(const std::filesystem::path& path, const InputReadOptions& opt);

// The input as the models see it: category, frame, FPS'd points.
struct PreparedShape {
  std::filesystem::path path;
  io::PointCloud cloud;       // source frame
  Prepared prep;
  uint64_t seed = 0;          // the FPS start seed
  std::string category;
  std::string category_rule;  // how it was decided ("--category", "file name 'chair.ply'", "classifier ...")
  nlohmann::ordered_json chain = nlohmann::ordered_json::array();
  InputReadOptions read;
  std::string points_hash;    // sha256 of the full guidance (the copy-pass key's input part)
  mutable std::map<std::string, std::vector<int>> segmentation;  // per model point, by category (cached)
};

struct EditRequest {
  std::string prompt;
  std::string copy_prompt = "COPY";
  std::vector<std::string> parts;          // --part (several OR'ed); empty = the prompt's part words
  std::optional<std::vector<int64_t>> mask;    // 0/1 per input point or per model point
  std::optional<std::vector<int64_t>> labels;  // part labels per input point or per model point
  std::string mask_name = "--mask", labels_name = "--labels";  // for messages
  uint64_t seed = 0;                       // noise seed
  bool postprocess = false;                // the official run_inference.py post-process
  EditOptions edit;
  std::filesystem::path noise_replay;      // --noise FILE
  bool record_noise = false;               // keep the draws (EditOutcome::noise_record)
  std::filesystem::path reuse_copy;        // --reuse-copy FILE (key checked)
};

struct EditOutcome {
  EditResult result;
  std::vector<int> part_indices;           // model points edited
  std::vector<std::string> parts;          // the parts masked ("(mask)" for --mask)
  std::vector<std::string> parts_mentioned;
  std::string part_source;                 // "--part", "prompt", "--mask", "--labels"
  std::string part_how;                    // one line for the user
  bool upsampled = false;
  std::string upsample_note;               // why not, when not
  std::string copy_key;                    // sha256 of the copy-pass key
  std::shared_ptr<const CopyPass> copy;    // the copy pass used (null for inpaint-only)
  std::optional<diffusion::NoiseRecord> noise_record;
  double seconds_total = 0;
  // The edited cloud, its base stage and the copy in the source frame.
  io::PointCloud output(const PreparedShape& s) const;
};

struct SessionCounters {
  int model_loads = 0;     // model files loaded
  int copy_passes_run = 0;
  int copy_passes_reused = 0;
};

class EditSession {
 public:
  explicit EditSession(SessionOptions opt);
  ~EditSession();
  EditSession(const EditSession&) = delete;
  EditSession& operator=(const EditSession&) = delete;

  const std::filesystem::path& models_dir() const;
  int model_points() const;     // N of the Inpaint-E models (read from the first one loaded)
  bool has_upsampler() const;
  const SessionCounters& counters() const;

  // Category rules, in order: `explicit_category`; an earlier edit's; a category
  // word in the file name or path ("chair.ply", ".../lamps/..."); the shape
  // classifier when the models folder has one; else InputError listing them.
  // A prompt never decides the category.
  PreparedShape prepare(const InputShape& in, uint64_t seed, const std::string& explicit_category = "");

  // Part names and the mask for a request (no diffusion).
  struct PartMask {
    std::vector<int> indices;
    std::vector<std::string> parts, mentioned;
    std::string source, how;
  };
  PartMask resolve_part_mask(const PreparedShape& shape, const EditRequest& req);
  // Part labels per model point from the category's PointNet (cached on the shape).
  const std::vector<int>& segment(const PreparedShape& shape);

  // The normalised CLIP vector of a prompt (cached per text).
  const std::vector<float>& encode_prompt(const std::string& text);

  // sha256 of the copy-pass key of (shape, request).
  std::string copy_key(const PreparedShape& shape, const EditRequest& req);
  std::string copy_key_json(const PreparedShape& shape, const EditRequest& req);
  // The cached copy pass, running it if needed.
  std::shared_ptr<const CopyPass> copy_pass(const PreparedShape& shape, const EditRequest& req,
                                            const ProgressCallback& progress = {});

  // The whole edit in memory.
  EditOutcome run(const PreparedShape& shape, const EditRequest& req, const ProgressCallback& progress = {},
                  const std::function<void(const std::string&)>& info = {});

  // Upsamples a base-stage result (unscaled [6, N]) as run() would have: same draws.
  std::vector<float> upsample(std::span<const float> base, const EditRequest& req, const ProgressCallback& progress,
                              int64_t* calls);

  // The SDF model (sdf.safetensors) for meshes; InputError naming the file when absent.
  model::SdfModel& sdf_model();

  // Files (and sha256) of the models a request used, for metadata.
  nlohmann::ordered_json model_files(const std::string& category, bool upsampled, bool segmented);

  // Copy-pass files: the trajectory, its draws and the key.
  void save_copy_pass(const std::filesystem::path& file, const PreparedShape& shape, const EditRequest& req,
                      const CopyPass& cp);
  std::shared_ptr<const CopyPass> load_copy_pass(const std::filesystem::path& file, const PreparedShape& shape,
                                                 const EditRequest& req);

  // The post-process on a finished outcome (done by run() when req.postprocess).
  void postprocess(const PreparedShape& shape, EditOutcome& out);

 private:
  struct Impl;
  std::unique_ptr<Impl> m_;
};

// "shorter legs!" -> "shorter-legs"
std::string prompt_slug(const std::string& prompt);
// The category a path names: a path component or a word of the file name equal
// to a category (or its plural): "chair.ply", "my-lamp_02.obj", ".../tables/x.ply",
// ShapeTalk's ".../chair/ShapeNet/<id>.npz". "" when none or when two differ.
std::string category_from_path(const std::filesystem::path& p);


}  // namespace bpc::edit
