// The program as a whole: `vmdsm --version`, the exit status of a usage error (2) against that
// of a failure (1), and the subcommands grouped in `vmdsm --help`.
#include <gtest/gtest.h>

#include <cstdio>
#include <regex>
#include <string>

#include "testutil/files.h"
#include "testutil/programs.h"

namespace vmdsm::apptest {

using namespace vmdsm::testutil;  // TempDir, readFile, runVmdsm, ... (tests/testutil)
namespace {

// The output of a shell command (its stdout), "" if it could not run.
std::string shell(const std::string& cmd) {
    std::string out;
    if (std::FILE* p = ::popen(cmd.c_str(), "r")) {
        char buf[256];
        while (std::fgets(buf, sizeof buf, p)) out += buf;
        ::pclose(p);
    }
    return out;
}

TEST(Program, VersionNamesTheProjectVersionAndTheGitRevision) {
    const RunResult r = runVmdsm("--version");
    ASSERT_EQ(r.status, 0) << r.err;
    std::smatch m;
    // A program built with MPI also names it (docs/net.md, "Starting a cluster").
    const std::regex form(
        R"(vmdsm (\d+\.\d+\.\d+) \(git ([0-9a-f]{7,40}|unknown)\))"
        R"((, MPI bootstrap: (Open MPI|MPICH))?\n)");
    ASSERT_TRUE(std::regex_match(r.out, m, form)) << r.out;
    // The version is CMake's project() version.
    const std::string cmake = readFile(std::string(VMDSM_SOURCE_DIR) + "/CMakeLists.txt");
    EXPECT_NE(cmake.find("project(vmdsm VERSION " + m[1].str() + " "), std::string::npos)
        << m[1].str();
    // In a git checkout the revision is a commit of it (the one built, not necessarily HEAD).
    const std::string git = "git -C " + std::string(VMDSM_SOURCE_DIR);
    if (shell(git + " rev-parse --is-inside-work-tree 2>/dev/null") == "true\n") {
        ASSERT_NE(m[2].str(), "unknown") << "built in a git checkout, yet no revision";
        EXPECT_EQ(shell(git + " cat-file -t " + m[2].str() + " 2>/dev/null"), "commit\n")
            << m[2].str() << " is no commit of " << VMDSM_SOURCE_DIR;
    }
}

TEST(Program, UsageErrorsExit2AndFailuresExit1) {
    struct Case {
        std::string args, message;
        int status;
    };
    const Case cases[] = {
        {"", "A subcommand is required", 2},
        {"no-such-command", "", 2},
        {"info", "--dataset is required", 2},
        {"info --no-such-flag x.vmdsm", "--no-such-flag", 2},
        {"gen rm --cube many", "many", 2},
        {"render --repeat 0 s.json -o x.png", "--repeat", 2},
        {"brick in.raw", "--output is required", 2},
        {"launch --nodes 2", "command is required", 2},
        // The command line is fine; the work fails.
        {"info /nonexistent/x.vmdsm", "vmdsm info: error: /nonexistent/x.vmdsm", 1},
        {"gen cube -o /nonexistent/x.vmdsm", "unknown kind 'cube'", 1},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE("vmdsm " + c.args);
        const RunResult r = runVmdsm(c.args);
        EXPECT_EQ(r.status, c.status) << r.err;
        EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
        EXPECT_EQ(r.out.find("error"), std::string::npos) << "an error on stdout: " << r.out;
    }
}

TEST(Program, HelpGroupsTheSubcommands) {
    const RunResult r = runVmdsm("--help");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("--version"), std::string::npos) << r.out;
    size_t at = 0;
    for (const auto& [group, names] :
         {std::pair<const char*, std::vector<const char*>>{"Data", {"brick", "gen", "info"}},
          {"Rendering", {"render", "view", "session"}},
          {"Cluster", {"launch", "net-test"}},
          {"Benchmarks", {"bench-dsm"}}}) {
        at = r.out.find(std::string("\n") + group + ":\n", at);
        ASSERT_NE(at, std::string::npos) << "no group " << group << " (in order) in\n" << r.out;
        const size_t end = r.out.find("\n\n", at + 1);
        const std::string section = r.out.substr(at, end - at);
        for (const char* name : names)
            EXPECT_NE(section.find(std::string("\n  ") + name + " "), std::string::npos)
                << name << " is not under " << group << ":\n" << section;
    }
}

}  // namespace
}  // namespace vmdsm::apptest
