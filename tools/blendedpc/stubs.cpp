// Subcommands whose modules are not built yet. Each moves to its own file when
// its issue lands; until then it is registered (so --help lists it) and exits 1.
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
