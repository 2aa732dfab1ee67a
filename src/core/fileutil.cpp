#include "blendedpc/core/fileutil.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <openssl/evp.h>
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

// ---- sha256: OpenSSL's libcrypto (EVP). Measured against the FIPS 180-4
// loop this replaced, on a 256 MiB buffer in one run (Zen 3, shared machine):
// 332 MB/s against 36 MB/s (libcrypto uses the SHA extensions where present).
namespace {
struct Sha256 {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  Sha256() {
    if (!ctx || EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr) != 1) throw Error("sha256", "libcrypto EVP init failed");
  }
  ~Sha256() { EVP_MD_CTX_free(ctx); }
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void update(const uint8_t* p, size_t n) {
    if (n && EVP_DigestUpdate(ctx, p, n) != 1) throw Error("sha256", "libcrypto EVP update failed");
  }
  std::string hex() {
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned int len = 0;
    if (EVP_DigestFinal_ex(ctx, md, &len) != 1 || len != 32) throw Error("sha256", "libcrypto EVP final failed");
    static const char* hx = "0123456789abcdef";
    std::string s;
    for (unsigned int i = 0; i < len; ++i) {
      s += hx[md[i] >> 4];
      s += hx[md[i] & 15];
    }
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
