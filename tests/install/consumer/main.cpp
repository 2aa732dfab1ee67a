// Uses a few installed modules: core (sha256), nn (a product on the kernel
// path in effect), io (a cloud).
#include <cstdio>

#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/io/point_cloud.hpp"
#include "blendedpc/nn/kernel_path.hpp"
#include "blendedpc/nn/ops.hpp"

int main() {
  std::printf("sha256(abc) %s\n", bpc::sha256_bytes("abc", 3).c_str());
  const float a[4] = {1, 2, 3, 4}, b[4] = {5, 6, 7, 8};
  float c[4] = {0, 0, 0, 0};
  bpc::nn::gemm(false, false, 2, 2, 2, 1.f, a, 2, b, 2, 0.f, c, 2);
  std::printf("kernels %s, product %g %g %g %g\n", bpc::nn::kernel_path_name(bpc::nn::kernel_path()), c[0], c[1], c[2],
              c[3]);
  bpc::io::PointCloud pc;
  pc.coords.resize(1, 3);
  pc.coords << 0.f, 1.f, 2.f;
  bpc::io::validate(pc, "consumer");
  return c[0] == 19.f && c[3] == 50.f ? 0 : 1;
}
