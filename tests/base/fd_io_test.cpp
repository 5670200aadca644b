#include "base/fd_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cstdlib>
#include <numeric>
#include <string>
#include <vector>

namespace vmdsm::base {
namespace {

// A temporary file, removed at the end of the test.
class TempFile {
public:
    TempFile() {
        char name[] = "/tmp/vmdsm_fd_io_XXXXXX";
        fd_ = ::mkstemp(name);
        path_ = name;
    }
    ~TempFile() {
        if (fd_ >= 0) ::close(fd_);
        ::unlink(path_.c_str());
    }
    int fd() const { return fd_; }
    const std::string& path() const { return path_; }

private:
    int fd_ = -1;
    std::string path_;
};

TEST(FdIo, WriteThenReadBack) {
    TempFile f;
    ASSERT_GE(f.fd(), 0);
    std::vector<uint8_t> data(3 << 20);
    std::iota(data.begin(), data.end(), uint8_t(7));
    ASSERT_TRUE(pwriteFull(f.fd(), data.data(), data.size(), 100, f.path()).ok());
    std::vector<uint8_t> back(data.size());
    ASSERT_TRUE(preadFull(f.fd(), back.data(), back.size(), 100, f.path()).ok());
    EXPECT_EQ(back, data);
    // Bytes before offset 100 are the hole, zero.
    uint8_t head[100];
    ASSERT_TRUE(preadFull(f.fd(), head, sizeof head, 0, f.path()).ok());
    for (uint8_t b : head) EXPECT_EQ(b, 0);
}

TEST(FdIo, EndOfFile) {
    TempFile f;
    ASSERT_TRUE(pwriteFull(f.fd(), "abcdef", 6, 0, f.path()).ok());
    char buf[16];
    Status st = preadFull(f.fd(), buf, 10, 2, f.path());
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
    EXPECT_EQ(st.message(), f.path() + ": unexpected end of file at byte 6 (10 bytes wanted)");
    auto n = preadUpTo(f.fd(), buf, 10, 2, f.path());
    ASSERT_TRUE(n.ok());
    EXPECT_EQ(*n, 4u);
    EXPECT_EQ(std::string(buf, 4), "cdef");
    auto some = preadSome(f.fd(), buf, 10, 6, f.path());
    ASSERT_TRUE(some.ok());
    EXPECT_EQ(*some, 0u);
}

TEST(FdIo, BadDescriptorNamesTheFile) {
    char buf[4];
    Status st = preadFull(-1, buf, 4, 0, "nothing.raw");
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(st.message(), "nothing.raw: read failed at byte 0: Bad file descriptor");
    Status w = pwriteFull(-1, buf, 4, 8, "out.vmdsm");
    ASSERT_FALSE(w.ok());
    EXPECT_EQ(w.message(), "out.vmdsm: write failed at byte 8: Bad file descriptor");
    EXPECT_FALSE(preadSome(-1, buf, 4, 0, "x").ok());
}

TEST(FdIo, PipeReadWrite) {
    int p[2];
    ASSERT_EQ(::pipe(p), 0);
    ASSERT_TRUE(writeFull(p[1], "hello pipe", 10, "pipe").ok());
    ::close(p[1]);
    char buf[32];
    ASSERT_TRUE(readFull(p[0], buf, 5, "pipe").ok());
    EXPECT_EQ(std::string(buf, 5), "hello");
    auto rest = readUpTo(p[0], buf, sizeof buf, "pipe");
    ASSERT_TRUE(rest.ok());
    EXPECT_EQ(std::string(buf, *rest), " pipe");
    Status st = readFull(p[0], buf, 1, "pipe");
    EXPECT_EQ(st.code(), ErrorCode::kCorrupt);
    ::close(p[0]);
}

}  // namespace
}  // namespace vmdsm::base
