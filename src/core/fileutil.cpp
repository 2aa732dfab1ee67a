#include "blendedpc/core/fileutil.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>

#include <array>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "blendedpc/core/error.hpp"

namespace bpc {
namespace fs = std::filesystem;

namespace {

std::string kind_of(mode_t m) {
  if (S_ISDIR(m)) return "is a directory, expected a file";
  if (S_ISFIFO(m)) return "is a FIFO (named pipe), expected a regular file";
  if (S_ISCHR(m) || S_ISBLK(m)) return "is a device, expected a regular file";
  if (S_ISSOCK(m)) return "is a socket, expected a regular file";
  return "is not a regular file";
}

std::string plain_strerror(int err) {
  std::string s = std::strerror(err);
  if (!s.empty()) s[0] = char(std::tolower(static_cast<unsigned char>(s[0])));
  return s;
}

// Why stat() failed on a path named for reading, in plain words.
[[noreturn]] void throw_missing(const fs::path& path, int err) {
  struct stat lst;
  if (err == ENOENT && ::lstat(path.c_str(), &lst) == 0 && S_ISLNK(lst.st_mode))
    throw InputError(path.string(), "cannot open: a symbolic link to a missing file");
  if (err == ENOENT) throw InputError(path.string(), "cannot open: file not found");
  if (err == ENOTDIR) throw InputError(path.string(), "cannot open: file not found (a part of the path is a file, not a folder)");
  throw InputError(path.string(), "cannot open: " + plain_strerror(err));
}

}  // namespace

void throw_file_error(const fs::path& path, const std::string& doing, int err) {
  const std::string what = doing + ": " + plain_strerror(err);
  switch (err) {
    case ENOSPC: throw Error(path.string(), doing + ": no space left on the device (disk full?)");
    case EFBIG: throw Error(path.string(), doing + ": file too large for this file system or the file-size limit (ulimit -f)");
    case EDQUOT: throw Error(path.string(), doing + ": disk quota exceeded");
    case EIO: throw Error(path.string(), what);
    default: throw InputError(path.string(), what);
  }
}

void require_regular_file(const fs::path& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) throw_missing(path, errno);
  if (!S_ISREG(st.st_mode)) throw InputError(path.string(), kind_of(st.st_mode));
}

std::vector<uint8_t> read_file_bytes(const fs::path& path, uint64_t max_bytes) {
  require_regular_file(path);
  // O_NONBLOCK: should the path have become a FIFO since the check, open must not block.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    if (err == ENOENT || err == ENOTDIR) throw_missing(path, err);
    throw InputError(path.string(), "cannot open: " + plain_strerror(err));
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st;
  if (::fstat(fd, &st) != 0) throw InputError(path.string(), "cannot determine the file size");
  if (!S_ISREG(st.st_mode)) throw InputError(path.string(), kind_of(st.st_mode));
  const uint64_t n = uint64_t(st.st_size);
  if (n > max_bytes)
    throw InputError(path.string(), "file of " + std::to_string(n) + " bytes exceeds the limit of " +
                                        std::to_string(max_bytes) + " bytes for this kind of input");
  std::vector<uint8_t> buf(static_cast<size_t>(n));
  size_t got = 0;
  while (got < buf.size()) {
    const ssize_t r = ::read(fd, buf.data() + got, buf.size() - got);
    if (r < 0) {
      if (errno == EINTR) continue;
      throw InputError(path.string(), "read failed: " + plain_strerror(errno));
    }
    if (r == 0) break;  // the file shrank while being read: keep what is there
    got += size_t(r);
  }
  buf.resize(got);
  return buf;
}

std::string read_file_text(const fs::path& path, uint64_t max_bytes) {
  auto b = read_file_bytes(path, max_bytes);
  return std::string(b.begin(), b.end());
}

void require_writable_file_path(const fs::path& path) {
  if (path.empty()) throw InputError("--out", "an empty path, expected a file name");
  struct stat lst;
  if (::lstat(path.c_str(), &lst) == 0) {
    struct stat st;
    if (S_ISLNK(lst.st_mode) && ::stat(path.c_str(), &st) != 0)
      throw InputError(path.string(), "is a symbolic link to a missing file; remove it or name another output");
    if (S_ISLNK(lst.st_mode) ? !S_ISREG(st.st_mode) : !S_ISREG(lst.st_mode))
      throw InputError(path.string(), (S_ISLNK(lst.st_mode) ? std::string("points to a file that ") : std::string()) +
                                          kind_of(S_ISLNK(lst.st_mode) ? st.st_mode : lst.st_mode) +
                                          " to write the output to");
    return;
  }
  if (errno == ENOTDIR)
    throw InputError(path.string(), "cannot write here: a part of the path is a file, not a folder");
  // Absent: the nearest existing ancestor must be a folder.
  for (fs::path p = path.parent_path(); !p.empty(); p = p.parent_path()) {
    struct stat st;
    if (::stat(p.c_str(), &st) == 0) {
      if (!S_ISDIR(st.st_mode))
        throw InputError(path.string(), "cannot write here: " + p.string() + " is a file, not a folder");
      break;
    }
    if (errno == ENOTDIR)
      throw InputError(path.string(), "cannot write here: a part of the path is a file, not a folder");
    if (p == p.parent_path()) break;
  }
}

void write_atomically(const fs::path& path_in, const std::function<void(const fs::path&)>& writer) {
  require_writable_file_path(path_in);
  fs::path path = path_in;
  std::error_code ec;
  if (fs::is_symlink(path, ec)) path = fs::canonical(path_in);  // write through to the link's target
  fs::path tmp = path;
  tmp += ".tmp-" + std::to_string(::getpid());
  if (path.has_parent_path()) {
    fs::create_directories(path.parent_path(), ec);
    if (ec) throw_file_error(path_in, "cannot create its folder", ec.value());
  }
  try {
    writer(tmp);
    if (::rename(tmp.c_str(), path.c_str()) != 0) throw_file_error(path_in, "cannot replace the file", errno);
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
}

void write_file_atomically(const fs::path& path, const void* data, size_t size) {
  write_atomically(path, [&](const fs::path& tmp) {
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
    if (fd < 0) throw_file_error(path, "cannot create the output file", errno);
    const char* p = static_cast<const char*>(data);
    size_t left = size;
    while (left > 0) {
      const ssize_t w = ::write(fd, p, left);
      if (w < 0) {
        if (errno == EINTR) continue;
        const int err = errno;
        ::close(fd);
        throw_file_error(path, "write failed", err);
      }
      p += w;
      left -= size_t(w);
    }
    if (::close(fd) != 0) throw_file_error(path, "write failed", errno);
  });
}

void write_text_atomically(const fs::path& path, const std::string& text) {
  write_file_atomically(path, text.data(), text.size());
}

// ---- sha256 (FIPS 180-4), small and dependency-free ----
namespace {
struct Sha256 {
  uint32_t h[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                   0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
  uint8_t buf[64];
  size_t len = 0;
  uint64_t total = 0;
  static uint32_t rotr(uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }
  void block(const uint8_t* p) {
    static const uint32_t k[64] = {
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4,
        0xab1c5ed5, 0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe,
        0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f,
        0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7,
        0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc,
        0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b,
        0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116,
        0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
        0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
        0xc67178f2};
    uint32_t w[64];
    for (int i = 0; i < 16; ++i)
      w[i] = uint32_t(p[4 * i]) << 24 | uint32_t(p[4 * i + 1]) << 16 | uint32_t(p[4 * i + 2]) << 8 |
             uint32_t(p[4 * i + 3]);
    for (int i = 16; i < 64; ++i) {
      uint32_t s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >> 3);
      uint32_t s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >> 10);
      w[i] = w[i - 16] + s0 + w[i - 7] + s1;
    }
    uint32_t a = h[0], b = h[1], c = h[2], d = h[3], e = h[4], f = h[5], g = h[6], hh = h[7];
    for (int i = 0; i < 64; ++i) {
      uint32_t S1 = rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25);
      uint32_t ch = (e & f) ^ (~e & g);
      uint32_t t1 = hh + S1 + ch + k[i] + w[i];
      uint32_t S0 = rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22);
      uint32_t mj = (a & b) ^ (a & c) ^ (b & c);
      uint32_t t2 = S0 + mj;
      hh = g; g = f; f = e; e = d + t1; d = c; c = b; b = a; a = t1 + t2;
    }
    h[0] += a; h[1] += b; h[2] += c; h[3] += d; h[4] += e; h[5] += f; h[6] += g; h[7] += hh;
  }
  void update(const uint8_t* p, size_t n) {
    total += n;
    while (n > 0) {
      size_t take = std::min(n, size_t(64) - len);
      std::memcpy(buf + len, p, take);
      len += take; p += take; n -= take;
      if (len == 64) { block(buf); len = 0; }
    }
  }
  std::string hex() {
    uint64_t bits = total * 8;
    uint8_t pad = 0x80;
    update(&pad, 1);
    uint8_t z = 0;
    while (len != 56) update(&z, 1);
    uint8_t lb[8];
    for (int i = 0; i < 8; ++i) lb[i] = uint8_t(bits >> (56 - 8 * i));
    update(lb, 8);
    static const char* hx = "0123456789abcdef";
    std::string s;
    for (uint32_t v : h)
      for (int i = 28; i >= 0; i -= 4) s += hx[(v >> i) & 15];
    return s;
  }
};
}  // namespace

std::string sha256_bytes(const void* data, size_t size) {
  Sha256 s;
  s.update(static_cast<const uint8_t*>(data), size);
  return s.hex();
}

std::string sha256_file(const fs::path& path) {
  require_regular_file(path);
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path.string(), "cannot open file for reading");
  Sha256 s;
  std::vector<char> buf(1 << 20);
  while (f) {
    f.read(buf.data(), std::streamsize(buf.size()));
    s.update(reinterpret_cast<const uint8_t*>(buf.data()), size_t(f.gcount()));
  }
  return s.hex();
}

}  // namespace bpc
