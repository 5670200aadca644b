// Packaging: `cmake --install` into a temporary prefix puts the program, a man page for it and
// for each subcommand (help2man over --help), and the bash completion script in their places;
// the completion offers every subcommand `vmdsm --help` lists and each subcommand's options.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "testutil/files.h"
#include "testutil/programs.h"

namespace vmdsm {
namespace {

namespace fs = std::filesystem;

using namespace vmdsm::testutil;

// The subcommands `vmdsm --help` lists: the first word of each line of its groups (the lines
// after "Data:", "Rendering:", ...), read from the help text, not from the program's tables.
std::vector<std::string> subcommandsOfHelp() {
    const RunResult r = runVmdsm("--help");
    EXPECT_EQ(r.status, 0) << r.err;
    std::vector<std::string> names;
    std::istringstream in(r.out);
    std::string line;
    bool inGroup = false;
    while (std::getline(in, line)) {
        if (line.empty()) {
            inGroup = false;
            continue;
        }
        if (line.back() == ':' && line[0] != ' ') {
            inGroup = line != "Options:" && line.rfind("Usage", 0) != 0;
            continue;
        }
        if (!inGroup || line.rfind("  ", 0) != 0) continue;
        std::istringstream l(line);
        std::string name;
        l >> name;
        if (!name.empty() && name[0] != '-') names.push_back(name);
    }
    return names;
}

// What the completion script offers for the words typed so far (the last one being completed).
std::set<std::string> complete(const std::string& script, const std::vector<std::string>& words) {
    TempDir dir;
    std::string array = "vmdsm";
    for (const std::string& w : words) array += " '" + w + "'";
    writeFile(dir.file("ask.sh"),
              "source '" + script + "'\nCOMP_WORDS=(" + array + ")\nCOMP_CWORD=" +
                  std::to_string(words.size()) + "\n_vmdsm\nprintf '%s\\n' \"${COMPREPLY[@]}\"\n");
    const ProgramResult r =
        runProgram({"bash", dir.file("ask.sh")}, std::chrono::seconds(30), dir.file("log"));
    EXPECT_EQ(r.status, 0) << r.output;
    std::set<std::string> offered;
    std::istringstream in(r.output);
    std::string line;
    while (std::getline(in, line))
        if (!line.empty()) offered.insert(line);
    return offered;
}

TEST(Install, IntoATemporaryPrefix) {
    const std::vector<std::string> subcommands = subcommandsOfHelp();
    ASSERT_GE(subcommands.size(), 9u);  // brick, gen, info, render, view, session, launch, ...
    TempDir prefix;
    const ProgramResult install =
        runProgram({VMDSM_CMAKE, "--install", VMDSM_BUILD_DIR, "--prefix", prefix.path().string()},
                   std::chrono::seconds(120), prefix.file("install.log"));
    ASSERT_EQ(install.status, 0) << install.output;

    const std::string bin = prefix.file("bin/vmdsm");
    ASSERT_TRUE(fs::exists(bin));
    const ProgramResult version =
        runProgram({bin, "--version"}, std::chrono::seconds(30), prefix.file("version.log"));
    EXPECT_EQ(version.status, 0);
    EXPECT_EQ(version.output.rfind("vmdsm ", 0), 0u) << version.output;

    const std::string script = prefix.file("share/bash-completion/completions/vmdsm");
    ASSERT_TRUE(fs::exists(script));
    const std::set<std::string> top = complete(script, {""});
    for (const std::string& s : subcommands) EXPECT_TRUE(top.count(s)) << "no completion for " << s;
    EXPECT_TRUE(top.count("--version"));
    EXPECT_FALSE(top.count("completion"));  // hidden, like in --help
    EXPECT_EQ(complete(script, {"ren"}), std::set<std::string>{"render"});
    const std::set<std::string> render = complete(script, {"render", "--"});
    for (const char* flag :
         {"--output", "--isovalue", "--dataset", "--light", "--threads", "--dsm"})
        EXPECT_TRUE(render.count(flag)) << "render: no completion for " << flag;
    EXPECT_FALSE(render.count("--frames"));  // deprecated spellings are not offered
    // After `launch ... --` comes a command of its own.
    EXPECT_TRUE(complete(script, {"launch", "--nodes", "2", "--", "render", "--is"})
                    .count("--isovalue"));
    EXPECT_TRUE(complete(script, {"brick", "-"}).count("-o"));

#if VMDSM_HAVE_PYTHON
    // The Python module: the package under <prefix>/VMDSM_PYTHON_INSTALL_DIR, importable from
    // there, and finding the installed program (not the build tree's) for its sessions.
    const fs::path site = prefix.path() / VMDSM_PYTHON_INSTALL_DIR;
    ASSERT_TRUE(fs::exists(site / "vmdsm" / "__init__.py")) << "no vmdsm package in " << site;
    bool extension = false;
    for (const auto& e : fs::directory_iterator(site / "vmdsm"))
        extension |= e.path().filename().string().rfind("_vmdsm.", 0) == 0;
    EXPECT_TRUE(extension) << "no _vmdsm extension in " << site / "vmdsm";
    const ProgramResult py = runProgram(
        {"env", "PYTHONPATH=" + site.string(), VMDSM_PYTHON_EXECUTABLE, "-s", "-c",
         "import os, vmdsm; print(os.path.dirname(vmdsm.__file__)); print(vmdsm.program()); "
         "print(vmdsm.__version__)"},
        std::chrono::seconds(60), prefix.file("python.log"));
    ASSERT_EQ(py.status, 0) << py.output;
    std::istringstream lines(py.output);
    std::string where, program;
    std::getline(lines, where);
    std::getline(lines, program);
    EXPECT_TRUE(fs::equivalent(where, site / "vmdsm")) << py.output;
    EXPECT_TRUE(fs::equivalent(program, bin)) << py.output;
#endif

#if VMDSM_HAVE_HELP2MAN
    const fs::path man = prefix.path() / "share/man/man1";
    std::vector<std::string> pages = {"vmdsm"};
    for (const std::string& s : subcommands) pages.push_back("vmdsm-" + s);
    for (const std::string& page : pages) {
        SCOPED_TRACE(page);
        const std::string text = readFile(man / (page + ".1"));
        ASSERT_FALSE(text.empty()) << "no man page " << page << ".1";
        std::string upper = page;
        for (char& c : upper) c = char(std::toupper(static_cast<unsigned char>(c)));
        EXPECT_NE(text.find(".TH " + upper + " "), std::string::npos);
        EXPECT_NE(text.find("help2man"), std::string::npos);
    }
    EXPECT_NE(readFile(man / "vmdsm-render.1").find("isovalue"), std::string::npos);
#else
    GTEST_SKIP() << "help2man was not found when the build was configured: the man pages were "
                    "not checked (apt-get install help2man)";
#endif
}

}  // namespace
}  // namespace vmdsm
