// blendedpc serve [--port 8080] [--host 127.0.0.1] [--models DIR] [--shapes DIR] [--work-dir DIR]
// A local web app for editing shapes (serve/server.hpp), on one editing
// backend whose models stay loaded. Stops on Ctrl-C (SIGINT) or SIGTERM.
#include <csignal>
#include <cstdio>
#include <memory>
#include <thread>

#include "blendedpc/core/error.hpp"
#include "cli.hpp"
#ifdef BLENDEDPC_HAVE_SERVE
#include "blendedpc/serve/server.hpp"
#endif

namespace bpc::cli {

namespace {

struct ServeCliOptions {
  std::string host = "127.0.0.1";
  int port = 8080;
  std::string models, shapes, work_dir;
  double max_upload_mb = 64;
  int queue = 8;
};

#ifdef BLENDEDPC_HAVE_SERVE
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

int run_serve(const ServeCliOptions& o, const Context& ctx) {
  if (!(o.max_upload_mb > 0 && o.max_upload_mb <= 4096)) throw InputError("--max-upload-mb", "must be within (0, 4096]");
  serve::ServerOptions so;
  so.host = o.host;
  so.port = o.port;
  so.shapes_dir = o.shapes;
  so.work_dir = o.work_dir;
  so.max_upload_bytes = std::size_t(o.max_upload_mb * 1024 * 1024);
  so.max_queue = o.queue;
  so.quiet = ctx.quiet;
  if (!o.shapes.empty() && !std::filesystem::is_directory(o.shapes)) throw InputError("--shapes " + o.shapes, "not a folder");
  serve::Server server(so, serve::make_session_backend(models_dir(o.models)));
  server.bind();
  std::printf("blendedpc serve: %s (Ctrl-C stops)\n", server.url().c_str());
  std::fflush(stdout);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::thread watcher([&] {  // signal handlers may only set a flag; stopping happens here
    while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    server.stop();
  });
  server.serve();
  g_stop = 1;
  watcher.join();
  return 0;
}
#endif

}  // namespace

void register_serve(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<ServeCliOptions>();
  auto* sub = app.add_subcommand("serve", "Local web app: upload a shape, type a prompt, watch the edit, download it");
  sub->add_option("--port", o->port, "TCP port (0 = any free port)")->check(CLI::Range(0, 65535))->capture_default_str();
  sub->add_option("--host", o->host, "Address to listen on (127.0.0.1 = this machine only)")->capture_default_str();
  sub->add_option("--models", o->models, "Models folder (default $BLENDEDPC_MODELS, else data/models)");
  sub->add_option("--shapes", o->shapes, "Folder of shapes the page offers to pick");
  sub->add_option("--work-dir", o->work_dir, "Where uploads and outputs are kept (default: a temporary folder, removed at exit)");
  sub->add_option("--max-upload-mb", o->max_upload_mb, "Largest upload in MiB")->capture_default_str();
  sub->add_option("--queue", o->queue, "Edits that may wait while one runs")->check(CLI::Range(1, 1000))->capture_default_str();
  add_common_flags(sub, ctx);
#ifdef BLENDEDPC_HAVE_SERVE
  sub->callback([&ctx, o] { ctx.run = [&ctx, o] { return run_serve(*o, ctx); }; });
#else
  sub->callback([&ctx] {
    ctx.run = [] {
      print_error("'serve' is not built: cpp-httplib was not found at configure time (apt-get install libcpp-httplib-dev)");
      return 1;
    };
  });
#endif
}

}  // namespace bpc::cli
