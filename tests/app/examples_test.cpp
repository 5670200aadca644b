// examples/: the scene and session files for the shared data sets, used as the README uses them.
// examples/brick.sh bricks every data set (the script the README names), then each scene
// renders and shows its surface, and each session replays in one process. The images are small
// (96 x 96: the scenes' own 512 x 512 is for people, not for two shared cores); the data sets
// are the real ones, whole.
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>
#include <string>

#include "testutil/datasets.h"
#include "testutil/files.h"
#include "testutil/programs.h"

namespace vmdsm {
namespace {

namespace fs = std::filesystem;

using namespace vmdsm::testutil;

const char* const kExamples[] = {"bonsai", "headsq", "lidc_chest", "ironprot", "betagal"};

std::string examplesDir() { return std::string(VMDSM_SOURCE_DIR) + "/examples"; }

// The counter `name` in vmdsm render's report ("  hits 1234"); -1 when absent.
long long counter(const std::string& out, const std::string& name) {
    std::istringstream in(out);
    std::string line;
    while (std::getline(in, line)) {
        std::istringstream l(line);
        std::string n;
        long long v = 0;
        if (l >> n >> v && n == name) return v;
    }
    return -1;
}

class Examples : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        if (!fs::exists(datasetsDir())) return;
        data_ = new TempDir();
        const ProgramResult r = runProgram(
            {"env", "VMDSM=" + vmdsmProgram(), "DATASETS=" + datasetsDir(), "bash",
             examplesDir() + "/brick.sh", data_->path().string()},
            std::chrono::seconds(300), data_->file("brick.log"));
        bricked_ = r.status == 0;
        log_ = r.output;
    }
    static void TearDownTestSuite() {
        delete data_;
        data_ = nullptr;
    }
    void SetUp() override {
        VMDSM_REQUIRE_DATASET(datasetsDir());
        ASSERT_TRUE(bricked_) << "examples/brick.sh failed:\n" << log_;
    }
    static std::string dataset(const std::string& name) { return data_->file(name + ".vmdsm"); }

    static TempDir* data_;
    static bool bricked_;
    static std::string log_;
    TempDir dir_;
};
TempDir* Examples::data_ = nullptr;
bool Examples::bricked_ = false;
std::string Examples::log_;

TEST_F(Examples, EverySceneRendersItsSurface) {
    for (const char* name : kExamples) {
        SCOPED_TRACE(name);
        const std::string scene = examplesDir() + "/" + name + ".json";
        ASSERT_TRUE(fs::exists(scene));
        const std::string png = dir_.file(std::string(name) + ".png");
        const RunResult r = runVmdsm(dir_, "render " + scene + " --dataset " + dataset(name) +
                                               " -o " + png + " --width 96 --height 96");
        ASSERT_EQ(r.status, 0) << r.err;
        EXPECT_TRUE(fs::exists(png));
        // The surface is in view and framed: some rays hit it, some miss.
        const long long hits = counter(r.out, "hits");
        EXPECT_GT(hits, 96 * 96 / 50) << r.out;
        EXPECT_LT(hits, 96 * 96) << r.out;
    }
}

TEST_F(Examples, EverySessionReplays) {
    for (const char* name : kExamples) {
        SCOPED_TRACE(name);
        const std::string session = examplesDir() + "/" + name + ".session.jsonl";
        ASSERT_TRUE(fs::exists(session));
        const std::string csv = dir_.file(std::string(name) + ".csv");
        const RunResult r = runVmdsm(dir_, "session --dataset " + dataset(name) + " --session " +
                                               session + " --width 48 --height 48 --csv " + csv +
                                               " --quiet");
        ASSERT_EQ(r.status, 0) << r.err;
        // A header and one line per frame.
        std::istringstream in(readFile(csv));
        std::string line;
        int lines = 0;
        while (std::getline(in, line)) lines += !line.empty();
        EXPECT_EQ(lines, 1 + 12) << readFile(csv);
    }
}

}  // namespace
}  // namespace vmdsm
