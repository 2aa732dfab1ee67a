// ChangeIt3D's evaluation protocol as eval applies it: the point subsample of
// evaluate_change_it_3d.py and the --sub_sample_dataset row sample. The expected
// indices were printed by numpy 1.24 / pandas 1.5 themselves:
//   np.random.seed(2022); np.random.choice(16384, 2048, replace=False)
//   np.random.seed(2022); np.random.choice(1000, 2048, replace=True)
//   np.random.seed(2022); pd.DataFrame({'x': range(52)}).sample(10).x
#include <gtest/gtest.h>

#include <numeric>

#include "blendedpc/eval/eval.hpp"
#include "blendedpc/eval/row_metrics.hpp"

using namespace bpc::eval;

TEST(ChangeIt3dProtocol, SourceSubsampleIsNumpysChoiceSeeded2022) {
  const auto s = changeit3d_subsample(16384, 16384);
  ASSERT_EQ(s.source.size(), 2048u);
  const std::vector<int64_t> head = {13951, 2287, 3787, 10852, 11605, 6598}, tail = {2926, 949, 10642};
  EXPECT_EQ(std::vector<int64_t>(s.source.begin(), s.source.begin() + 6), head);
  EXPECT_EQ(std::vector<int64_t>(s.source.end() - 3, s.source.end()), tail);
  // Reseeded before every call: the edited cloud of the same size gets the same indices.
  EXPECT_EQ(s.edited, s.source);
}

TEST(ChangeIt3dProtocol, AnEditOf2048PointsIsTakenAsItIs) {
  const auto s = changeit3d_subsample(16384, 2048);
  std::vector<int64_t> identity(2048);
  std::iota(identity.begin(), identity.end(), int64_t{0});
  EXPECT_EQ(s.edited, identity);
  EXPECT_EQ(s.source[0], 13951);
}

TEST(ChangeIt3dProtocol, FewerPointsThan2048AreDrawnWithReplacement) {
  const auto s = changeit3d_subsample(1000, 1000);
  ASSERT_EQ(s.source.size(), 2048u);
  const std::vector<int64_t> head = {893, 220, 173, 624, 689, 240}, tail = {197, 319, 923};
  EXPECT_EQ(std::vector<int64_t>(s.source.begin(), s.source.begin() + 6), head);
  EXPECT_EQ(std::vector<int64_t>(s.source.end() - 3, s.source.end()), tail);
}

TEST(RowSample, IsPandasSampleAfterNumpySeed) {
  EXPECT_EQ(sample_row_positions(52, 10, 2022), (std::vector<int64_t>{51, 38, 43, 3, 9, 6, 35, 42, 7, 50}));
  // More than there are: every row once.
  auto all = sample_row_positions(5, 9, 1);
  std::sort(all.begin(), all.end());
  EXPECT_EQ(all, (std::vector<int64_t>{0, 1, 2, 3, 4}));
  EXPECT_TRUE(sample_row_positions(0, 3, 1).empty());
}

TEST(MetricProtocol, EveryColumnNamesItsProtocol) {
  for (const auto& m : metric_names()) {
    const std::string p = metric_protocol(m);
    const bool c3d = m.find("changeit3d") != std::string::npos;
    EXPECT_EQ(p.rfind(c3d ? "ChangeIt3D" : "BlendedPC", 0), 0u) << m << ": " << p;
  }
  EXPECT_THROW(parse_subsample("random"), std::exception);
  EXPECT_EQ(parse_subsample("changeit3d"), Subsample::changeit3d);
}
