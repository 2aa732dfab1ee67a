#pragma once
// Minimal zip archives, enough for .npz: read stored and deflated members (zip64 sizes
// included), write stored members with CRC-32 (zlib).
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace bpc::io {

struct ZipMember {
  std::string name;
  std::vector<uint8_t> data;
};

// Reads every member of an archive held in memory; checks each CRC-32.
// Throws InputError(subject, ...) on a truncated or corrupt archive.
std::vector<ZipMember> read_zip(std::span<const uint8_t> bytes, const std::string& subject);

// An uncompressed archive of the members, in order.
std::vector<uint8_t> write_zip_stored(const std::vector<ZipMember>& members);

}  // namespace bpc::io
