#pragma once
// Coordinate frames and normalisation.
// ShapeTalk files are Y-up (ShapeNet axes); Point-E works Z-up. BlendedPC's
// PointCloud.load_shapetalk maps P = (-z_s, x_s, y_s); the inverse (used before part
// segmentation and metrics) is S = (P_y, P_z, -P_x).
// Normalization records a centring and scaling so a result can be mapped back to the
// input's frame: normalized = (p - center) * scale, original = normalized / scale + center.
#include <Eigen/Core>

#include "blendedpc/geometry/coords.hpp"

namespace bpc::geometry {

Coords shapetalk_to_pointe(const Coords& shapetalk);
Coords pointe_to_shapetalk(const Coords& pointe);

// ShapeTalk's radius: the scale every non-ShapeTalk input is brought to
// (ShapeTalk clouds lie in a sphere of radius ~0.37-0.42).
inline constexpr float kShapeTalkRadius = 0.4f;

enum class Centering { Mean, BoundingBox };

struct Normalization {
  Eigen::Vector3f center = Eigen::Vector3f::Zero();
  float scale = 1.0f;

  Coords apply(const Coords& p) const;     // (p - center) * scale
  Coords invert(const Coords& q) const;    // q / scale + center
};

// Coordinates whose normalisation is supported: |x| <= kMaxExtent and, unless every point
// is the same, a largest distance from the centre >= kMinExtent (so that the scale and its
// inverse are normal floats with room to spare).
constexpr double kMaxExtent = 1e30;
constexpr double kMinExtent = 1e-30;

// Centre (by mean or bbox centre) and scale so the largest norm is 1 (unit sphere), as
// BlendedPC does before PointNet (mean, max L2 norm), computed in double. A cloud of one
// repeated point keeps scale 1. Throws InputError when coords is empty or outside the
// extents above ("coordinates up to 1e+37 overflow ...; rescale the input").
Normalization unit_sphere_normalization(const Coords& coords, Centering centering = Centering::Mean);

// Bounding box of the coords (min per axis, max per axis).
void bounding_box(const Coords& coords, Eigen::Vector3f* min, Eigen::Vector3f* max);

}  // namespace bpc::geometry
