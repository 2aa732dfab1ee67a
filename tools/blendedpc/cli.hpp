#pragma once
// Shared pieces of the blendedpc CLI. One subcommand per file; each file
// defines register_<name>(app, ctx), which adds its CLI11 subcommand and sets
// ctx.run to the function that executes it.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace bpc::cli {

struct Context {
  int threads = 0;      // --threads (0 = all cores)
  bool quiet = false;   // --quiet
  std::string precision = "fp32";  // --precision fp32 | bf16
  std::function<int()> run;  // set by the chosen subcommand
  bool progress() const;     // show progress (terminal, not --quiet)
};

// The models directory: --models DIR, else $BLENDEDPC_MODELS (both in `flag`,
// see add_models_option), else the first that exists of
// <exe>/../share/blendedpc/models, $XDG_DATA_HOME/blendedpc/models
// (~/.local/share/...), the source tree's data/models.
std::string models_dir(const std::string& flag);
std::vector<std::string> default_models_dirs();
// Adds --models DIR (environment BLENDEDPC_MODELS) to a subcommand.
CLI::Option* add_models_option(CLI::App* sub, std::string& dest);

// Adds the global flags (--threads, --quiet, --precision) to a subcommand too, so they may
// follow the subcommand name.
void add_common_flags(CLI::App* sub, Context& ctx);

// Prints "blendedpc: error: <msg>" to stderr.
void print_error(const std::string& msg);

void register_edit(CLI::App& app, Context& ctx);
void register_segment(CLI::App& app, Context& ctx);
void register_metrics(CLI::App& app, Context& ctx);
void register_eval(CLI::App& app, Context& ctx);
void register_render(CLI::App& app, Context& ctx);
void register_info(CLI::App& app, Context& ctx);
void register_bench(CLI::App& app, Context& ctx);
void register_upsample(CLI::App& app, Context& ctx);
void register_completion(CLI::App& app, Context& ctx);
void register_mesh(CLI::App& app, Context& ctx);
void register_generate(CLI::App& app, Context& ctx);
void register_view(CLI::App& app, Context& ctx);
void register_serve(CLI::App& app, Context& ctx);

}  // namespace bpc::cli
