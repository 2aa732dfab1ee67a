// sha256 (libcrypto EVP behind core/fileutil) against the FIPS 180-4 example
// digests (NIST's "SHA256.pdf" examples and the one-million-'a' message).
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "testing/testing.hpp"

TEST(Sha256, FipsExampleDigests) {
  EXPECT_EQ(bpc::sha256_bytes("", 0), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(bpc::sha256_bytes("abc", 3), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const std::string two = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  EXPECT_EQ(bpc::sha256_bytes(two.data(), two.size()),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  const std::string million(1000000, 'a');
  EXPECT_EQ(bpc::sha256_bytes(million.data(), million.size()),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

// A file over several read buffers (1 MiB each) hashes as its bytes do.
TEST(Sha256, FileEqualsBytes) {
  bpc::testing::ScratchDir dir("sha256");
  std::string data(3 * (1 << 20) + 17, '\0');
  for (size_t i = 0; i < data.size(); ++i) data[i] = char(i * 131 + (i >> 9));
  std::ofstream(dir / "f.bin", std::ios::binary).write(data.data(), std::streamsize(data.size()));
  EXPECT_EQ(bpc::sha256_file(dir / "f.bin"), bpc::sha256_bytes(data.data(), data.size()));
  EXPECT_THROW(bpc::sha256_file(dir / "missing.bin"), bpc::InputError);
}
