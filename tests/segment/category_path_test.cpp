// segment::category_named_by_path: the one category-from-path rule of
// `blendedpc edit` (segmenter categories) and `blendedpc metrics` (the 30
// ShapeTalk classes). Hand-made paths.
#include <gtest/gtest.h>

#include "blendedpc/segment/parts.hpp"

using bpc::segment::category_named_by_path;

namespace {
const std::vector<std::string> kShapeTalkLike = {"chair", "lamp", "sofa", "table", "vase"};
}

TEST(CategoryNamedByPath, FolderOrFileNameWordDecides) {
  EXPECT_EQ(category_named_by_path("/st/point_clouds/scaled_to_align_rendering/sofa/ShapeNet/ab12.npz", kShapeTalkLike), "sofa");
  EXPECT_EQ(category_named_by_path("/data/Vases/x.ply", kShapeTalkLike), "vase");  // plural folder, any case
  EXPECT_EQ(category_named_by_path("my_lamp-2.obj", kShapeTalkLike), "lamp");      // words split on non-letters
}

TEST(CategoryNamedByPath, NoneOrSeveralClassesGiveNoCategory) {
  EXPECT_EQ(category_named_by_path("/data/shape.ply", kShapeTalkLike), "");
  EXPECT_EQ(category_named_by_path("/data/armchair.ply", kShapeTalkLike), "");  // inside a word does not count
  EXPECT_EQ(category_named_by_path("/sofa/chair.ply", kShapeTalkLike), "");     // two classes: ambiguous
  EXPECT_EQ(category_named_by_path("/chair/chair_0420.npz", kShapeTalkLike), "chair");  // the same class twice
  // A class outside the list is not found, whatever the path says.
  EXPECT_EQ(category_named_by_path("/data/bed/x.ply", kShapeTalkLike), "");
}
