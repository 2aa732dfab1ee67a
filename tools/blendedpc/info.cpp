// blendedpc info FILE.safetensors: kind, config, tensors, parameter count, dtypes.
#include <cstdio>
#include <map>

#include "blendedpc/weights/safetensors.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {
struct InfoOptions {
  std::string file;
  bool tensors = false;
  bool json = false;
};

int run_info(const InfoOptions& o) {
  auto f = weights::SafeTensorsFile::open(o.file);
  std::map<std::string, std::pair<int64_t, int64_t>> by_dtype;  // dtype -> (tensors, elements)
  for (auto& n : f->names()) {
    auto& ti = f->info(n);
    auto& e = by_dtype[weights::dtype_name(ti.dtype)];
    e.first++;
    e.second += ti.numel();
  }
  if (o.json) {
    nlohmann::ordered_json j;
    j["file"] = o.file;
    j["kind"] = f->kind();
    j["config"] = f->config();
    j["tensors"] = f->names().size();
    j["parameters"] = f->parameter_count();
    nlohmann::ordered_json d = nlohmann::ordered_json::object();
    for (auto& [k, v] : by_dtype) d[k] = {{"tensors", v.first}, {"elements", v.second}};
    j["dtypes"] = d;
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("file:       %s (%llu bytes)\n", o.file.c_str(), (unsigned long long)f->file_size());
  std::printf("kind:       %s\n", f->kind().empty() ? "(none: not a blendedpc model file)" : f->kind().c_str());
  if (!f->config().empty()) std::printf("config:     %s\n", f->config().dump().c_str());
  for (auto& [k, v] : f->metadata())
    if (k != "kind" && k != "config" && k != "format")
      std::printf("metadata:   %s = %s\n", k.c_str(), v.size() > 120 ? (v.substr(0, 117) + "...").c_str() : v.c_str());
  std::printf("tensors:    %zu\n", f->names().size());
  std::printf("parameters: %lld\n", (long long)f->parameter_count());
  for (auto& [k, v] : by_dtype)
    std::printf("dtype:      %-5s %lld tensors, %lld elements\n", k.c_str(), (long long)v.first, (long long)v.second);
  if (o.tensors)
    for (auto& n : f->names()) {
      auto& ti = f->info(n);
      std::printf("  %-60s %-5s %s\n", n.c_str(), weights::dtype_name(ti.dtype), weights::shape_str(ti.shape).c_str());
    }
  return 0;
}
}  // namespace

void register_info(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<InfoOptions>();
  auto* sub = app.add_subcommand("info", "Describe a weight file: kind, config, tensors, parameter count, dtypes");
  sub->add_option("file", o->file, "A .safetensors file")->required();
  sub->add_flag("--tensors", o->tensors, "List every tensor with dtype and shape");
  sub->add_flag("--json", o->json, "Print one JSON object");
  sub->footer("Examples:\n"
              "  blendedpc info data/models/inpaint-e-chair.safetensors\n"
              "  blendedpc info --tensors --json model.safetensors\n");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] { ctx.run = [o] { return run_info(*o); }; });
}

}  // namespace bpc::cli
