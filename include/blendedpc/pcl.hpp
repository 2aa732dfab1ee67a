#pragma once
/// @file pcl.hpp
/// @brief Point Cloud Library interop (optional; header-only over blendedpc.hpp):
/// converts `pcl::PointCloud<pcl::PointXYZ | pcl::PointXYZRGB | pcl::PointXYZL>`
/// to and from blendedpc::Cloud and runs a Session edit on a PCL cloud.
///
/// @code
///   pcl::PointCloud<pcl::PointXYZ> in;                     // e.g. from pcl::io::loadPCDFile
///   blendedpc::Session session("models/");
///   blendedpc::EditRequest req;
///   req.prompt = "shorter legs";
///   req.category = "chair";
///   pcl::PointCloud<pcl::PointXYZRGB> out = blendedpc::pcl_edit(session, in, req);
/// @endcode
///
/// Colours: PCL's 8-bit r, g, b <-> blendedpc's 0..1 floats (c / 255 on the way
/// in, round(c * 255) on the way out, as the PLY reader and writer do). Labels:
/// PointXYZL's `label` <-> Cloud::labels. Only this header needs PCL: link
/// blendedpc::blendedpc and PCL's common library.
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <cstdint>
#include <type_traits>

#include "blendedpc/blendedpc.hpp"

namespace blendedpc {

/// A PCL cloud as a blendedpc::Cloud (colours for PointXYZRGB, labels for PointXYZL).
template <typename PointT>
Cloud from_pcl(const pcl::PointCloud<PointT>& in) {
  static_assert(std::is_same_v<PointT, pcl::PointXYZ> || std::is_same_v<PointT, pcl::PointXYZRGB> ||
                    std::is_same_v<PointT, pcl::PointXYZL>,
                "blendedpc::from_pcl takes pcl::PointXYZ, pcl::PointXYZRGB or pcl::PointXYZL clouds");
  Cloud c;
  c.points.reserve(in.size() * 3);
  for (const auto& p : in.points) {
    c.points.push_back(p.x);
    c.points.push_back(p.y);
    c.points.push_back(p.z);
    if constexpr (std::is_same_v<PointT, pcl::PointXYZRGB>) {
      for (uint8_t v : {p.r, p.g, p.b}) c.rgb.push_back(float(double(v) * (1.0 / 255.0)));
    }
    if constexpr (std::is_same_v<PointT, pcl::PointXYZL>) c.labels.push_back(int32_t(p.label));
  }
  return c;
}

namespace detail {
inline uint8_t to_byte(float c) { return uint8_t(std::round(std::fmin(std::fmax(c, 0.0f), 1.0f) * 255.0f)); }
}  // namespace detail

/// A blendedpc::Cloud as a PCL cloud of `PointT` (an unorganised cloud: height 1).
/// Colours absent from `in` become 0 (black); labels absent become 0.
template <typename PointT>
pcl::PointCloud<PointT> to_pcl(const Cloud& in) {
  static_assert(std::is_same_v<PointT, pcl::PointXYZ> || std::is_same_v<PointT, pcl::PointXYZRGB> ||
                    std::is_same_v<PointT, pcl::PointXYZL>,
                "blendedpc::to_pcl makes pcl::PointXYZ, pcl::PointXYZRGB or pcl::PointXYZL clouds");
  pcl::PointCloud<PointT> out;
  const size_t n = size_t(in.size());
  out.points.resize(n);
  for (size_t i = 0; i < n; ++i) {
    PointT& p = out.points[i];
    p.x = in.points[i * 3];
    p.y = in.points[i * 3 + 1];
    p.z = in.points[i * 3 + 2];
    if constexpr (std::is_same_v<PointT, pcl::PointXYZRGB>) {
      const bool has = in.rgb.size() == n * 3;
      p.r = has ? detail::to_byte(in.rgb[i * 3]) : 0;
      p.g = has ? detail::to_byte(in.rgb[i * 3 + 1]) : 0;
      p.b = has ? detail::to_byte(in.rgb[i * 3 + 2]) : 0;
      p.a = 255;
    }
    if constexpr (std::is_same_v<PointT, pcl::PointXYZL>) p.label = in.labels.size() == n ? uint32_t(in.labels[i]) : 0;
  }
  out.width = uint32_t(n);
  out.height = 1;
  out.is_dense = true;
  return out;
}

/// Edits a PCL cloud (its frame: `req.frame`) and returns the edited cloud with
/// the models' colours. `result`, when given, receives the whole EditResult
/// (the mask, the copy pass, metadata).
template <typename PointT>
pcl::PointCloud<pcl::PointXYZRGB> pcl_edit(Session& session, const pcl::PointCloud<PointT>& in,
                                           const EditRequest& req, const RunOptions& run = {},
                                           EditResult* result = nullptr) {
  EditResult r = session.edit(from_pcl(in), req, run);
  pcl::PointCloud<pcl::PointXYZRGB> out = to_pcl<pcl::PointXYZRGB>(r.output);
  if (result) *result = std::move(r);
  return out;
}

}  // namespace blendedpc
