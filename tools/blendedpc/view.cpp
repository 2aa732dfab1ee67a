// blendedpc view DIR [DIR ...] --out FILE.html [--title TEXT]
// One self-contained HTML page (render/viewer.hpp) showing edits in an orbit
// viewer: each DIR is an edit's output folder, or the parent folder of a
// multi-prompt run (one sub-folder per prompt); several edits are laid out in a
// grid.
#include <cstdio>
#include <memory>

#include "blendedpc/core/error.hpp"
#include "blendedpc/render/viewer.hpp"
#include "cli.hpp"

namespace bpc::cli {

namespace {

struct ViewCliOptions {
  std::vector<std::string> dirs;
  std::string out;
  std::string title;
};

int run_view(const ViewCliOptions& o) {
  const std::filesystem::path out = o.out;
  if (out.extension() != ".html" && out.extension() != ".htm")
    throw InputError("--out " + out.string(), "expected an .html file");
  render::ViewerOptions vo;
  render::find_three_js(vo);  // before reading the clouds: a missing libjs-three is said first
  std::vector<render::EditView> edits;
  for (const auto& d : o.dirs)
    for (const auto& f : render::edit_folders(d)) edits.push_back(render::load_edit_folder(f));
  if (!o.title.empty()) vo.title = o.title;
  else if (edits.size() == 1) vo.title = "blendedpc: " + edits[0].name;
  else vo.title = "blendedpc: " + std::to_string(edits.size()) + " edits";
  render::write_viewer_html(out, edits, vo);
  std::printf("wrote: %s (%zu edit%s)\n", out.string().c_str(), edits.size(), edits.size() == 1 ? "" : "s");
  return 0;
}

}  // namespace

void register_view(CLI::App& app, Context& ctx) {
  auto o = std::make_shared<ViewCliOptions>();
  auto* sub = app.add_subcommand("view", "Write an HTML page that shows edits as point clouds in an orbit viewer");
  sub->add_option("dirs", o->dirs, "Edit output folders, or a multi-prompt run's parent folder")->required();
  sub->add_option("--out", o->out, "Output HTML file (self-contained: opens with no network)")->required();
  sub->add_option("--title", o->title, "Page title (default: the edit folder's name)");
  add_common_flags(sub, ctx);
  sub->callback([&ctx, o] { ctx.run = [o] { return run_view(*o); }; });
}

}  // namespace bpc::cli
