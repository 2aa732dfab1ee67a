#pragma once
// The edit viewer: one self-contained HTML page (no network) that shows an
// edit's input, copy pass, masked part and output as point clouds in an orbit
// viewer (three.js from Debian's libjs-three, inlined at run time): rotate,
// zoom, a before/after toggle and a slider that morphs the input into the
// output, the edited part highlighted on demand, point size, and the prompt,
// category, part, t_r and timings of each edit; several edits side by side in
// a grid, all seen from one shared camera.
//
// Frames: clouds are given in the frame their files use (an edit folder's
// PLYs are in the input's frame, metadata "frame" says its up axis). The page
// gets them in the Point-E frame (z up), centred and scaled by the input's fit
// to radius 0.4, and coloured with BlendedPC's position colormap, so that its
// first view matches render_point_cloud's static camera.
//
// Morph: the model's points keep their index through an edit (BlendedPC
// inpaints in place), so output point i < N moves from input point i; an
// upsampled point beyond N moves from the input point of its nearest base
// output point. Highlighting uses masked.ply's `label` (1 = edited) the same way.
//
// The page opens on the edit's "after" view; a URL fragment picks another
// (#show=before, #show=copy, #show=masked, #show=parts).
#include <filesystem>
#include <string>
#include <vector>

#include "blendedpc/io/point_cloud.hpp"

namespace bpc::render {

struct EditView {
  std::string name;            // shown under the cell (e.g. the folder name)
  std::string metadata_json;   // metadata.json's text ("" = none); prompt, category, part, t_r, seconds...
  std::string up = "y";        // up axis of the clouds' frame: "y" (the input's, most files) or "z" (Point-E)
  io::PointCloud input;        // the model's N input points (input_<N>.ply); required
  io::PointCloud copy;         // the copy pass (copy.ply); 0 points = none
  io::PointCloud output;       // the edit (output.ply); required
  std::vector<int32_t> edited; // per input point: 1 = in the edited part (masked.ply's label); empty = unknown
  // Optional part labels per input point (a segmentation) and their names: the
  // page gets a "parts" view colouring each part, with a legend.
  std::vector<int32_t> part_labels;
  std::vector<std::string> part_names;
};

// Reads an edit's output folder: input_<N>.ply, copy.ply (optional), masked.ply
// (optional, its labels), output.ply, metadata.json (optional; its "frame" gives
// the up axis). Throws InputError naming the folder or file that is wrong.
EditView load_edit_folder(const std::filesystem::path& dir);

// The edit folders a path names: the folder itself when it holds output.ply,
// else its sub-folders that do (a multi-prompt run's parent), sorted by name.
// Throws InputError when there are none.
std::vector<std::filesystem::path> edit_folders(const std::filesystem::path& dir);

struct ViewerOptions {
  std::string title = "blendedpc edit";
  // Where three.min.js and examples/js/controls/OrbitControls.js are;
  // "" = $BLENDEDPC_THREE_JS_DIR, else /usr/share/javascript/three (libjs-three).
  std::filesystem::path three_dir;
};

// The folder holding three.js; throws InputError (exit 2) naming the missing file
// and how to install it when libjs-three is absent.
std::filesystem::path find_three_js(const ViewerOptions& options = {});

// The page as a string / written atomically to `out`.
std::string viewer_html(const std::vector<EditView>& edits, const ViewerOptions& options = {});
void write_viewer_html(const std::filesystem::path& out, const std::vector<EditView>& edits,
                       const ViewerOptions& options = {});
// Convenience: every edit folder under each path (edit_folders), one cell each.
void write_viewer_html_from_folders(const std::filesystem::path& out, const std::vector<std::filesystem::path>& dirs,
                                    const ViewerOptions& options = {});

}  // namespace bpc::render
