#include "blendedpc/io/zip.hpp"

#include <zlib.h>

#include <algorithm>

#include "blendedpc/core/error.hpp"
#include "parse_util.hpp"

namespace bpc::io {
namespace {

using detail::le16;
using detail::le32;
using detail::le64;

constexpr uint32_t kLocalSig = 0x04034b50, kCentralSig = 0x02014b50, kEndSig = 0x06054b50;
constexpr uint32_t kEnd64Sig = 0x06064b50, kEnd64LocSig = 0x07064b50;

// Deflate cannot expand more than 1032:1 (zlib's technical notes: a 258-byte match in
// 2 bits is the best case); a declared size beyond that is a lie and is refused before any
// allocation. The buffer grows with the output actually produced (doubling, capped at the
// declared size) and inflate stops there, so a stream longer than declared is an error.
constexpr uint64_t kMaxDeflateRatio = 1032;

std::vector<uint8_t> inflate_raw(const uint8_t* src, size_t n, size_t expected,
                                 const std::string& subject, const std::string& member) {
  // zlib's avail_* are 32-bit; npz members beyond 4 GiB are out of scope
  if (n > 0xFFFFFFFFu || expected > 0xFFFFFFFFu)
    throw InputError(subject, "member " + member + ": larger than 4 GiB is not supported");
  if (uint64_t(expected) > uint64_t(n) * kMaxDeflateRatio + 1024)
    throw InputError(subject, "member " + member + ": declares " + std::to_string(expected) +
                                  " uncompressed bytes, more than its " + std::to_string(n) +
                                  " deflate bytes can hold (corrupt archive)");
  std::vector<uint8_t> out(std::min<size_t>(expected, 4 * n + 4096));
  z_stream zs{};
  if (inflateInit2(&zs, -MAX_WBITS) != Z_OK) throw Error(subject, "zlib inflateInit failed");
  zs.next_in = const_cast<Bytef*>(src);
  zs.avail_in = uInt(n);
  int rc = Z_OK;
  while (true) {
    const size_t produced = zs.total_out;
    zs.next_out = out.data() + produced;
    zs.avail_out = uInt(out.size() - produced);
    rc = inflate(&zs, Z_FINISH);
    if (rc == Z_STREAM_END || zs.total_out < out.size() || out.size() == expected) break;
    if (rc != Z_BUF_ERROR && rc != Z_OK) break;
    out.resize(std::min(expected, out.size() * 2));  // full buffer, below the declared size: grow
  }
  const size_t produced = zs.total_out;
  inflateEnd(&zs);
  if (rc != Z_STREAM_END || produced != expected)
    throw InputError(subject, "member " + member + ": corrupt or truncated deflate data (expected " +
                                  std::to_string(expected) + " bytes)");
  return out;
}

}  // namespace

std::vector<ZipMember> read_zip(std::span<const uint8_t> bytes, const std::string& subject) {
  const size_t size = bytes.size();
  const uint8_t* b = bytes.data();
  if (size < 22) throw InputError(subject, "not a zip archive (shorter than an end-of-directory record)");
  // The end-of-central-directory record sits within the last 22 + 65535 (comment) bytes.
  size_t eocd = size_t(-1);
  const size_t lowest = size > 22 + 65535 ? size - 22 - 65535 : 0;
  for (size_t i = size - 22 + 1; i-- > lowest;)
    if (le32(b + i) == kEndSig) { eocd = i; break; }
  if (eocd == size_t(-1))
    throw InputError(subject, "not a zip archive or truncated (no end-of-central-directory record)");
  uint64_t count = le16(b + eocd + 10);
  uint64_t cd_size = le32(b + eocd + 12);
  uint64_t cd_offset = le32(b + eocd + 16);
  if ((count == 0xFFFF || cd_offset == 0xFFFFFFFFu || cd_size == 0xFFFFFFFFu) && eocd >= 20 &&
      le32(b + eocd - 20) == kEnd64LocSig) {
    const uint64_t e64 = le64(b + eocd - 20 + 8);
    if (e64 > size || size - e64 < 56 || le32(b + e64) != kEnd64Sig)
      throw InputError(subject, "zip64 end-of-central-directory record is missing or truncated");
    count = le64(b + e64 + 32);
    cd_size = le64(b + e64 + 40);
    cd_offset = le64(b + e64 + 48);
  }
  if (cd_offset > size || cd_size > size - cd_offset)
    throw InputError(subject, "central directory lies outside the file (truncated archive?)");

  std::vector<ZipMember> members;
  size_t pos = size_t(cd_offset);
  const size_t cd_end = size_t(cd_offset + cd_size);
  for (uint64_t m = 0; m < count; ++m) {
    if (cd_end - pos < 46 || le32(b + pos) != kCentralSig)
      throw InputError(subject, "central directory entry " + std::to_string(m) + " is corrupt or truncated");
    const uint16_t flags = le16(b + pos + 8);
    const uint16_t method = le16(b + pos + 10);
    const uint32_t crc = le32(b + pos + 16);
    uint64_t comp = le32(b + pos + 20);
    uint64_t uncomp = le32(b + pos + 24);
    const uint16_t name_len = le16(b + pos + 28), extra_len = le16(b + pos + 30),
                   comment_len = le16(b + pos + 32);
    uint64_t local = le32(b + pos + 42);
    if (cd_end - pos - 46 < size_t(name_len) + extra_len + comment_len)
      throw InputError(subject, "central directory entry " + std::to_string(m) + " is truncated");
    std::string name(reinterpret_cast<const char*>(b + pos + 46), name_len);
    // zip64 extended information: the 0xFFFFFFFF fields, in this order, follow in extra id 1
    const uint8_t* ex = b + pos + 46 + name_len;
    for (size_t e = 0; e + 4 <= extra_len;) {
      const uint16_t id = le16(ex + e), len = le16(ex + e + 2);
      if (e + 4 + len > extra_len) break;
      if (id == 0x0001) {
        size_t q = e + 4;
        auto take = [&](uint64_t* v) {
          if (*v == 0xFFFFFFFFu && q + 8 <= e + 4 + len) { *v = le64(ex + q); q += 8; }
        };
        take(&uncomp);
        take(&comp);
        take(&local);
      }
      e += 4 + len;
    }
    pos += 46 + size_t(name_len) + extra_len + comment_len;

    if (flags & 1) throw InputError(subject, "member " + name + ": encrypted zip members are not supported");
    if (local > size || size - local < 30 || le32(b + local) != kLocalSig)
      throw InputError(subject, "member " + name + ": local header missing (truncated archive?)");
    const size_t data = size_t(local) + 30 + le16(b + local + 26) + le16(b + local + 28);
    if (data > size || comp > size - data)
      throw InputError(subject, "member " + name + ": data runs past the end of the file (truncated: " +
                                    std::to_string(comp) + " bytes expected)");
    ZipMember zm;
    zm.name = name;
    if (method == 0) {
      if (comp != uncomp)
        throw InputError(subject, "member " + name + ": stored sizes disagree (" + std::to_string(comp) +
                                      " vs " + std::to_string(uncomp) + ")");
      zm.data.assign(b + data, b + data + comp);
    } else if (method == 8) {
      if (uncomp > (uint64_t(1) << 34))
        throw InputError(subject, "member " + name + ": implausible uncompressed size " + std::to_string(uncomp));
      zm.data = inflate_raw(b + data, size_t(comp), size_t(uncomp), subject, name);
    } else {
      throw InputError(subject, "member " + name + ": compression method " + std::to_string(method) +
                                    " is not supported (expected stored or deflate)");
    }
    const uint32_t actual = uint32_t(crc32(0L, zm.data.data(), uInt(zm.data.size())));
    if (actual != crc)
      throw InputError(subject, "member " + name + ": CRC-32 mismatch (corrupt archive)");
    members.push_back(std::move(zm));
  }
  return members;
}

std::vector<uint8_t> write_zip_stored(const std::vector<ZipMember>& members) {
  using detail::put_le16;
  using detail::put_le32;
  std::vector<uint8_t> out, cd;
  for (const auto& m : members) {
    if (m.data.size() >= 0xFFFFFFFFu || out.size() >= 0xFFFFFFFFu)
      throw Error(m.name, "zip member too large for a non-zip64 archive");
    const uint32_t crc = uint32_t(crc32(0L, m.data.data(), uInt(m.data.size())));
    const uint32_t offset = uint32_t(out.size());
    const uint32_t sz = uint32_t(m.data.size());
    // local header: version 20, no flags, stored, DOS time 1980-01-01 00:00
    put_le32(out, 0x04034b50); put_le16(out, 20); put_le16(out, 0); put_le16(out, 0);
    put_le16(out, 0); put_le16(out, 0x21);
    put_le32(out, crc); put_le32(out, sz); put_le32(out, sz);
    put_le16(out, uint16_t(m.name.size())); put_le16(out, 0);
    out.insert(out.end(), m.name.begin(), m.name.end());
    out.insert(out.end(), m.data.begin(), m.data.end());

    put_le32(cd, 0x02014b50); put_le16(cd, 0x0314 /* unix, 2.0 */); put_le16(cd, 20); put_le16(cd, 0);
    put_le16(cd, 0); put_le16(cd, 0); put_le16(cd, 0x21);
    put_le32(cd, crc); put_le32(cd, sz); put_le32(cd, sz);
    put_le16(cd, uint16_t(m.name.size())); put_le16(cd, 0); put_le16(cd, 0);
    put_le16(cd, 0); put_le16(cd, 0); put_le32(cd, 0x01800000u /* -rw------- */); put_le32(cd, offset);
    cd.insert(cd.end(), m.name.begin(), m.name.end());
  }
  const uint32_t cd_offset = uint32_t(out.size());
  out.insert(out.end(), cd.begin(), cd.end());
  put_le32(out, 0x06054b50); put_le16(out, 0); put_le16(out, 0);
  put_le16(out, uint16_t(members.size())); put_le16(out, uint16_t(members.size()));
  put_le32(out, uint32_t(cd.size())); put_le32(out, cd_offset); put_le16(out, 0);
  return out;
}

}  // namespace bpc::io
