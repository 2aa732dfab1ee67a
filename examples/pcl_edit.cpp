// The PCL interop (blendedpc/pcl.hpp): read a cloud with PCL, edit it, save the
// edited cloud as a binary PCD with colours.
//   pcl_edit MODELS_DIR IN.pcd|IN.ply OUT.pcd [PROMPT] [CATEGORY] [PART] [STEPS T_R]
#include <pcl/io/auto_io.h>
#include <pcl/io/pcd_io.h>

#include <cstdio>
#include <string>

#include "blendedpc/pcl.hpp"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s MODELS_DIR IN.pcd OUT.pcd [PROMPT] [CATEGORY] [PART] [STEPS T_R]\n", argv[0]);
    return 2;
  }
  pcl::PointCloud<pcl::PointXYZ> in;
  if (pcl::io::load(argv[2], in) != 0 || in.empty()) {
    std::fprintf(stderr, "pcl_edit: error: %s: PCL cannot read it as a point cloud\n", argv[2]);
    return 2;
  }
  try {
    blendedpc::Session session(argv[1]);
    blendedpc::EditRequest req;
    req.prompt = argc > 4 ? argv[4] : "shorter legs";
    req.category = argc > 5 ? argv[5] : "chair";
    if (argc > 6) req.parts = {argv[6]};
    if (argc > 8) req.steps = req.upsample_steps = std::stoi(argv[7]), req.t_r = std::stoi(argv[8]);
    pcl::PointCloud<pcl::PointXYZRGB> out = blendedpc::pcl_edit(session, in, req);
    pcl::io::savePCDFileBinary(argv[3], out);
    std::printf("edited: %zu points -> %zu points in %s\n", in.size(), out.size(), argv[3]);
    return 0;
  } catch (const blendedpc::InputError& e) {
    std::fprintf(stderr, "pcl_edit: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pcl_edit: error: %s\n", e.what());
    return 1;
  }
}
