// Temporary directories and whole-file I/O for the tests. Each TempDir is owned by the test that
// made it and removed with everything in it when it goes out of scope. Not thread-safe: make
// and use a TempDir on one thread.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <string>
#include <vector>

namespace vmdsm::testutil {

// A fresh empty directory <tmp>/vmdsm_test_<pid>_<n>, removed by the destructor, in the process
// that made it only (a forked child that exits normally leaves it to its parent).
class TempDir {
public:
    TempDir();
    ~TempDir();
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;

    std::string file(const std::string& name) const { return (path_ / name).string(); }
    const std::filesystem::path& path() const { return path_; }
    // Names of the files in the directory (to check that nothing was left behind).
    std::vector<std::string> list() const;

private:
    std::filesystem::path path_;
    pid_t owner_;
};

// A TempDir of the test program's own, made on first use and removed when the program exits.
const TempDir& programTempDir();

// The same names, sorted (to compare a listing with an expected one).
std::vector<std::string> sortedFiles(const TempDir& dir);

// A fresh, empty directory for the running test, <tmp>/<prefix>-<pid>-<test name>. Unlike a
// TempDir it is kept after the test, so a failed run's files can be read.
std::filesystem::path freshTestDirectory(const std::string& prefix);

// Writes `bytes` to `path` (replacing it); a failed write is a test failure naming the file.
void writeFile(const std::string& path, const std::string& bytes);
// The whole file; "" if it cannot be read.
std::string readFile(const std::filesystem::path& path);
// A sparse file of `bytes` zeros at `path` (takes no disk): a large input for a long run.
void writeSparseFile(const std::string& path, off_t bytes);

}  // namespace vmdsm::testutil
