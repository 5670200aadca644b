// The tests' SHA-256 (tests/testutil/sha256.h, OpenSSL EVP) on the FIPS 180-4 examples, in one
// call and fed in pieces, since the dataset tests compare its digests with the READMEs'.
#include <gtest/gtest.h>

#include <string>

#include "testutil/sha256.h"

namespace vmdsm::testutil {
namespace {

TEST(Sha256, FipsExamples) {
    EXPECT_EQ(sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    EXPECT_EQ(sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    const std::string two = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
    EXPECT_EQ(sha256Hex(two), "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    Sha256 pieces;
    for (char c : two) pieces.update(&c, 1);
    EXPECT_EQ(pieces.hex(), sha256Hex(two));
    const std::string million(1000000, 'a');
    EXPECT_EQ(sha256Hex(million),
              "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

}  // namespace
}  // namespace vmdsm::testutil
