// Input preparation of the sampler fixture (BlendedPC run_inference.py, its first two steps): the ShapeTalk
// npz loaded and mapped to the Point-E frame, then farthest-point sampled twice with the
// recorded start indices. Sizes, uid and indices all come from the fixture files.
#include <fstream>
#include <nlohmann/json.hpp>

#include "blendedpc/geometry/fps.hpp"
#include "blendedpc/geometry/frames.hpp"
#include "blendedpc/io/npy.hpp"
#include "blendedpc/weights/safetensors.hpp"
#include "testing/testing.hpp"

namespace fs = std::filesystem;
namespace geometry = bpc::geometry;
namespace io = bpc::io;
namespace weights = bpc::weights;

namespace {

struct SamplerInput {
  std::shared_ptr<weights::SafeTensorsFile> file;
  io::PointCloud shapetalk;  // as read from the npz (ShapeTalk frame)
};

SamplerInput load_sampler_input() {
  const fs::path dir = bpc::testing::fixtures_dir();
  nlohmann::json fixture;
  std::ifstream(dir / "sampler" / "fixture.json") >> fixture;
  const std::string uid = fixture.at("config").at("shape").at("uid").get<std::string>();
  SamplerInput in;
  in.file = weights::SafeTensorsFile::open(dir / "sampler" / "sampler.safetensors");
  in.shapetalk = io::read_npz(dir / "shapetalk" / (uid + ".npz"));
  return in;
}

}  // namespace

TEST(FpsOracle, ShapeTalkAxisMapMatchesLoadShapetalkExactly) {
  BPC_REQUIRE_DIR(bpc::testing::fixtures_dir() / "sampler");
  const SamplerInput in = load_sampler_input();
  const auto ref = in.file->floats("input.shapetalk_coords_loaded");
  ASSERT_EQ(ref.shape.size(), 2u);
  ASSERT_EQ(ref.dim(0), in.shapetalk.size());
  ASSERT_EQ(ref.dim(1), 3);
  const io::Coords pointe = geometry::shapetalk_to_pointe(in.shapetalk.coords);
  BPC_EXPECT_CLOSE("shapetalk_coords_loaded", pointe.data(), ref.data, size_t(ref.numel()), 0.0);
  // and the inverse gives the file back bit for bit
  const io::Coords back = geometry::pointe_to_shapetalk(pointe);
  EXPECT_TRUE((back.array() == in.shapetalk.coords.array()).all());
}

TEST(FpsOracle, ReproducesBothRecordedSamplingsIndexForIndex) {
  BPC_REQUIRE_DIR(bpc::testing::fixtures_dir() / "sampler");
  const SamplerInput in = load_sampler_input();
  const io::Coords pointe = geometry::shapetalk_to_pointe(in.shapetalk.coords);

  const std::vector<int64_t> ref_first = in.file->ints("input.fps4096_indices");
  const std::vector<int64_t> ref_second = in.file->ints("input.fps1024_indices");
  ASSERT_FALSE(ref_first.empty());
  ASSERT_FALSE(ref_second.empty());

  const std::vector<int> first = geometry::farthest_point_sample(pointe, int(ref_first.size()), ref_first[0]);
  ASSERT_EQ(first.size(), ref_first.size());
  size_t mismatches = 0, first_bad = first.size();
  for (size_t i = 0; i < first.size(); ++i)
    if (first[i] != ref_first[i]) { ++mismatches; first_bad = std::min(first_bad, i); }
  std::printf("[ error ] fps%zu: %zu of %zu indices differ\n", ref_first.size(), mismatches, first.size());
  EXPECT_EQ(mismatches, 0u) << "first difference at pick " << first_bad;

  io::PointCloud cloud;
  cloud.coords = pointe;
  const io::Coords sub = io::subsample(cloud, first).coords;
  const std::vector<int> second = geometry::farthest_point_sample(sub, int(ref_second.size()), ref_second[0]);
  ASSERT_EQ(second.size(), ref_second.size());
  mismatches = 0;
  for (size_t i = 0; i < second.size(); ++i) mismatches += second[i] != ref_second[i];
  std::printf("[ error ] fps%zu: %zu of %zu indices differ\n", ref_second.size(), mismatches, second.size());
  EXPECT_EQ(mismatches, 0u);

  // the resulting cloud is the fixture's input.coords1024
  if (in.file->has("input.coords1024")) {
    const auto ref = in.file->floats("input.coords1024");
    const io::Coords c = io::subsample(io::PointCloud{sub, {}, {}, {}}, second).coords;
    ASSERT_EQ(ref.numel(), c.size());
    BPC_EXPECT_CLOSE("coords1024", c.data(), ref.data, size_t(ref.numel()), 0.0);
  }
}
