// Helpers of the app tests, which run the built `vmdsm` program (VMDSM_BINARY) as a user would:
// a temporary directory (the importer tests' TempDir), whole-file read and write, and a run of
// the program with stdout and stderr sent to files (so neither is a terminal).
#pragma once

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <string>
#include <vector>

#include "../volume/import_test_util.h"

namespace vmdsm::apptest {

using volume::testutil::readFile;
using volume::testutil::TempDir;
using volume::testutil::writeFile;

// The names of the files in `dir`, sorted (to check that a failed run left nothing behind).
inline std::vector<std::string> sortedFiles(const TempDir& dir) {
    std::vector<std::string> names = dir.list();
    std::sort(names.begin(), names.end());
    return names;
}

// A sparse file of `bytes` zeros at `path` (takes no disk): a large input for a long run.
inline void writeSparseFile(const std::string& path, off_t bytes) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ASSERT_GE(fd, 0) << path;
    EXPECT_EQ(::ftruncate(fd, bytes), 0) << path;
    ::close(fd);
}

// In a forked child: becomes `vmdsm ARGS` (exit status 127 if it cannot).
[[noreturn]] inline void execVmdsm(const std::vector<std::string>& args) {
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(VMDSM_BINARY));
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(VMDSM_BINARY, argv.data());
    ::_exit(127);
}

struct RunResult {
    int status;  // the exit status; -1 when the program did not exit normally
    std::string out, err;
};

// Runs `vmdsm ARGS` through the shell, its stdout and stderr sent to files in `io`.
inline RunResult runVmdsm(const TempDir& io, const std::string& args) {
    const std::string out = io.file("stdout"), err = io.file("stderr");
    const std::string cmd = std::string(VMDSM_BINARY) + " " + args + " >" + out + " 2>" + err;
    const int rc = std::system(cmd.c_str());
    return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, readFile(out), readFile(err)};
}

// The same with the output files in a directory of the test program's own, removed at its exit.
inline RunResult runVmdsm(const std::string& args) {
    static TempDir io;
    return runVmdsm(io, args);
}

}  // namespace vmdsm::apptest
