#pragma once
/// @file blendedpc.hpp
/// @brief The public C++ API of blendedpc: text-guided localized point-cloud
/// editing (BlendedPC on Point-E) from a program.
///
/// Everything a program needs is declared here, in namespace `blendedpc`, with
/// plain standard-library types (no Eigen, no BLAS): clouds are flat
/// `std::vector<float>` arrays of N x 3 values, row-major.
///
/// @code
///   blendedpc::Session session("models/");            // models loaded on first use, then kept
///   blendedpc::Cloud chair = blendedpc::read_cloud("chair.ply");
///   blendedpc::EditRequest req;
///   req.prompt = "shorter legs";
///   req.category = "chair";
///   blendedpc::EditResult r = session.edit(chair, req);
///   blendedpc::write_cloud("edited.ply", r.output);
/// @endcode
///
/// Errors are exceptions: blendedpc::InputError for bad input or options (the
/// CLI's exit 2, with the same messages), blendedpc::Error for runtime failures
/// (exit 1), blendedpc::Cancelled when Session::cancel() or a cancel callback
/// stopped a call.
///
/// Threads: a Session is used by one thread at a time (it caches models, prompt
/// vectors and copy passes); separate Sessions may run in parallel threads.
/// Session::cancel() may be called from any thread.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "blendedpc/core/error.hpp"

namespace blendedpc {

/// A runtime failure (the CLI's exit 1). `what()` is "<subject>: <message>".
using Error = bpc::Error;
/// Bad input: a malformed file or array, an invalid option (the CLI's exit 2).
using InputError = bpc::InputError;

/// Raised when a call was cancelled (Session::cancel() or RunOptions::cancelled)
/// before it finished; the session stays usable and caches nothing partial.
class Cancelled : public Error {
 public:
  /// @param stage the stage that was running ("copy pass", "edit pass", "upsample", ...).
  explicit Cancelled(const std::string& stage);
};

/// The library version ("0.1.0").
std::string version();

/// The models folder used when none is given: $BLENDEDPC_MODELS, else
/// $XDG_DATA_HOME/blendedpc/models (or ~/.local/share/blendedpc/models), else
/// <install prefix>/share/blendedpc/models (the prefix the library was
/// configured with), else the source tree's
/// data/models; the first of these that exists (the first one when none does).
std::filesystem::path default_models_dir();

/// Worker threads of every session in this process (0 = all cores; the CLI's
/// --threads). Results are bit-identical whatever the count.
void set_threads(int n);

/// Transformer products of every session in this process: "fp32" (the default,
/// the official numerics) or "bf16" (bfloat16 operands where the CPU has
/// AVX512-BF16). The CLI's --precision. @throws InputError for another name.
void set_precision(const std::string& precision);

/// A point cloud: N points with optional colours and labels.
struct Cloud {
  std::vector<float> points;    ///< N x 3 coordinates, row-major (x, y, z per point)
  std::vector<float> rgb;       ///< N x 3 colours in 0..1, or empty
  std::vector<int32_t> labels;  ///< N integer labels, or empty
  /// Number of points (points.size() / 3).
  int64_t size() const { return int64_t(points.size() / 3); }
};

/// Reads a point cloud by extension (.ply .pcd .xyz .txt .pts .npy .npz .obj;
/// an OBJ mesh is sampled: `obj_samples` points, seed `seed`).
/// @throws InputError naming the file and what was expected.
Cloud read_cloud(const std::filesystem::path& path, int obj_samples = 16384, uint64_t seed = 0);

/// Writes a point cloud by extension (.ply binary little endian unless `ascii`,
/// .npz, .npy): colours as uchar round(rgb * 255), labels as int `label`.
void write_cloud(const std::filesystem::path& path, const Cloud& cloud, bool ascii = false);

/// One progress report: `step` of `total` steps of a stage are done.
struct Progress {
  std::string stage;  ///< "copy pass", "edit pass", "upsample", "sdf grid"
  int step = 0;       ///< steps done in this stage (0 when it starts)
  int total = 0;      ///< steps in this stage
};

/// Per-call observers.
struct RunOptions {
  /// Called on the calling thread after every diffusion step (and at each stage's start).
  /// An exception it throws stops the call and propagates.
  std::function<void(const Progress&)> progress;
  /// Polled with the progress reports: returning true stops the call with Cancelled.
  std::function<bool()> cancelled;
};

/// The edit algorithm.
enum class Mode {
  blend,         ///< BlendedPC (the default): the kept points follow the copy pass after step tau
  inpaint_only,  ///< Inpaint-E alone, from fresh noise, no pinning
  repaint,       ///< the RePaint-style baseline
};

/// The frame of an in-memory input (files take it from their format and the `up` axis).
enum class Frame {
  y_up,       ///< Y up (ShapeTalk, ShapeNet, most meshes): bbox-centred, scaled to radius 0.4
  z_up,       ///< Z up (Point-E's own frame): bbox-centred, scaled to radius 0.4
  shapetalk,  ///< a ShapeTalk cloud used at its own scale (what a ShapeTalk .npz is read as)
};

/// One edit; the defaults are the CLI's (`blendedpc edit`).
struct EditRequest {
  std::string prompt;                 ///< the edit, e.g. "shorter legs" (required)
  std::string category;               ///< chair, table, lamp, ...; "" = the shape classifier (or the path, for edit_file)
  std::vector<std::string> parts;     ///< parts to edit (--part); empty = the prompt's part words
  std::vector<int32_t> mask;          ///< 0/1 per input point or per sampled point (--mask); empty = segmentation
  std::vector<int32_t> labels;        ///< part labels per input or sampled point (--labels) instead of segmentation
  Frame frame = Frame::y_up;          ///< frame of an in-memory input (edit_file: y_up or z_up = --up)
  int t_r = 20;                       ///< blended steps t_r (tau = steps - t_r)
  int steps = 64;                     ///< Karras-Heun steps of the base stage
  double guidance = 3.0;              ///< classifier-free guidance scale
  bool upsample = true;               ///< upsample to the upsampler's points when the models folder has one
  int upsample_steps = 64;            ///< Karras-Heun steps of the upsampler
  uint64_t seed = 0;                  ///< seed of the FPS starts and the noise
  Mode mode = Mode::blend;            ///< the algorithm
  int repaint_jump = 8;               ///< repaint: steps per jump back
  int repaint_resample = 2;           ///< repaint: passes per block
  bool postprocess = false;           ///< the official run_inference.py post-process
  std::string copy_prompt = "COPY";   ///< prompt of the reconstruction (copy) pass
};

/// The outcome of one edit. Clouds are in the input's frame and scale.
struct EditResult {
  Cloud output;   ///< the edited cloud: the base stage's N points, then the upsampler's (colours in 0..1)
  Cloud base;     ///< the edited base stage (N points)
  Cloud copy;     ///< the copy (reconstruction) pass's base stage; empty for Mode::inpaint_only
  Cloud sampled;  ///< the N input points the models saw (farthest point sampling of the input)
  std::vector<uint8_t> mask;            ///< per base point (the first N of output): 1 = edited
  std::vector<int32_t> sample_indices;  ///< per base point: its index in the input
  std::string category;                 ///< the category used
  std::string category_rule;            ///< how it was decided
  std::vector<std::string> parts;       ///< the parts edited
  std::string part_source;              ///< "--part", "prompt", "--mask" or "--labels"
  bool upsampled = false;               ///< whether the upsampler ran
  std::string upsample_note;            ///< why not, when not
  std::string metadata_json;            ///< what metadata.json records (prompt, options, models, seconds ...), as JSON
  double seconds = 0;                   ///< wall time of the edit
};

/// A triangle mesh (Session::mesh).
struct Mesh {
  std::vector<float> vertices;  ///< V x 3, row-major
  std::vector<int32_t> faces;   ///< F x 3 vertex indices, counter-clockwise seen from outside
  std::vector<float> rgb;       ///< V x 3 colours in 0..1 (the nearest cloud point's), or empty
};

/// Plain Point-E text -> point cloud (Session::generate); the defaults are `blendedpc generate`'s.
struct GenerateRequest {
  std::string prompt;      ///< what to generate, e.g. "a red motorcycle" (required)
  uint64_t seed = 0;       ///< seed of the sampler's noise
  double guidance = 3.0;   ///< classifier-free guidance scale of the base stage
  int steps = 64;          ///< Karras-Heun steps of the base stage
  bool upsample = true;    ///< run the upsampler (needs upsampler.safetensors)
  int upsample_steps = 64; ///< steps of the upsampler
};

/// How a Session is set up.
struct SessionOptions {
  std::filesystem::path models_dir;  ///< "" = default_models_dir()
  bool require_upsampler = false;    ///< a missing upsampler.safetensors is an InputError (the CLI's --upsample)
  int copy_cache_entries = 16;       ///< copy passes kept in memory (least recently used dropped first)
};

/// The models of one models folder, loaded on first use and kept, and the caches
/// that let many edits of one shape share the copy pass.
class Session {
 public:
  /// A session on `options.models_dir` (nothing is loaded yet: a missing file is
  /// reported by the first call that needs it, naming it and how to get it).
  explicit Session(SessionOptions options = {});
  /// Shorthand for Session(SessionOptions{models_dir}).
  explicit Session(const std::filesystem::path& models_dir);
  ~Session();
  Session(Session&&) noexcept;
  Session& operator=(Session&&) noexcept;
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  /// The models folder.
  const std::filesystem::path& models_dir() const;
  /// Whether the models folder has an upsampler.
  bool has_upsampler() const;

  /// Edits an in-memory cloud. The category comes from `req.category`, else from
  /// the models folder's shape classifier.
  /// @throws InputError for bad input (empty cloud, NaN/inf, wrong mask length, unknown category ...).
  EditResult edit(const Cloud& input, const EditRequest& req, const RunOptions& run = {});

  /// Edits a file as `blendedpc edit --in` does: the frame from the format
  /// (a ShapeTalk .npz) or `req.frame` (y_up / z_up), the category from
  /// `req.category`, an earlier edit's metadata, the path, or the classifier; an
  /// earlier edit's output folder continues its chain. Gives the same points as the CLI.
  EditResult edit_file(const std::filesystem::path& input, const EditRequest& req, const RunOptions& run = {});

  /// Part labels per input point from the category's PointNet (as `blendedpc segment`:
  /// clouds over 4096 points are sampled, segmented and the labels transferred back).
  /// @param frame y_up or z_up (the CLI's --up). @param seed the FPS start seed.
  std::vector<int32_t> segment(const Cloud& input, const std::string& category, Frame frame = Frame::y_up,
                               uint64_t seed = 0);
  /// The part names of a category in label order ("back", "seat", "leg", "arm" for chair).
  static std::vector<std::string> part_names(const std::string& category);

  /// Meshes a cloud with Point-E's SDF model (sdf.safetensors) and marching
  /// cubes, as `blendedpc mesh`: vertices in the input's frame and scale.
  /// @param grid SDF samples per side (2..512).
  Mesh mesh(const Cloud& input, Frame frame = Frame::y_up, int grid = 128, const RunOptions& run = {});

  /// Generates a cloud from text with Point-E's text-conditioned base model
  /// (pointe-base40m-textvec.safetensors) and the upsampler, as `blendedpc
  /// generate`: the base stage's points, then the upsampler's, with ShapeTalk's
  /// axes (Y up) at Point-E's scale (a valid edit input, Frame::y_up). The base
  /// model (and an upsampler of its own) is loaded on the first call and kept.
  Cloud generate(const GenerateRequest& req, const RunOptions& run = {});

  /// Asks every call running on this session to stop at its next step with
  /// Cancelled. Calls started after it are not affected. Thread-safe.
  void cancel();

 private:
  struct Impl;
  std::unique_ptr<Impl> m_;
};

/// Options of the metrics, as `blendedpc metrics`.
struct MetricOptions {
  int points = 2048;      ///< points compared per cloud (FPS); 0 = all points as given
  uint64_t seed = 0;      ///< FPS start seed
};

/// ChangeIt3D's Chamfer distance of two clouds as given (mean squared nearest
/// distance over the union of both directions, float32).
float chamfer(std::span<const float> a, std::span<const float> b);

/// GD: Chamfer x 1000 of the two clouds brought to `points` by FPS (the CLI's
/// "x1000" value; its "score" is this rounded to 3 decimals). Clouds in the ShapeTalk frame.
double gd(std::span<const float> source, std::span<const float> edited, const MetricOptions& options = {});

/// The paper's l-GD x 1000: the Chamfer over the points outside the edited part.
/// `source_mask`: 0/1 per source point (1 = in the edited part); the edited
/// cloud's points take the mask at the same index when it has as many points,
/// else their nearest source point's (the CLI's --mask rule).
/// @throws InputError when every point of a cloud is in the part, or the mask length is wrong.
double lgd(std::span<const float> source, std::span<const float> edited, std::span<const int32_t> source_mask,
           const MetricOptions& options = {});

}  // namespace blendedpc
