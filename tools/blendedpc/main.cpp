// blendedpc: text-guided localized point-cloud editing (BlendedPC on Point-E).
#include <cblas.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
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

void add_common_flags(CLI::App* sub, Context& ctx) {
  sub->add_option("--threads", ctx.threads, "Worker threads (0 = all cores)");
  sub->add_flag("--quiet,-q", ctx.quiet, "No progress output");
  sub->add_option("--precision", ctx.precision, kPrecisionHelp)->check(CLI::IsMember({"fp32", "bf16"}));
}

void print_error(const std::string& msg) { std::fprintf(stderr, "blendedpc: error: %s\n", msg.c_str()); }

std::function<int()> not_built(const std::string& name, const std::string& issue) {
  return [name, issue] {
    print_error("'" + name + "' is not built yet (" + issue + ")");
    return 1;
  };
}

}  // namespace bpc::cli

int main(int argc, char** argv) {
  using namespace bpc::cli;
  CLI::App app{"blendedpc: edit 3D shapes with text (BlendedPC on Point-E, no Python)"};
  app.set_version_flag("--version", [] { return version_text(); });
  // Parse errors as every other error: "blendedpc: error: <what>" (exit 2).
  app.failure_message([](const CLI::App*, const CLI::Error& e) {
    return std::string("blendedpc: error: ") + e.what() + "\nRun with --help for more information.\n";
  });
  app.require_subcommand(1);
  Context ctx;
  app.add_option("--threads", ctx.threads, "Worker threads (0 = all cores)");
  app.add_flag("--quiet,-q", ctx.quiet, "No progress output");
  app.add_option("--precision", ctx.precision, kPrecisionHelp)->check(CLI::IsMember({"fp32", "bf16"}));
  register_edit(app, ctx);
  register_segment(app, ctx);
  register_metrics(app, ctx);
  register_eval(app, ctx);
  register_render(app, ctx);
  register_info(app, ctx);
  register_bench(app, ctx);
  register_completion(app, ctx);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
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
  } catch (const std::bad_alloc&) {
    print_error("out of memory");
    return 1;
  } catch (const std::exception& e) {
    print_error(e.what());
    return 1;
  }
}
