#include "base/result.h"

#include <gtest/gtest.h>

#include "base/errno_text.h"

namespace vmdsm {
namespace {

Result<int> half(int x) {
    if (x % 2) return fail(ErrorCode::kInvalidArgument, x, " is odd");
    return x / 2;
}

Status quarter(int x, int& out) {
    auto h = half(x);
    VMDSM_TRY(h);
    auto q = half(*h);
    VMDSM_TRY(q);
    out = *q;
    return {};
}

TEST(Result, ValueAndError) {
    auto ok = half(8);
    ASSERT_TRUE(ok.ok());
    EXPECT_EQ(*ok, 4);
    EXPECT_EQ(ok.code(), ErrorCode::kUnknown);
    auto bad = half(7);
    ASSERT_FALSE(bad.ok());
    EXPECT_EQ(bad.message(), "7 is odd");
    EXPECT_EQ(bad.code(), ErrorCode::kInvalidArgument);
}

TEST(Result, PlainFailHasUnknownCode) {
    Error e = fail("reading ", std::string("x.raw"), ": ", 'e', "of at ", 12u);
    EXPECT_EQ(e.message, "reading x.raw: eof at 12");
    EXPECT_EQ(e.code, ErrorCode::kUnknown);
    Error brace{"old style"};
    EXPECT_EQ(Status(brace).code(), ErrorCode::kUnknown);
    EXPECT_EQ(Status(brace).message(), "old style");
}

TEST(Result, TryPropagatesTheCode) {
    int out = 0;
    EXPECT_TRUE(quarter(12, out).ok());
    EXPECT_EQ(out, 3);
    Status st = quarter(6, out);  // 6 -> 3 -> odd
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(st.message(), "3 is odd");
    EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
    EXPECT_EQ(st.error().code, ErrorCode::kInvalidArgument);
}

TEST(Result, PrefixedKeepsTheCode) {
    Error e = prefixed(fail(ErrorCode::kTimeout, "no answer"), "peer ", 3, ": ");
    EXPECT_EQ(e.message, "peer 3: no answer");
    EXPECT_EQ(e.code, ErrorCode::kTimeout);
}

TEST(Result, CodeNames) {
    EXPECT_EQ(errorCodeName(ErrorCode::kTimeout), "timeout");
    EXPECT_EQ(errorCodeName(ErrorCode::kAuth), "authentication failed");
    EXPECT_EQ(errorCodeName(ErrorCode::kUnknown), "unknown");
}

TEST(ErrnoText, TextAndCode) {
    EXPECT_EQ(base::errnoText(ENOENT), "No such file or directory");
    EXPECT_FALSE(base::errnoText(123456).empty());
    EXPECT_EQ(base::errnoCode(ENOENT), ErrorCode::kNotFound);
    EXPECT_EQ(base::errnoCode(ETIMEDOUT), ErrorCode::kTimeout);
    EXPECT_EQ(base::errnoCode(ECONNREFUSED), ErrorCode::kRefused);
    EXPECT_EQ(base::errnoCode(EIO), ErrorCode::kIo);
    Error e = base::failErrno(ECONNREFUSED, "connect to ", "127.0.0.1:9");
    EXPECT_EQ(e.message, "connect to 127.0.0.1:9: Connection refused");
    EXPECT_EQ(e.code, ErrorCode::kRefused);
}

}  // namespace
}  // namespace vmdsm
