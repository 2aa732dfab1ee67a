#pragma once
// Per-point integer values in a text file (edit/metrics --mask, --labels): whitespace-
// separated numbers, one per point, any line layout. Each must be a finite whole number
// inside [min, max] (checked in double, before any integer conversion); strtod spellings
// are accepted ("1", "1.0", "1e0"), so files written with %g or numpy.savetxt read too.
// Errors are InputErrors naming the file, the line and the token.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace bpc::io {

struct PointValueRange {
  int64_t min = INT32_MIN;
  int64_t max = INT32_MAX;
};

// `what` names one value in messages ("mask value", "part label").
std::vector<int64_t> parse_point_ints(std::string_view text, const std::string& subject, const std::string& what,
                                      PointValueRange range = {});
// The file (a regular file, read whole) through parse_point_ints; at least one value.
// A .npy file is read as a numeric array with the same rule per element.
std::vector<int64_t> read_point_ints(const std::filesystem::path& path, const std::string& what,
                                     PointValueRange range = {});

// The 0/1 part mask of `edit --mask` and `metrics --mask`: one value per point of the
// cloud it comes with, 1 = in the edited part, 0 = kept (read_point_ints with range 0..1,
// so "2" or "-1" is an InputError naming the file and the value).
std::vector<uint8_t> read_point_mask(const std::filesystem::path& path);

}  // namespace bpc::io
