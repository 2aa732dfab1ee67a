#include "blendedpc/render/render.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "blendedpc/core/error.hpp"
#include "blendedpc/geometry/frames.hpp"

namespace bpc::render {

namespace {

struct CameraBasis {
  Eigen::Vector3f eye, right, up, forward;
  float focal = 0;  // pixels
  float cx = 0, cy = 0;
};

CameraBasis camera_basis(const Camera& c, int width, int height) {
  CameraBasis b;
  b.eye = c.eye;
  b.forward = (c.target - c.eye).normalized();
  b.right = b.forward.cross(c.up).normalized();
  b.up = b.right.cross(b.forward);
  if (!b.right.allFinite() || b.right.squaredNorm() < 0.5f)
    throw InputError("camera", "up vector is parallel to the view direction");
  constexpr float kPi = 3.14159265358979f;
  b.focal = 0.5f * float(width) / std::tan(0.5f * c.fov_deg * kPi / 180.f);
  b.cx = 0.5f * float(width);
  b.cy = 0.5f * float(height);
  return b;
}

// Light direction in camera coordinates (x right, y up, z towards the viewer):
// above-left of the camera, so tops and left faces are lit.
const Eigen::Vector3f kLight = Eigen::Vector3f(-0.4f, 0.6f, 1.0f).normalized();
constexpr float kAmbient = 0.45f;
constexpr float kDiffuse = 0.55f;

}  // namespace

Projection project(const Camera& camera, int width, int height, const Eigen::Vector3f& p) {
  const CameraBasis b = camera_basis(camera, width, height);
  const Eigen::Vector3f d = p - b.eye;
  Projection r;
  r.depth = d.dot(b.forward);
  r.u = b.cx + b.focal * d.dot(b.right) / r.depth;
  r.v = b.cy - b.focal * d.dot(b.up) / r.depth;
  return r;
}

Eigen::Vector3f blendedpc_color(const Eigen::Vector3f& p) {
  // point_e/util/rendering.py colormap: clip(p + offset, 0.001, 1), then unit length
  Eigen::Vector3f v = p + Eigen::Vector3f(0.5f, 0.5f, 0.4875f);
  for (int i = 0; i < 3; ++i) v[i] = std::clamp(v[i], 0.001f, 1.0f);
  return v / v.norm();
}

Fit fit_to_radius(const io::Coords& pts, float radius) {
  Fit f;
  if (pts.rows() == 0) return f;
  Eigen::Vector3f lo, hi;
  geometry::bounding_box(pts, &lo, &hi);
  f.centre = (0.5f * (lo + hi)).transpose();
  const float r = (pts.rowwise() - f.centre).rowwise().norm().maxCoeff();
  if (r > 0.f) f.scale = radius / r;
  return f;
}

void apply_fit(io::Coords& pts, const Fit& fit) {
  pts.rowwise() -= fit.centre;
  pts *= fit.scale;
}

Image render_point_cloud(const io::PointCloud& cloud, const RenderOptions& o) {
  if (o.width < 1 || o.height < 1 || o.width > 16384 || o.height > 16384)
    throw InputError("render", "image size " + std::to_string(o.width) + "x" + std::to_string(o.height) +
                                   " must be within 1..16384");
  if (!(o.radius > 0.f) || !std::isfinite(o.radius)) throw InputError("render", "point radius must be > 0");
  if (o.supersample < 1 || o.supersample > 8) throw InputError("render", "supersample must be within 1..8");
  if (!(o.camera.fov_deg > 0.f && o.camera.fov_deg < 180.f))
    throw InputError("render", "field of view must be within (0, 180) degrees");
  const bool rgb = o.use_rgb && cloud.has_rgb();
  if (rgb && cloud.rgb.rows() != cloud.coords.rows())
    throw InputError("render", "cloud has " + std::to_string(cloud.rgb.rows()) + " colours for " +
                                   std::to_string(cloud.coords.rows()) + " points");

  io::Coords pts = cloud.coords;
  if (o.fit_radius > 0.f) apply_fit(pts, fit_to_radius(pts, o.fit_radius));

  const int s = o.supersample;
  const int W = o.width * s, H = o.height * s;
  const CameraBasis b = camera_basis(o.camera, W, H);
  std::vector<float> zbuf(size_t(W) * H, std::numeric_limits<float>::infinity());
  std::vector<float> color(size_t(W) * H * 3, 1.0f);  // white background

  for (Eigen::Index i = 0; i < pts.rows(); ++i) {
    const Eigen::Vector3f p = pts.row(i).transpose();
    const Eigen::Vector3f d = p - b.eye;
    const float zc = d.dot(b.forward);
    if (!(zc > o.radius)) continue;  // behind or at the camera
    const float u = b.cx + b.focal * d.dot(b.right) / zc;
    const float v = b.cy - b.focal * d.dot(b.up) / zc;
    const float rp = b.focal * o.radius / zc;  // disc radius in pixels
    const Eigen::Vector3f base =
        rgb ? Eigen::Vector3f(cloud.rgb.row(i).transpose()) : blendedpc_color(p);
    const int x0 = std::max(0, int(std::floor(u - rp))), x1 = std::min(W - 1, int(std::floor(u + rp)));
    const int y0 = std::max(0, int(std::floor(v - rp))), y1 = std::min(H - 1, int(std::floor(v + rp)));
    bool painted = false;
    auto paint = [&](int x, int y, float nx, float ny, float nz) {
      const float z = zc - o.radius * nz;  // the sphere's front surface
      const size_t k = size_t(y) * W + x;
      painted = true;
      if (z >= zbuf[k]) return;
      zbuf[k] = z;
      float shade = 1.f;
      if (o.shading) shade = kAmbient + kDiffuse * std::max(0.f, nx * kLight[0] + ny * kLight[1] + nz * kLight[2]);
      for (int c = 0; c < 3; ++c) color[3 * k + c] = std::clamp(base[c] * shade, 0.f, 1.f);
    };
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const float dx = (float(x) + 0.5f - u) / rp, dy = (float(y) + 0.5f - v) / rp;
        const float q = dx * dx + dy * dy;
        if (q > 1.f) continue;
        paint(x, y, dx, -dy, std::sqrt(1.f - q));
      }
    if (!painted) {  // a disc smaller than a pixel: the pixel it falls in
      const int x = int(std::floor(u)), y = int(std::floor(v));
      if (x >= 0 && x < W && y >= 0 && y < H) paint(x, y, 0.f, 0.f, 1.f);
    }
  }

  Image out(o.width, o.height);
  const float inv = 1.f / float(s * s);
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x)
      for (int c = 0; c < 3; ++c) {
        float acc = 0.f;
        for (int sy = 0; sy < s; ++sy)
          for (int sx = 0; sx < s; ++sx) acc += color[(size_t(y * s + sy) * W + size_t(x * s + sx)) * 3 + c];
        out.pixel(x, y)[c] = uint8_t(std::lround(std::clamp(acc * inv, 0.f, 1.f) * 255.f));
      }
  return out;
}

}  // namespace bpc::render
