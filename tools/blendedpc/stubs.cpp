// Subcommands whose modules are not built: registered (so --help lists them),
// they exit 1 with a message. A subcommand moves to its own file once built.
#include "cli.hpp"

namespace bpc::cli {

#define BPC_STUB(fn, name, desc, issue)                                   \
  void fn(CLI::App& app, Context& ctx) {                                  \
    auto* sub = app.add_subcommand(name, desc);                           \
    sub->allow_extras();                                                  \
    add_common_flags(sub, ctx);                                           \
    sub->callback([&ctx] { ctx.run = not_built(name, issue); });          \
  }


}  // namespace bpc::cli
