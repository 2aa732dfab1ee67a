// blendedpc: text-guided localized point-cloud editing (BlendedPC on Point-E).
#include <cctype>
#include <cerrno>
#include <csignal>
#include <cblas.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>
#include <system_error>

#include "blendedpc_git.hpp"

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/progress.hpp"
#include "blendedpc/core/threads.hpp"
#include "blendedpc/nn/kernel_path.hpp"
#include "blendedpc/nn/ops.hpp"
#include "cli.hpp"

extern "C" char* openblas_get_config(void);

namespace bpc::cli {

bool Context::progress() const { return !quiet && stderr_is_tty(); }

std::vector<std::string> default_models_dirs() {
  namespace fs = std::filesystem;
  std::vector<std::string> dirs;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) dirs.push_back((exe.parent_path() / BLENDEDPC_MODELS_FROM_EXE).lexically_normal().string());
  if (const char* x = std::getenv("XDG_DATA_HOME"); x && *x == '/')
    dirs.push_back((fs::path(x) / "blendedpc/models").string());
  else if (const char* h = std::getenv("HOME"); h && *h)
    dirs.push_back((fs::path(h) / ".local/share/blendedpc/models").string());
  dirs.push_back(BLENDEDPC_SOURCE_MODELS);
  return dirs;
}

std::string models_dir(const std::string& flag) {
  if (!flag.empty()) return flag;  // --models, or $BLENDEDPC_MODELS through CLI11's envname
  const auto dirs = default_models_dirs();
  for (const auto& d : dirs) {
    std::error_code ec;
    if (std::filesystem::is_directory(d, ec)) return d;
  }
  return dirs.front();  // none exists: the error names the installed location
}

CLI::Option* add_models_option(CLI::App* sub, std::string& dest) {
  return sub->add_option("--models", dest,
                         "Models folder (default: <exe>/../share/blendedpc/models, else "
                         "$XDG_DATA_HOME/blendedpc/models, else the source tree's data/models)")
      ->envname("BLENDEDPC_MODELS");
}

std::string version_text() {
  const char* blas = openblas_get_config();
  std::string s = std::string("blendedpc ") + BLENDEDPC_VERSION + "\ncommit: " BLENDEDPC_GIT_COMMIT "\ncompiler: ";
#if defined(__clang__)
  s += "clang " __clang_version__;
#elif defined(__GNUC__)
  s += "gcc " __VERSION__;
#else
  s += "unknown";
#endif
  std::string path;
  try {
    path = bpc::nn::kernel_path_name(bpc::nn::kernel_path());
  } catch (const bpc::InputError& e) {
    path = std::string("none (") + e.what() + ")";
  }
  s += "\nkernels: " + path + " (best here: " + bpc::nn::kernel_path_name(bpc::nn::best_kernel_path()) +
       "; cpu: " + bpc::nn::cpu_features() + ")";
  s += "\nproducts: " + bpc::nn::gemm_backend();
  s += std::string("\nopenblas: ") + (blas ? blas : "unknown");
  return s;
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
  app.set_version_flag("--version", [] { return version_text(); });
  // Parse errors as every other error: "blendedpc: error: <what>" (exit 2).
  app.failure_message([](const CLI::App*, const CLI::Error& e) {
    return std::string("blendedpc: error: ") + e.what() + "\nRun with --help for more information.\n";
  });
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
  register_completion(app, ctx);
  register_mesh(app, ctx);
  register_generate(app, ctx);
  register_view(app, ctx);
  register_serve(app, ctx);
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
    bpc::nn::kernel_path();  // BLENDEDPC_KERNEL: refused here (exit 2) if unknown or not on this CPU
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
