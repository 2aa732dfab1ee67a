#include "blendedpc/core/fileutil.hpp"

#include <openssl/evp.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "blendedpc/core/error.hpp"

namespace bpc {
namespace fs = std::filesystem;

std::vector<uint8_t> read_file_bytes(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path.string(), "cannot open file for reading");
  f.seekg(0, std::ios::end);
  std::streamoff n = f.tellg();
  if (n < 0) throw InputError(path.string(), "cannot determine file size");
  f.seekg(0);
  std::vector<uint8_t> buf(static_cast<size_t>(n));
  if (n > 0 && !f.read(reinterpret_cast<char*>(buf.data()), n))
    throw InputError(path.string(), "read failed");
  return buf;
}

std::string read_file_text(const fs::path& path) {
  auto b = read_file_bytes(path);
  return std::string(b.begin(), b.end());
}

void write_atomically(const fs::path& path, const std::function<void(const fs::path&)>& writer) {
  fs::path tmp = path;
  tmp += ".tmp-" + std::to_string(::getpid());
  try {
    if (path.has_parent_path()) fs::create_directories(path.parent_path());
    writer(tmp);
    fs::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

void write_file_atomically(const fs::path& path, const void* data, size_t size) {
  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw Error(tmp.string(), "cannot open file for writing");
    f.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    f.flush();
    if (!f) throw Error(tmp.string(), "write failed (disk full?)");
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
