#include "testutil/files.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <iterator>

namespace vmdsm::testutil {

namespace fs = std::filesystem;

TempDir::TempDir() : owner_(::getpid()) {
    static int n = 0;
    path_ = fs::temp_directory_path() /
            ("vmdsm_test_" + std::to_string(::getpid()) + "_" + std::to_string(n++));
    fs::remove_all(path_);
    fs::create_directories(path_);
}

TempDir::~TempDir() {
    if (::getpid() != owner_) return;
    std::error_code ec;
    fs::remove_all(path_, ec);
}

std::vector<std::string> TempDir::list() const {
    std::vector<std::string> out;
    for (auto& e : fs::directory_iterator(path_)) out.push_back(e.path().filename().string());
    return out;
}

const TempDir& programTempDir() {
    static TempDir dir;
    return dir;
}

std::vector<std::string> sortedFiles(const TempDir& dir) {
    std::vector<std::string> names = dir.list();
    std::sort(names.begin(), names.end());
    return names;
}

fs::path freshTestDirectory(const std::string& prefix) {
    const fs::path d = fs::temp_directory_path() /
                       (prefix + "-" + std::to_string(::getpid()) + "-" +
                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

void writeFile(const std::string& path, const std::string& bytes) {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), std::streamsize(bytes.size()));
    ASSERT_TRUE(f.good()) << path;
}

std::string readFile(const fs::path& path) {
    std::ifstream f(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
}

void writeSparseFile(const std::string& path, off_t bytes) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ASSERT_GE(fd, 0) << path;
    EXPECT_EQ(::ftruncate(fd, bytes), 0) << path;
    ::close(fd);
}

}  // namespace vmdsm::testutil
