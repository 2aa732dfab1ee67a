// Fuzz target of the safetensors reader (src/weights): header, dtypes, spans, the
// __metadata__ config JSON and its typed accessors, and every tensor's conversion.
// The reader mmaps a file, so each input is written to a scratch file first.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "blendedpc/weights/safetensors.hpp"
#include "fuzz_target.hpp"

namespace {
const std::filesystem::path& scratch() {
  static const std::filesystem::path p = [] {
    const char* dir = std::getenv("TMPDIR");
    std::filesystem::path d = dir && *dir ? dir : (std::filesystem::exists("/dev/shm") ? "/dev/shm" : "/tmp");
    return d / ("bpc-fuzz-" + std::to_string(::getpid()) + ".safetensors");
  }();
  return p;
}
struct Cleanup {
  ~Cleanup() {
    std::error_code ec;
    std::filesystem::remove(scratch(), ec);
  }
};
}  // namespace

BPC_FUZZ_TARGET(safetensors) {
  static Cleanup cleanup;
  {
    std::FILE* f = std::fopen(scratch().c_str(), "wb");
    if (!f) return;
    if (size) std::fwrite(data, 1, size, f);
    std::fclose(f);
  }
  auto st = bpc::weights::SafeTensorsFile::open(scratch());
  (void)st->kind();
  (void)st->parameter_count();
  (void)st->config().dump();
  for (const char* key : {"heads", "width", "layers", "n_points", "k", "n_classes"}) {
    try {
      (void)st->config_int(key, 0);
    } catch (const bpc::Error&) {
    }
  }
  for (const char* key : {"category", "parts", "class_names"}) {
    try {
      (void)st->config_string(key, "");
    } catch (const bpc::Error&) {
    }
    try {
      (void)st->config_strings(key);
    } catch (const bpc::Error&) {
    }
  }
  for (const auto& name : st->names()) {
    const auto& ti = st->info(name);
    (void)bpc::weights::shape_str(ti.shape);
    try {
      (void)st->floats(name);
    } catch (const bpc::Error&) {
    }
    try {
      (void)st->ints(name);
    } catch (const bpc::Error&) {
    }
  }
  (void)st->unused_names();
}
