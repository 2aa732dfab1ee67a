#pragma once
// Per-point values (masks, part labels): one integer per point, in a text file
// (whitespace-separated) or a .npy array. One reader, one meaning, for
// `edit --mask/--labels` and `metrics --mask`.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace bpc::io {

// `what` names a value in messages ("0/1 mask value", "part label"). InputError
// for a value that is not an integer (or out of the int32 range) and for an
// empty file.
std::vector<int64_t> read_point_values(const std::filesystem::path& path, const std::string& what);

}  // namespace bpc::io
