#include "base/format.h"

#include <gtest/gtest.h>

namespace vmdsm::base {
namespace {

TEST(Format, Bytes) {
    EXPECT_EQ(formatBytes(0), "0 B");
    EXPECT_EQ(formatBytes(1023), "1023 B");
    EXPECT_EQ(formatBytes(1536), "1.5 KiB");
    EXPECT_EQ(formatBytes(1536, 2), "1.50 KiB");
    EXPECT_EQ(formatBytes(double(uint64_t(3) << 30)), "3.0 GiB");
    EXPECT_EQ(formatBytes(double(uint64_t(5) << 50)), "5120.0 TiB");  // TiB is the last unit
}

TEST(Format, BytesExact) {
    EXPECT_EQ(formatBytesExact(4096), "4 KiB");
    EXPECT_EQ(formatBytesExact(uint64_t(256) << 20), "256 MiB");
    EXPECT_EQ(formatBytesExact(uint64_t(3) << 29), "1.50 GiB");
    EXPECT_EQ(formatBytesExact(100), "100 B");
}

TEST(Format, MiB) {
    EXPECT_EQ(formatMiB(3 << 19), "1.5 MiB");
    EXPECT_EQ(formatMiB(uint64_t(2) << 30), "2048.0 MiB");
    EXPECT_EQ(formatMiB(1 << 20, 0), "1 MiB");
}

TEST(Format, ParseBytes) {
    struct Case {
        const char* text;
        uint64_t bytes;
    } cases[] = {{"4096", 4096},          {"32k", 32 << 10},
                 {"32K", 32 << 10},       {"256M", 256 << 20},
                 {"1G", uint64_t(1) << 30}, {"1.5GiB", uint64_t(3) << 29},
                 {" 2 gb ", uint64_t(2) << 30}, {"1t", uint64_t(1) << 40},
                 {"0", 0},                {"7b", 7}};
    for (const Case& c : cases) {
        auto r = parseBytes(c.text);
        ASSERT_TRUE(r.ok()) << c.text << ": " << r.message();
        EXPECT_EQ(*r, c.bytes) << c.text;
    }
    for (const char* bad : {"", "abc", "-1", "1x", "1.5.5M", "5ib", "nan", "inf", "99999999t"}) {
        auto r = parseBytes(bad);
        EXPECT_FALSE(r.ok()) << bad;
        if (!r.ok()) {
            EXPECT_EQ(r.code(), ErrorCode::kInvalidArgument) << bad;
        }
    }
    EXPECT_EQ(parseBytes("1x").message(), "'1x' is not a byte size (e.g. 4096, 32k, 256M, 1G)");
}

}  // namespace
}  // namespace vmdsm::base
