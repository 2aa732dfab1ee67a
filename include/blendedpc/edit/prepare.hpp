#pragma once
// Input preparation for an edit (BlendedPC run_inference.py):
// the cloud in the Point-E frame, FPS to 4096 then to
// the model's N points, and the copy guidance in encode() layout.
#include <filesystem>
#include <string>
#include <vector>

#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/geometry/mesh.hpp"
#include "blendedpc/io/point_cloud.hpp"

namespace bpc::edit {

inline constexpr int kFirstFpsPoints = 4096;

enum class InputFrame {
  shapetalk_npz,  // ShapeTalk NPZ: P = (-z, x, y), no rescaling
  y_up,           // any other Y-up file: bbox-centred, scaled to radius 0.4, then P = (-z, x, y)
  z_up,           // a Z-up file (Point-E's frame): bbox-centred, scaled to radius 0.4
};
// ShapeTalk NPZ when the file is an .npz holding `pointcloud`; else by `up` ("y" | "z").
InputFrame detect_frame(const std::filesystem::path& path, const std::string& up);
std::string frame_description(InputFrame f);

struct Prepared {
  int64_t source_points = 0;
  geometry::Normalization norm;           // source frame -> normalised (before the axis map)
  InputFrame frame = InputFrame::y_up;
  io::Coords fps_coords;            // the 4096 (or all, if fewer) FPS points, Point-E frame
  std::vector<int> fps_indices;     // into the source cloud
  io::Coords model_coords;          // N points, Point-E frame (blending's index space)
  std::vector<int> model_indices;   // into the source cloud
  std::vector<int> model_in_fps;    // into fps_coords
  std::vector<float> full_guidance; // [6, N]: xyz, RGB 0 (encode() of a colourless cloud)
  // Point-E frame -> the source file's frame and scale (exact inverse).
  io::Coords to_source(const io::Coords& pointe) const;
};

// start_first / start_second: FPS start indices (upstream draws them with
// random.randrange; pass recorded ones to reproduce a run). `fixed`: use this
// normalisation instead of computing one (an earlier edit's, so a chained edit
// keeps the original frame and scale); ignored for ShapeTalk NPZ frames.
Prepared prepare_input(const io::PointCloud& cloud, InputFrame frame, int n_points, int64_t start_first,
                       int64_t start_second, const geometry::Normalization* fixed = nullptr);

// Coordinates [n, 3] as the networks' channels-first [3, n] (x row, y row, z row) at dst.
void channels_first(const io::Coords& coords, float* dst);

// The SDF model's context from a cloud (`blendedpc mesh`, the API's mesh): the input prepared as
// for an edit with FPS to n_ctx points, as model::mesh_from_cloud takes them (xyz [3, n_ctx];
// rgb [n_ctx, 3], empty when the cloud has none). Too few points is an InputError on `subject`.
struct SdfContext {
  Prepared prep;
  std::vector<float> xyz, rgb;
};
SdfContext sdf_context(const io::PointCloud& cloud, InputFrame frame, int n_ctx, const std::string& subject);

// A mesh in the model frame, moved back to the input's frame and scale. ShapeTalk's axis map
// P = (-z, x, y) is a reflection, so its inverse reverses the winding: the faces are flipped
// to keep facing outwards.
void mesh_to_source(geometry::Mesh& m, const Prepared& prep);

}  // namespace bpc::edit
