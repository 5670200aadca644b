// `vmdsm gen` end to end: the program writes files that BrickedVolume reads back with the voxels
// of the same ProceduralVolume, byte-identical for any thread count, and rejects bad flags with
// a clear message and a non-zero exit, leaving nothing behind.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "testutil/files.h"
#include "testutil/programs.h"
#include "volume/bricked_volume.h"
#include "volume/procedural.h"

namespace vmdsm::volume {
namespace {

namespace fs = std::filesystem;

using namespace vmdsm::testutil;  // TempDir, readFile, runVmdsm, ... (tests/testutil)

// The test program's directory, removed with everything in it when the program exits.
const fs::path& tempDir() {
    static TempDir dir;
    return dir.path();
}

TEST(GenCommand, WritesAVolumeThatReadsBackWithTheSameVoxels) {
    const std::string path = (tempDir() / "rm.vmdsm").string();
    const RunResult r = runVmdsm("gen rm --dims 40 70 33 --timestep 180 --seed 5 --threads 3 -o " + path);
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.err.find("wrote " + path), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find('\r'), std::string::npos) << "progress bar drawn into a pipe";
    auto f = BrickedVolume::open(path);
    ASSERT_TRUE(f.ok()) << f.message();
    GenSpec s;
    s.kind = "rm";
    s.dims = {40, 70, 33};
    s.timestep = 180;
    s.seed = 5;
    auto v = ProceduralVolume::create(s);
    ASSERT_TRUE(v.ok()) << v.message();
    for (uint64_t x = 0; x < 40; ++x)
        for (uint64_t y = 0; y < 70; ++y)
            for (uint64_t z = 0; z < 33; ++z)
                ASSERT_EQ(f->voxel(x, y, z), (*v)->voxel(x, y, z)) << x << "," << y << "," << z;
    const auto& p = f->header().provenance;
    EXPECT_EQ(p["kind"], "rm");
    EXPECT_EQ(p["timestep"], 180);
    EXPECT_EQ(p["seed"], 5);
    ASSERT_TRUE(p.contains("command"));
    // The recorded command regenerates the same file, byte for byte.
    const std::string again = (tempDir() / "again.vmdsm").string();
    const std::string cmd = p["command"].get<std::string>();
    ASSERT_EQ(cmd.rfind("vmdsm gen ", 0), 0u) << cmd;
    const RunResult r2 = runVmdsm(cmd.substr(6) + " --threads 1 --quiet -o " + again);
    ASSERT_EQ(r2.status, 0) << r2.err;
    EXPECT_TRUE(r2.err.empty()) << r2.err;
    EXPECT_EQ(readFile(again), readFile(path));
}

TEST(GenCommand, EveryKindAndTypeWrites) {
    const std::string path = (tempDir() / "k.vmdsm").string();
    for (const char* args : {"sphere --size 20 --type float32 --radius 6",
                             "torus --dims 30 31 12 --type int16 --minor-radius 3",
                             "ml --size 41", "marschner-lobb --size 17 --type uint16",
                             "--size 24 --timestep 0 --brick-levels 2 2 2"}) {
        SCOPED_TRACE(args);
        const RunResult r = runVmdsm(std::string("gen ") + args + " --quiet -o " + path);
        ASSERT_EQ(r.status, 0) << r.err;
        auto f = BrickedVolume::open(path);
        ASSERT_TRUE(f.ok()) << f.message();
    }
    auto ml = BrickedVolume::readHeader(path.substr(0, path.size()));
    ASSERT_TRUE(ml.ok());
    EXPECT_EQ(ml->shape, (BrickShape{2, 2, 2}));
}

TEST(GenCommand, StatsWithoutAnOutputFile) {
    const RunResult r = runVmdsm("gen rm --size 64 --timestep 0 --stats");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("crossing cells"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("column crossings     1.000"), std::string::npos) << r.out;
    const RunResult j = runVmdsm("gen rm --size 32 --json");
    ASSERT_EQ(j.status, 0) << j.err;
    auto parsed = nlohmann::json::parse(j.out, nullptr, false);
    ASSERT_FALSE(parsed.is_discarded()) << j.out;
    EXPECT_TRUE(parsed.contains("accesses_per_ray"));
}

TEST(GenCommand, BadFlagsFailClearlyAndLeaveNothing) {
    const fs::path dir = tempDir() / "bad";
    fs::create_directories(dir);
    const std::string out = (dir / "x.vmdsm").string();
    struct Case {
        std::string args, message;
    };
    const Case cases[] = {
        {"gen cube -o " + out, "unknown kind 'cube'"},
        {"gen rm --timestep 271 -o " + out, "--timestep 271 outside 0..270"},
        {"gen rm --timestep -5 -o " + out, "outside 0..270"},
        {"gen rm --dims 100000000 2 2 -o " + out, "exceeds the limit"},
        {"gen rm --dims 2000000 2000000 2000000 -o " + out, "exceeds the limit"},
        {"gen rm --dims 0 4 4 -o " + out, "dimension x is 0"},
        {"gen rm --type double -o " + out, "unknown voxel type 'double'"},
        {"gen rm --brick-levels 4 4 0 -o " + out, "outside 1..64"},
        {"gen rm --size 8 -o " + (dir / "no/such/dir/x.vmdsm").string(), "does not exist"},
        {"gen rm --size 8 -o " + dir.string(), "is a directory"},
        {"gen rm --size 8", "no output file"},
        {"gen rm --radius 3 -o " + out, "sphere and torus only"},
        {"gen sphere --size 8 --scale 0 -o " + out, "scale must not be 0"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.args);
        const RunResult r = runVmdsm(c.args);
        EXPECT_NE(r.status, 0);
        EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
    }
    EXPECT_TRUE(fs::is_empty(dir)) << "a failed run left a file behind";
}

}  // namespace
}  // namespace vmdsm::volume
