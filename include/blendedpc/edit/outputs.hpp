#pragma once
// Writing an edit's outputs: everything is staged in a hidden sibling folder
// and published as a whole (one rename), so an output folder never mixes two
// runs and a failed run leaves the previous outputs untouched.
//
// Files: output.ply (edited; base + upsampled points), output_<N>.ply (the base
// stage), copy.ply, masked.ply (label 1 = edited), input_<N>.ply,
// metadata.json; base_stage.safetensors when the run stopped at the base stage
// (what `blendedpc upsample --from` continues from); with npz also .npz twins,
// with render the PNGs.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "blendedpc/edit/session.hpp"

namespace bpc::edit {

struct OutputOptions {
  bool npz = false;
  bool render = false;
  int render_size = 740;
  bool overwrite = false;  // replace a folder that holds other files than an earlier edit's
  // output_mesh.ply + output_mesh.obj: Point-E's SDF model and marching cubes on the
  // edited cloud (point_e/util/pc_to_mesh.py marching_cubes_mesh), in the input's frame.
  bool mesh = false;
  int mesh_grid = 128;
  bool html = false;          // viewer.html: the interactive before/after viewer (render/viewer.hpp)
  ProgressCallback progress;  // the mesh grid's progress
};

// Checks, before any work, that `out` can be published: absent, empty, or an
// earlier blendedpc output folder (which is replaced as a whole), or anything
// with `overwrite`; its parent can be created and written. InputError naming
// the folder otherwise.
void check_output_dir(const std::filesystem::path& out, bool overwrite);

// What metadata.json records of one edit, less the creation time and the file list
// (write_edit_outputs adds those; the C++ and Python API return it with each result).
nlohmann::ordered_json edit_metadata(const PreparedShape& shape, const EditRequest& req, const EditOutcome& oc,
                                     EditSession& session);

// Writes and publishes; returns the file names written.
std::vector<std::string> write_edit_outputs(const std::filesystem::path& out, const PreparedShape& shape,
                                            const EditRequest& req, const EditOutcome& r, EditSession& session,
                                            const OutputOptions& opt);

// Publishes a staged folder over `out` (the old folder, if any, is removed only
// after the new one is in place).
void publish_folder(const std::filesystem::path& stage, const std::filesystem::path& out);
// The staging folder for `out`: a hidden sibling, unique to this process.
std::filesystem::path staging_folder(const std::filesystem::path& out);

// Point-E-style NPZ: coords [N,3] and the R, G, B channels [N] (float32, 0..1).
void write_pointe_npz(const std::filesystem::path& path, const io::PointCloud& pc);

}  // namespace bpc::edit

namespace bpc::edit {

// `blendedpc upsample --from DIR`: continues a base-stage edit folder (one
// written without upsampling) with the upsampler, with the draws the edit would
// have made had it upsampled (the same seed or noise file), so the result is
// byte-identical to an edit run with upsampling. The folder is replaced as a
// whole; returns the number of output points.
struct UpsampleFolderOptions {
  int steps = -1;        // upsampler steps (-1: the edit's requested --upsample-steps)
  std::filesystem::path noise_replay;  // the --noise file of the edit, if it used one
  bool npz = false;      // also rewrite output.npz (default: when the folder has one)
};
int upsample_edit_folder(EditSession& session, const std::filesystem::path& dir, const UpsampleFolderOptions& opt,
                         const ProgressCallback& progress = {});

}  // namespace bpc::edit
