#pragma once
// Where the sampler's Gaussian draws come from (torch.randn in upstream's
// k_diffusion.py; the recorded layout is the oracle fixtures', docs/fidelity.md).
//
// Every draw has a role: the run ("copy", "edit", ...), the stage ("base",
// "upsampler") and its name in the run ("x_T" or "eps_<i>"). Per stage the
// sampler draws x_T first, then one eps per step, even where the step does not
// use it (γ = 0); those unused draws go through NoiseSource::skip so that a
// stream stays aligned with upstream's draw order and a replay file may hold a
// placeholder (tensor null) for them.
//
// Implementations:
//   SeededNoise     std::mt19937_64 + Box-Muller (documented below; not torch's stream);
//   ReplayNoise     the draws of a NoiseRecord (a noise.safetensors + draw list,
//                   the fixture layout), by role or strictly in order;
//   RecordingNoise  wraps another source and appends every draw to a NoiseRecord,
//                   which NoiseRecord::save writes in the same layout (`--noise FILE`).
//
// The BlendedPC edit pass re-uses the copy pass's x_T and eps: record the copy
// pass (RecordingNoise), then give the edit's base stage
//   ReplayNoise(record, ReplayOrder::by_role, /*source_run=*/"copy").
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

namespace bpc::weights {
class SafeTensorsWriter;
}

namespace bpc::diffusion {

struct NoiseRole {
  std::string run;    // "copy", "edit", "sample", ...
  std::string stage;  // "base", "upsampler"
  std::string name;   // "x_T", "eps_<i>", or a caller's own name

  static NoiseRole x_T(const std::string& run, const std::string& stage);
  static NoiseRole eps(const std::string& run, const std::string& stage, int step);
  // "noise.<run>.<stage>.<name>": the tensor key used in noise files.
  std::string tensor_name() const;
  std::string str() const;  // "<run>/<stage>/<name>" for messages
  bool operator==(const NoiseRole& o) const {
    return run == o.run && stage == o.stage && name == o.name;
  }
};

class NoiseSource {
 public:
  virtual ~NoiseSource() = default;
  // Fills out[0..n) with standard-normal values (before any multiplier).
  virtual void randn(float* out, size_t n, const NoiseRole& role) = 0;
  // Consumes a draw whose values are not needed. The default draws into a
  // scratch buffer, which keeps a generator's stream where upstream's would be.
  virtual void skip(size_t n, const NoiseRole& role);

 private:
  std::vector<float> scratch_;
};

// std::mt19937_64 seeded with `seed`; standard normals by the Box-Muller
// transform in double: u1 = (k1 + 1)/2^53, u2 = k2/2^53 with k = engine() >> 11,
// z0 = sqrt(−2 ln u1)·cos(2π u2), z1 = sqrt(−2 ln u1)·sin(2π u2), rounded to
// float. Each draw uses fresh pairs (an odd n discards the last z1), so a draw's
// values depend only on the seed and the sizes of the draws before it.
// Reproducible bit for bit on the same build (libm); it is not torch's stream.
class SeededNoise : public NoiseSource {
 public:
  explicit SeededNoise(uint64_t seed) : engine_(seed) {}
  void randn(float* out, size_t n, const NoiseRole& role) override;
  void skip(size_t n, const NoiseRole& role) override;

 private:
  std::mt19937_64 engine_;
};

// One draw of a record.
struct NoiseDraw {
  NoiseRole role;
  std::vector<int64_t> shape;  // [1, 6, N] for the sampler's draws
  bool used = true;            // false: a skipped draw
  std::vector<float> values;   // raw standard normals; empty for a placeholder
  std::string tensor;          // key in the noise file ("" for a placeholder)
  int64_t numel() const;
  bool has_values() const { return !values.empty(); }
};

// An ordered list of draws, in memory or in a file.
class NoiseRecord {
 public:
  std::vector<NoiseDraw> draws;

  // Reads a noise.safetensors. The draw list comes from `draws_json` when given
  // (a fixture.json with a "draws" array, or a bare array), else from the file's
  // __metadata__ "draws" (what save() writes), else from a fixture.json beside
  // the file. Each entry: {run, stage, role, shape, used, tensor|null}; a
  // tensor's element count must match its shape. InputError names the file and
  // the entry on any mismatch.
  static NoiseRecord load(const std::filesystem::path& noise_file,
                          const std::filesystem::path& draws_json = {});
  // Writes every draw with values as F32 tensor `tensor` (default
  // role.tensor_name()), and the draw list as __metadata__ "draws". Atomic.
  void save(const std::filesystem::path& noise_file) const;
  // The draw list in the fixture's fixture.json:draws format.
  nlohmann::json draws_json() const;
  // Adds every draw with values to a writer (as save() does) and returns the
  // draw list naming them, for files that carry draws beside other tensors.
  nlohmann::json add_tensors(weights::SafeTensorsWriter& w, const std::string& subject) const;

  // The k-th draw (0-based) with this role, or null.
  const NoiseDraw* find(const NoiseRole& role, int occurrence = 0) const;
};

enum class ReplayOrder {
  by_role,     // the k-th request of a role gets the k-th draw of that role
  sequential,  // requests must come in the record's order; each role is checked
};

class ReplayNoise : public NoiseSource {
 public:
  // source_run (by_role only): answer every request with the draw of that run
  // instead of the request's own (the edit pass replaying the copy's noise).
  explicit ReplayNoise(std::shared_ptr<const NoiseRecord> record,
                       ReplayOrder order = ReplayOrder::by_role, std::string source_run = "");
  // Throws InputError when the draw is absent, has another size, is a
  // placeholder (no values), or (sequential) is not the next one.
  void randn(float* out, size_t n, const NoiseRole& role) override;
  // Sequential: consumes and checks the next draw (a placeholder is fine).
  // By role: nothing to check (an unused draw may be absent).
  void skip(size_t n, const NoiseRole& role) override;
  size_t consumed() const { return cursor_; }  // sequential: draws consumed

 private:
  const NoiseDraw& next(size_t n, const NoiseRole& role, bool need_values);
  std::shared_ptr<const NoiseRecord> record_;
  ReplayOrder order_;
  std::string source_run_;
  size_t cursor_ = 0;
  std::vector<std::pair<NoiseRole, int>> seen_;  // by_role: requests per role
};

// Forwards to `inner` and appends each draw to `record` (skipped draws as
// placeholders with used = false).
class RecordingNoise : public NoiseSource {
 public:
  RecordingNoise(NoiseSource& inner, NoiseRecord& record) : inner_(inner), record_(record) {}
  void randn(float* out, size_t n, const NoiseRole& role) override;
  void skip(size_t n, const NoiseRole& role) override;

 private:
  NoiseSource& inner_;
  NoiseRecord& record_;
};

// A NoiseSource with an independent seeded stream per (run, stage), so that
// e.g. upsampling the copy pass does not change the edit's draws.
class StageSeededNoise : public NoiseSource {
 public:
  explicit StageSeededNoise(uint64_t seed) : seed_(seed) {}
  void randn(float* out, size_t n, const NoiseRole& role) override;
  void skip(size_t n, const NoiseRole& role) override;

 private:
  SeededNoise& stream(const NoiseRole& role);
  uint64_t seed_;
  std::vector<std::pair<std::string, std::unique_ptr<SeededNoise>>> streams_;
};

}  // namespace bpc::diffusion
