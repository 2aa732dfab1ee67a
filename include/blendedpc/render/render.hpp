#pragma once
// A deterministic point-splatting renderer for previews and the CLIP metrics.
//
// Inputs:  a PointCloud in the Point-E frame (Z up; ShapeTalk's Y-up clouds
//          are mapped with geometry::shapetalk_to_pointe first), at ShapeTalk's
//          scale (radius ~0.4), optional RGB in 0..1.
// Outputs: an RGB Image, white background.
//
// Camera: BlendedPC's mitsuba scene (point_e/util/rendering.py): a pinhole at (1.7, 1.7, 1.7) looking at the origin,
// up +z, field of view 25 degrees across the image width (mitsuba's default
// fov_axis "x"), 740 x 740. Camera space: right = normalize(forward x up),
// cam_up = right x forward; a point p projects to
//   u = W/2 + f x_c / z_c,  v = H/2 - f y_c / z_c,  f = (W/2) / tan(fov/2),
// in pixel units with pixel (i, j) covering [j, j+1) x [i, i+1), so its
// centre is (j + 0.5, i + 0.5). The origin lands on (W/2, H/2).
//
// Each point is a sphere of world radius `radius` (BlendedPC: 0.015), drawn
// as a screen-space disc of radius f * radius / z_c pixels, z-buffered on the
// sphere's front surface (so nearer points win where discs overlap); with
// `shading`, Lambert shading from a light above-left of the camera plus
// ambient. A point whose disc covers no pixel centre still paints the pixel
// it falls in. With supersample = s > 1 the image is drawn at s x the size
// and box-filtered down (anti-aliasing).
//
// Colour without RGB (or with use_rgb off): BlendedPC's colormap,
// normalize(clip(p + (0.5, 0.5, 0.4875), 0.001, 1)) per point (Point-E frame
// coordinates). The official renders always use it: the models' RGB output is
// ~0 for ShapeTalk's colourless clouds, so a cloud's own RGB renders black.
//
// Determinism: one thread, fixed point order; the same cloud and options give
// the same bytes on every run.
#include <Eigen/Core>

#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/render/image.hpp"

namespace bpc::render {

struct Camera {
  Eigen::Vector3f eye{1.7f, 1.7f, 1.7f};
  Eigen::Vector3f target{0.f, 0.f, 0.f};
  Eigen::Vector3f up{0.f, 0.f, 1.f};
  float fov_deg = 25.f;  // horizontal
};

struct RenderOptions {
  int width = 740;
  int height = 740;
  Camera camera;
  float radius = 0.015f;    // sphere radius in world units
  bool shading = true;
  int supersample = 2;      // 1 = no anti-aliasing
  float fit_radius = 0.f;   // > 0: first centre the cloud (bounding box) and scale it to this radius
  bool use_rgb = true;      // false: BlendedPC's colormap even for a cloud with RGB (as the official renders)
};

// The centring and scaling of RenderOptions::fit_radius: the bounding-box
// centre goes to the origin, then everything is scaled so that the farthest
// point lies at `radius` (scale 1 for an empty or single-point cloud).
struct Fit {
  Eigen::RowVector3f centre = Eigen::RowVector3f::Zero();
  float scale = 1.f;
};
Fit fit_to_radius(const io::Coords& pts, float radius);
void apply_fit(io::Coords& pts, const Fit& fit);

// Where a world point lands: pixel coordinates (u right, v down) and depth
// along the view direction (z_c > 0 in front of the camera).
struct Projection {
  float u = 0, v = 0, depth = 0;
};
Projection project(const Camera& camera, int width, int height, const Eigen::Vector3f& p);

// BlendedPC's per-point colour (see above), in 0..1.
Eigen::Vector3f blendedpc_color(const Eigen::Vector3f& p);

// Renders the cloud (Point-E frame). Throws InputError for a size < 1 or
// > 16384, a non-positive radius or supersample outside 1..8.
Image render_point_cloud(const io::PointCloud& cloud, const RenderOptions& options = {});

}  // namespace bpc::render
