// Noise sources: seeded generator, replay and recording; see noise.hpp.
#include "blendedpc/diffusion/noise.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/core/random.hpp"
#include "blendedpc/core/json.hpp"
#include "blendedpc/diffusion/schedule.hpp"
#include "blendedpc/weights/safetensors.hpp"

namespace bpc::diffusion {
namespace fs = std::filesystem;

NoiseRole NoiseRole::x_T(const std::string& run, const std::string& stage) {
  return {run, stage, "x_T"};
}
NoiseRole NoiseRole::eps(const std::string& run, const std::string& stage, int step) {
  return {run, stage, "eps_" + std::to_string(step)};
}
std::string NoiseRole::tensor_name() const { return "noise." + run + "." + stage + "." + name; }
std::string NoiseRole::str() const { return run + "/" + stage + "/" + name; }

void NoiseSource::skip(size_t n, const NoiseRole& role) {
  if (scratch_.size() < n) scratch_.resize(n);
  randn(scratch_.data(), n, role);
}

// ---------------------------------------------------------------- SeededNoise

void SeededNoise::randn(float* out, size_t n, const NoiseRole&) {
  constexpr double kInv53 = 1.0 / 9007199254740992.0;  // 2^-53
  for (size_t i = 0; i < n; i += 2) {
    const double u1 = static_cast<double>((engine_() >> 11) + 1) * kInv53;  // (0, 1]
    const double u2 = static_cast<double>(engine_() >> 11) * kInv53;        // [0, 1)
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double theta = 2.0 * std::numbers::pi * u2;
    out[i] = static_cast<float>(r * std::cos(theta));
    if (i + 1 < n) out[i + 1] = static_cast<float>(r * std::sin(theta));
  }
}

void SeededNoise::skip(size_t n, const NoiseRole&) {
  // Same engine advance as randn: two words per pair.
  engine_.discard(2 * ((n + 1) / 2));
}

// ---------------------------------------------------------------- NoiseRecord

int64_t NoiseDraw::numel() const {
  int64_t k = 1;
  for (int64_t d : shape) k *= d;
  return k;
}

static std::vector<int64_t> sampler_shape(size_t n) {
  if (n % kChannels == 0)
    return {1, kChannels, static_cast<int64_t>(n / kChannels)};
  return {static_cast<int64_t>(n)};
}

NoiseRecord NoiseRecord::load(const fs::path& noise_file, const fs::path& draws_json) {
  auto file = weights::SafeTensorsFile::open(noise_file);
  const std::string subject = noise_file.string();
  nlohmann::json list;
  std::string list_source;
  auto from_json_file = [&](const fs::path& p) {
    nlohmann::json j;
    try {
      const std::string text = read_file_text(p);
      check_json_depth(text, p.string(), "draw list");
      j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(p.string(), std::string("not valid JSON: ") + e.what());
    }
    if (j.is_object() && j.contains("draws")) return j["draws"];
    if (j.is_array()) return j;
    throw InputError(p.string(), "expected a \"draws\" array (fixture.json layout)");
  };
  if (!draws_json.empty()) {
    list = from_json_file(draws_json);
    list_source = draws_json.string();
  } else if (file->metadata().count("draws")) {
    try {
      check_json_depth(file->metadata().at("draws"), subject, "__metadata__ \"draws\"");
      list = nlohmann::json::parse(file->metadata().at("draws"));
    } catch (const nlohmann::json::exception& e) {
      throw InputError(subject, std::string("__metadata__ \"draws\" is not valid JSON: ") + e.what());
    }
    list_source = subject + " (__metadata__ draws)";
  } else if (fs::exists(noise_file.parent_path() / "fixture.json")) {
    fs::path p = noise_file.parent_path() / "fixture.json";
    list = from_json_file(p);
    list_source = p.string();
  } else {
    throw InputError(subject, "no draw list: expected __metadata__ \"draws\" or a fixture.json beside it");
  }
  if (!list.is_array()) throw InputError(list_source, "\"draws\" must be an array");

  NoiseRecord rec;
  rec.draws.reserve(list.size());
  for (size_t k = 0; k < list.size(); ++k) {
    const nlohmann::json& e = list[k];
    const std::string where = list_source + ": draws[" + std::to_string(k) + "]";
    NoiseDraw d;
    try {
      d.role.run = e.at("run").get<std::string>();
      d.role.stage = e.at("stage").get<std::string>();
      d.role.name = e.at("role").get<std::string>();
      d.shape = e.at("shape").get<std::vector<int64_t>>();
      d.used = e.value("used", true);
      if (e.contains("tensor") && !e["tensor"].is_null()) d.tensor = e["tensor"].get<std::string>();
    } catch (const nlohmann::json::exception& ex) {
      throw InputError(where, std::string("expected {run, stage, role, shape, used, tensor}: ") + ex.what());
    }
    if (!d.tensor.empty()) {
      if (!file->has(d.tensor))
        throw InputError(subject, "tensor \"" + d.tensor + "\" named by " + where + " is missing");
      weights::FloatTensor t = file->floats(d.tensor);
      if (t.numel() != d.numel())
        throw InputError(subject, "tensor \"" + d.tensor + "\" has shape " + weights::shape_str(t.shape) +
                                      ", " + where + " says " + weights::shape_str(d.shape));
      d.values.assign(t.data, t.data + t.numel());
    }
    rec.draws.push_back(std::move(d));
  }
  return rec;
}

nlohmann::json NoiseRecord::draws_json() const {
  nlohmann::json list = nlohmann::json::array();
  for (size_t k = 0; k < draws.size(); ++k) {
    const NoiseDraw& d = draws[k];
    nlohmann::json e;
    e["index"] = k;
    e["fn"] = d.role.name == "x_T" ? "randn" : "randn_like";
    e["run"] = d.role.run;
    e["stage"] = d.role.stage;
    e["role"] = d.role.name;
    e["shape"] = d.shape;
    e["used"] = d.used;
    if (d.has_values())
      e["tensor"] = d.tensor.empty() ? d.role.tensor_name() : d.tensor;
    else
      e["tensor"] = nullptr;
    list.push_back(std::move(e));
  }
  return list;
}

nlohmann::json NoiseRecord::add_tensors(weights::SafeTensorsWriter& w, const std::string& subject) const {
  nlohmann::json list = draws_json();
  std::vector<std::string> names;
  for (size_t k = 0; k < draws.size(); ++k) {
    const NoiseDraw& d = draws[k];
    if (!d.has_values()) continue;
    std::string name = list[k]["tensor"].get<std::string>();
    // A role drawn more than once (a caller's own resampling) gets ".<k>" keys.
    if (std::find(names.begin(), names.end(), name) != names.end()) {
      name += "." + std::to_string(k);
      list[k]["tensor"] = name;
    }
    names.push_back(name);
    if (static_cast<int64_t>(d.values.size()) != d.numel())
      throw Error(subject, "draw " + d.role.str() + " has " + std::to_string(d.values.size()) +
                               " values for shape " + weights::shape_str(d.shape));
    w.add_f32(name, d.shape, d.values.data());
  }
  return list;
}

void NoiseRecord::save(const fs::path& noise_file) const {
  weights::SafeTensorsWriter w;
  nlohmann::json list = add_tensors(w, noise_file.string());
  w.set_metadata("format", "blendedpc");
  w.set_metadata("kind", "noise");
  w.set_metadata("draws", list.dump());
  w.write(noise_file);
}

const NoiseDraw* NoiseRecord::find(const NoiseRole& role, int occurrence) const {
  int seen = 0;
  for (const NoiseDraw& d : draws)
    if (d.role == role && seen++ == occurrence) return &d;
  return nullptr;
}

// ---------------------------------------------------------------- ReplayNoise

ReplayNoise::ReplayNoise(std::shared_ptr<const NoiseRecord> record, ReplayOrder order,
                         std::string source_run)
    : record_(std::move(record)), order_(order), source_run_(std::move(source_run)) {
  if (!record_) throw Error("ReplayNoise", "no record");
}

const NoiseDraw& ReplayNoise::next(size_t n, const NoiseRole& role, bool need_values) {
  const NoiseDraw* d = nullptr;
  std::string where;
  if (order_ == ReplayOrder::sequential) {
    if (cursor_ >= record_->draws.size())
      throw InputError("noise replay", "the record has " + std::to_string(record_->draws.size()) +
                                           " draws; the run asked for one more (" + role.str() + ")");
    d = &record_->draws[cursor_];
    where = "draw #" + std::to_string(cursor_);
    if (!(d->role == role))
      throw InputError("noise replay", where + " is " + d->role.str() + ", the run asked for " + role.str() +
                                           " (the record comes from a different flow)");
    ++cursor_;
  } else {
    NoiseRole want = role;
    if (!source_run_.empty()) want.run = source_run_;
    int occurrence = 0;
    auto it = std::find_if(seen_.begin(), seen_.end(), [&](const auto& p) { return p.first == want; });
    if (it == seen_.end()) {
      seen_.emplace_back(want, 1);
    } else {
      occurrence = it->second++;
    }
    d = record_->find(want, occurrence);
    where = "draw " + want.str() + (occurrence ? " #" + std::to_string(occurrence + 1) : "");
    if (!d) throw InputError("noise replay", "the record has no " + where + " (asked for " + role.str() + ")");
  }
  if (d->numel() != static_cast<int64_t>(n))
    throw InputError("noise replay", where + " has " + std::to_string(d->numel()) + " values, the run needs " +
                                         std::to_string(n));
  if (need_values && !d->has_values())
    throw InputError("noise replay", where + " was recorded as unused (no tensor), but this run needs its values");
  return *d;
}

void ReplayNoise::randn(float* out, size_t n, const NoiseRole& role) {
  const NoiseDraw& d = next(n, role, true);
  std::memcpy(out, d.values.data(), n * sizeof(float));
}

void ReplayNoise::skip(size_t n, const NoiseRole& role) {
  if (order_ == ReplayOrder::sequential) next(n, role, false);
}

// ------------------------------------------------------------- RecordingNoise

void RecordingNoise::randn(float* out, size_t n, const NoiseRole& role) {
  inner_.randn(out, n, role);
  NoiseDraw d;
  d.role = role;
  d.shape = sampler_shape(n);
  d.used = true;
  d.values.assign(out, out + n);
  record_.draws.push_back(std::move(d));
}

void RecordingNoise::skip(size_t n, const NoiseRole& role) {
  inner_.skip(n, role);
  NoiseDraw d;
  d.role = role;
  d.shape = sampler_shape(n);
  d.used = false;
  record_.draws.push_back(std::move(d));
}

}  // namespace bpc::diffusion

namespace bpc::diffusion {

SeededNoise& StageSeededNoise::stream(const NoiseRole& role) {
  const std::string key = role.run + "/" + role.stage;
  for (auto& [k, s] : streams_)
    if (k == key) return *s;
  streams_.emplace_back(key, std::make_unique<SeededNoise>(keyed_seed(seed_, key)));
  return *streams_.back().second;
}

void StageSeededNoise::randn(float* out, size_t n, const NoiseRole& role) { stream(role).randn(out, n, role); }
void StageSeededNoise::skip(size_t n, const NoiseRole& role) { stream(role).skip(n, role); }

}  // namespace bpc::diffusion
