// blendedpc: text-guided localized point-cloud editing (BlendedPC on Point-E).
#include <cstdio>
#include <cstdlib>
#include <exception>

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
  app.set_version_flag("--version", std::string("blendedpc ") + BLENDEDPC_VERSION);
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
  register_mesh(app, ctx);
  register_generate(app, ctx);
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
