// The command line's one vocabulary (docs/cli.md): each new spelling works, each old spelling
// still works for one release with the same effect, prints exactly one deprecation note on
// stderr naming the new spelling, and is listed under "Deprecated" in --help.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "testutil/files.h"
#include "testutil/programs.h"

namespace vmdsm::apptest {

using namespace vmdsm::testutil;  // TempDir, readFile, runVmdsm, ... (tests/testutil)
namespace {

namespace fs = std::filesystem;

std::string note(const std::string& command, const std::string& alias, const std::string& now) {
    return "vmdsm " + command + ": warning: " + alias + " is deprecated, use " + now +
           " (the old spelling is removed in the next release)";
}

// An EXR file without the capture date OpenImageIO writes into its header.
std::string withoutDate(std::string exr) {
    const size_t at = exr.find("capDate");
    if (at != std::string::npos) exr.erase(at, 40);
    return exr;
}

size_t count(const std::string& text, const std::string& what) {
    size_t n = 0;
    for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
    return n;
}

class CliVocabulary : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = new TempDir();
        const RunResult g = runVmdsm(*dir_, "gen sphere --cube 16 --quiet -o " + file("s.vmdsm"));
        ASSERT_EQ(g.status, 0) << g.err;
        writeFile(file("scene.json"), R"({"dataset": "s.vmdsm", "isovalue": 128,
                      "image": {"width": 16, "height": 16, "tile": 8}})");
        writeFile(file("one.jsonl"),
                  R"({"camera": {"eye": [40, -30, 30], "target": [7.5, 7.5, 7.5]}, "isovalue": 128})"
                  "\n");
    }
    static void TearDownTestSuite() {
        delete dir_;
        dir_ = nullptr;
    }
    static std::string file(const std::string& name) { return dir_->file(name); }
    static TempDir* dir_;
};

TempDir* CliVocabulary::dir_ = nullptr;

TEST_F(CliVocabulary, GenCubeAndItsOldSpellingSizeWriteTheSameFile) {
    const RunResult now = runVmdsm(*dir_, "gen rm --cube 12 --quiet -o " + file("cube.vmdsm"));
    ASSERT_EQ(now.status, 0) << now.err;
    EXPECT_EQ(now.err, "");
    const RunResult old = runVmdsm(*dir_, "gen rm --size 12 --quiet -o " + file("size.vmdsm"));
    ASSERT_EQ(old.status, 0) << old.err;
    EXPECT_EQ(old.err, note("gen", "--size", "--cube") + "\n");
    EXPECT_EQ(readFile(file("cube.vmdsm")), readFile(file("size.vmdsm")));
    // -q is --quiet everywhere.
    const RunResult q = runVmdsm(*dir_, "gen rm --cube 8 -q -o " + file("q.vmdsm"));
    ASSERT_EQ(q.status, 0) << q.err;
    EXPECT_EQ(q.err, "");
}

TEST_F(CliVocabulary, RenderRepeatAndItsOldSpellingFrames) {
    const RunResult now =
        runVmdsm(*dir_, "render " + file("scene.json") + " -o " + file("a.png") + " --repeat 3");
    ASSERT_EQ(now.status, 0) << now.err;
    EXPECT_NE(now.out.find("median of 3"), std::string::npos) << now.out;
    EXPECT_EQ(now.err.find("deprecated"), std::string::npos) << now.err;
    const RunResult old =
        runVmdsm(*dir_, "render " + file("scene.json") + " -o " + file("b.png") + " --frames 3");
    ASSERT_EQ(old.status, 0) << old.err;
    EXPECT_NE(old.out.find("median of 3"), std::string::npos) << old.out;
    EXPECT_EQ(count(old.err, note("render", "--frames", "--repeat")), 1u) << old.err;
    EXPECT_EQ(old.out.find("deprecated"), std::string::npos) << "the note went to stdout";
    EXPECT_EQ(readFile(file("a.png")), readFile(file("b.png")));
}

TEST_F(CliVocabulary, InfoAndViewTakeTheDatasetAsPositionalOrDatasetOption) {
    const RunResult pos = runVmdsm(*dir_, "info --json " + file("s.vmdsm"));
    ASSERT_EQ(pos.status, 0) << pos.err;
    const RunResult opt = runVmdsm(*dir_, "info --json --dataset " + file("s.vmdsm"));
    ASSERT_EQ(opt.status, 0) << opt.err;
    EXPECT_EQ(pos.out, opt.out);
    const RunResult view = runVmdsm(*dir_, "view --help");
    EXPECT_NE(view.out.find("--dataset"), std::string::npos) << view.out;
}

// One session with the new names, one with the old: the same frames, the same summary keys.
TEST_F(CliVocabulary, SessionNewNamesAndTheirOldSpellings) {
    const std::string common = "session --session " + file("one.jsonl") +
                               " --width 16 --height 16 --tile 8 --dsm replicated --quiet";
    const RunResult now =
        runVmdsm(*dir_, common + " --dataset " + file("s.vmdsm") + " --frames-dir " +
                            file("new") + " --frames-format exr --summary-file " +
                            file("new.json"));
    ASSERT_EQ(now.status, 0) << now.err;
    EXPECT_EQ(now.err.find("deprecated"), std::string::npos) << now.err;
    EXPECT_TRUE(fs::exists(file("new") + "/frame_0000.exr"));
    EXPECT_NE(readFile(file("new.json")).find("\"mean_fps\""), std::string::npos);

    const RunResult old =
        runVmdsm(*dir_, common + " --volume " + file("s.vmdsm") + " --frames " + file("old") +
                            " --frame-format exr --summary-json " + file("old.json"));
    ASSERT_EQ(old.status, 0) << old.err;
    EXPECT_TRUE(fs::exists(file("old") + "/frame_0000.exr"));
    EXPECT_NE(readFile(file("old.json")).find("\"mean_fps\""), std::string::npos);
    EXPECT_EQ(withoutDate(readFile(file("new") + "/frame_0000.exr")),
              withoutDate(readFile(file("old") + "/frame_0000.exr")));
    for (const auto& [alias, replacement] :
         {std::pair{"--volume", "--dataset"}, {"--frames", "--frames-dir"},
          {"--frame-format", "--frames-format"}, {"--summary-json", "--summary-file"}})
        EXPECT_EQ(count(old.err, note("session", alias, replacement)), 1u)
            << alias << " gave no note (or more than one):\n" << old.err;
}

TEST_F(CliVocabulary, BenchDsmJsonFileAndItsOldSpellingJson) {
    const std::string run = "bench-dsm --only hits --hit-iters 2000 --repeats 1 -q";
    const RunResult now = runVmdsm(*dir_, run + " --json-file " + file("b1.json"));
    ASSERT_EQ(now.status, 0) << now.err;
    EXPECT_EQ(now.err.find("deprecated"), std::string::npos) << now.err;
    EXPECT_EQ(readFile(file("b1.json")).front(), '[');
    const RunResult old = runVmdsm(*dir_, run + " --json " + file("b2.json"));
    ASSERT_EQ(old.status, 0) << old.err;
    EXPECT_EQ(count(old.err, note("bench-dsm", "--json", "--json-file")), 1u) << old.err;
    EXPECT_EQ(readFile(file("b2.json")).front(), '[');
}

TEST_F(CliVocabulary, HelpListsEveryOldSpellingAsDeprecated) {
    struct Case {
        const char* command;
        std::vector<std::pair<const char*, const char*>> aliases;  // old, new
    };
    for (const Case& c : std::vector<Case>{
             {"render", {{"--frames", "--repeat"}}},
             {"gen", {{"--size", "--cube"}}},
             {"bench-dsm", {{"--json", "--json-file"}}},
             {"session",
              {{"--volume", "--dataset"}, {"--frames", "--frames-dir"},
               {"--frame-format", "--frames-format"}, {"--summary-json", "--summary-file"}}}}) {
        const RunResult h = runVmdsm(*dir_, std::string(c.command) + " --help");
        ASSERT_EQ(h.status, 0) << c.command;
        const size_t section = h.out.find("Deprecated (removed in the next release):");
        ASSERT_NE(section, std::string::npos) << c.command << " --help:\n" << h.out;
        for (const auto& [old, now] : c.aliases) {
            const size_t at = h.out.find(std::string("  ") + old + " ", section);
            ASSERT_NE(at, std::string::npos) << c.command << " --help lists no " << old;
            // The entry runs to the next option (a long one wraps its description).
            const size_t next = h.out.find("\n  -", at + 1);
            const std::string entry = h.out.substr(at, next - at);
            EXPECT_NE(entry.find(std::string("deprecated: use ") + now), std::string::npos)
                << entry;
            EXPECT_NE(h.out.find(std::string("  ") + now), std::string::npos)
                << c.command << " --help lacks " << now;
        }
    }
}

}  // namespace
}  // namespace vmdsm::apptest
