// blendedpc: text-guided localized point-cloud editing (BlendedPC on Point-E).
#include <cctype>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/progress.hpp"
#include "blendedpc/core/threads.hpp"
#include "blendedpc/nn/ops.hpp"
#include "cli.hpp"

namespace bpc::cli {

bool Context::progress() const { return !quiet && stderr_is_tty(); }

std::string models_dir(const std::string& flag) {
  if (!flag.empty()) return flag;
  if (const char* e = std::getenv("BLENDEDPC_MODELS"); e && *e) return e;
  return BLENDEDPC_DATA_DIR "/models";
}

namespace {
const char* kPrecisionHelp =
    "Transformer products: fp32 (full fidelity) or bf16 (bfloat16 operands, fp32 accumulation; "
    "AVX512-BF16 CPUs, else fp32)";
}

int max_threads() {
  const int hw = int(std::thread::hardware_concurrency());
  return 4 * (hw > 0 ? hw : 1);
}

void add_threads_option(CLI::App* app, Context& ctx) {
  app->add_option("--threads", ctx.threads, "Worker threads (0 = all cores; at most 4 x the cores)")
      ->check(CLI::Range(0, max_threads()));
}

void add_common_flags(CLI::App* sub, Context& ctx) {
  add_threads_option(sub, ctx);
  sub->add_flag("--quiet,-q", ctx.quiet, "No progress output");
  sub->add_option("--precision", ctx.precision, kPrecisionHelp)->check(CLI::IsMember({"fp32", "bf16"}));
}

void print_error(const std::string& msg) { std::fprintf(stderr, "blendedpc: error: %s\n", msg.c_str()); }

}  // namespace bpc::cli

int main(int argc, char** argv) {
  using namespace bpc::cli;
  // With a file-size limit (ulimit -f), a write past it fails with EFBIG and a
  // message instead of killing the process.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{"blendedpc: edit 3D shapes with text (BlendedPC on Point-E, no Python)"};
  app.set_version_flag("--version", std::string("blendedpc ") + BLENDEDPC_VERSION);
  app.require_subcommand(1);
  Context ctx;
  add_threads_option(&app, ctx);
  app.add_flag("--quiet,-q", ctx.quiet, "No progress output");
  app.add_option("--precision", ctx.precision, kPrecisionHelp)->check(CLI::IsMember({"fp32", "bf16"}));
  register_edit(app, ctx);
  register_segment(app, ctx);
  register_metrics(app, ctx);
  register_eval(app, ctx);
  register_render(app, ctx);
  register_info(app, ctx);
  register_bench(app, ctx);
  register_upsample(app, ctx);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Usage errors in the project's form; CLI11's own text is the "what".
    print_error(std::string(e.what()) + " (see blendedpc --help)");
    return 2;
  }
  try {
    bpc::set_num_threads(ctx.threads);
    bpc::nn::set_precision(ctx.precision == "bf16" ? bpc::nn::Precision::BF16 : bpc::nn::Precision::F32);
    if (!ctx.run) {
      print_error("no subcommand");
      return 2;
    }
    return ctx.run();
  } catch (const bpc::InputError& e) {
    print_error(e.what());
    return 2;
  } catch (const std::filesystem::filesystem_error& e) {
    // A path the user named that cannot be used (a file where a folder is expected,
    // permissions, a read-only file system) is bad usage; other failures are runtime ones.
    const int code = e.code().value();
    std::string path = e.path1().string();
    std::string what = e.code().message();
    if (!what.empty()) what[0] = char(std::tolower(static_cast<unsigned char>(what[0])));
    print_error((path.empty() ? std::string() : path + ": ") + "cannot use this path: " + what);
    const bool runtime = code == ENOSPC || code == EIO || code == EDQUOT || code == EFBIG || code == ENOMEM;
    return runtime ? 1 : 2;
  } catch (const nlohmann::json::exception& e) {
    // A JSON value of the wrong type in a file the user gave (a model's config, a
    // results file): the loaders check the keys they know; this catches the rest.
    std::string what = e.what();
    if (const size_t b = what.find("] "); what.rfind("[json.exception.", 0) == 0 && b != std::string::npos)
      what = what.substr(b + 2);
    print_error("a JSON value in an input file has the wrong type or is missing (" + what + ")");
    return 2;
  } catch (const std::bad_alloc&) {
    print_error("out of memory");
    return 1;
  } catch (const std::exception& e) {
    print_error(e.what());
    return 1;
  }
}
