// `vmdsm brick` of a time series, run as a user would: a printf pattern with --timesteps, a list
// and a glob make a manifest and one bricked file per timestep whose voxels and macrocells equal
// those of each input bricked alone; `vmdsm info` lists the timesteps and value ranges. Bad
// input (mismatched dims or types, a missing file in a pattern, an empty glob, a step that fails
// while streaming) exits 1 with one error naming the file and the reason, and leaves nothing.
#include <gtest/gtest.h>
#include <zlib.h>

#include <csignal>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "testutil/files.h"
#include "testutil/programs.h"
#include "volume/bricked_volume.h"
#include "volume/time_series.h"

namespace vmdsm::volume {
namespace {

namespace fs = std::filesystem;
using namespace vmdsm::testutil;

// A NRRD of X x Y x Z uint8 (or uint16 with `wide`) whose voxels depend on t.
std::string nrrd(uint64_t X, uint64_t Y, uint64_t Z, int t, bool wide = false) {
    std::string h = "NRRD0004\ntype: " + std::string(wide ? "uint16" : "uint8") +
                    "\ndimension: 3\nsizes: " + std::to_string(X) + " " + std::to_string(Y) +
                    " " + std::to_string(Z) + "\nencoding: raw\n" +
                    (wide ? "endian: little\n" : "") + "\n";
    for (uint64_t z = 0; z < Z; ++z)
        for (uint64_t y = 0; y < Y; ++y)
            for (uint64_t x = 0; x < X; ++x) {
                const uint32_t v = uint32_t(x * 7 + y * 3 + z * (uint64_t(t) + 1) + uint64_t(t));
                h += char(v & 0xff);
                if (wide) h += char(v >> 8);
            }
    return h;
}

std::string quoted(const std::string& s) { return "'" + s + "'"; }

// The voxels and macrocells of a bricked dataset file (everything but the header).
std::string payload(const std::string& path) {
    auto v = BrickedVolume::open(path);
    EXPECT_TRUE(v.ok()) << v.message();
    if (!v) return "";
    const auto& h = v->header();
    return readFile(path).substr(h.dataOffset);
}

TEST(BrickSeries, PatternMakesAManifestAndOneDatasetPerTimestep) {
    TempDir dir;
    for (int t : {0, 10, 20}) {
        char name[32];
        std::snprintf(name, sizeof name, "sim_%04d.nrrd", t);
        writeFile(dir.file(name), nrrd(40, 33, 35, t));
    }
    RunResult r = runVmdsm("brick " + quoted(dir.file("sim_%04d.nrrd")) +
                           " --timesteps 0:20:10 -o " + dir.file("sim.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("3 timesteps (0..20)"), std::string::npos) << r.out;
    auto ts = TimeSeries::open(dir.file("sim.vmdsm"));
    ASSERT_TRUE(ts.ok()) << ts.message();
    ASSERT_EQ(ts->size(), 3u);
    EXPECT_EQ(ts->steps()[1].timestep, 10);
    EXPECT_EQ(ts->steps()[2].file, "sim.t0020.vmdsm");
    EXPECT_EQ(ts->describeTimesteps(), "0..20 step 10 (3 timesteps)");
    // Each step equals its input bricked alone, voxels and macrocells.
    for (size_t i = 0; i < 3; ++i) {
        const int t = ts->steps()[i].timestep;
        char name[32];
        std::snprintf(name, sizeof name, "sim_%04d.nrrd", t);
        const std::string one = dir.file("one" + std::to_string(t) + ".vmdsm");
        ASSERT_EQ(runVmdsm("brick " + dir.file(name) + " -o " + one + " -q").status, 0);
        EXPECT_EQ(payload(ts->stepPath(i)), payload(one)) << "timestep " << t;
        auto h = BrickedVolume::readHeader(ts->stepPath(i));
        ASSERT_TRUE(h.ok());
        EXPECT_EQ(ts->steps()[i].valueMin, h->valueMin);
        EXPECT_EQ(ts->steps()[i].valueMax, h->valueMax);
        EXPECT_EQ(h->provenance["series"]["timestep"], t);
    }
    // vmdsm info lists the timesteps with their value ranges; --json prints the manifest.
    r = runVmdsm("info " + dir.file("sim.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("timesteps    0..20 step 10 (3 timesteps)"), std::string::npos) << r.out;
    char row[128];
    std::snprintf(row, sizeof row, "%8d  [%g, %g]", 10, ts->steps()[1].valueMin,
                  ts->steps()[1].valueMax);
    EXPECT_NE(r.out.find(row), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("sim.t0010.vmdsm"), std::string::npos) << r.out;
    r = runVmdsm("info --json " + dir.file("sim.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("\"vmdsm-series\""), std::string::npos);
    // A step's file is an ordinary dataset; the manifest is refused where one is needed.
    EXPECT_EQ(runVmdsm("info " + dir.file("sim.t0010.vmdsm")).status, 0);
}

TEST(BrickSeries, ListAndGlobInNaturalOrderAndOneStepAtATimeGivesTheSameFiles) {
    TempDir dir;
    for (int i : {1, 2, 10})
        writeFile(dir.file("f" + std::to_string(i) + ".nrrd"), nrrd(20, 18, 9, i));
    RunResult r = runVmdsm("brick " + quoted(dir.file("f*.nrrd")) + " -o " + dir.file("g.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    auto g = TimeSeries::open(dir.file("g.vmdsm"));
    ASSERT_TRUE(g.ok()) << g.message();
    ASSERT_EQ(g->size(), 3u);
    // Natural order: f2 before f10; timesteps 0, 1, 2.
    EXPECT_NE(g->steps()[1].source.find("f2.nrrd"), std::string::npos);
    EXPECT_NE(g->steps()[2].source.find("f10.nrrd"), std::string::npos);
    EXPECT_EQ(g->steps()[2].timestep, 2);
    // A list with its own timesteps, bricked one step at a time (one thread).
    r = runVmdsm("brick " + dir.file("f1.nrrd") + " " + dir.file("f2.nrrd") + " " +
                 dir.file("f10.nrrd") + " --timesteps 5:7 --threads 1 -o " + dir.file("l.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("1 step at a time"), std::string::npos) << r.out;
    auto l = TimeSeries::open(dir.file("l.vmdsm"));
    ASSERT_TRUE(l.ok()) << l.message();
    EXPECT_EQ(l->steps()[0].timestep, 5);
    for (size_t i = 0; i < 3; ++i) EXPECT_EQ(payload(l->stepPath(i)), payload(g->stepPath(i)));
}

TEST(BrickSeries, BadInputFailsNamingTheFileAndLeavesNothing) {
    TempDir dir;
    writeFile(dir.file("a_0.nrrd"), nrrd(20, 18, 9, 0));
    writeFile(dir.file("a_1.nrrd"), nrrd(20, 18, 8, 1));          // other dims
    writeFile(dir.file("b_0.nrrd"), nrrd(20, 18, 9, 0));
    writeFile(dir.file("b_1.nrrd"), nrrd(20, 18, 9, 1, true));    // other type
    writeFile(dir.file("c_0.nrrd"), nrrd(20, 18, 9, 0));
    writeFile(dir.file("c_2.nrrd"), nrrd(20, 18, 9, 2));          // c_1 missing
    // A gzip step whose stream is cut off: found only while streaming, after others were written.
    writeFile(dir.file("d_0.nrrd"), nrrd(20, 18, 9, 0));
    writeFile(dir.file("d_1.nrrd"), nrrd(20, 18, 9, 1));
    {
        const std::string raw = nrrd(20, 18, 9, 2);
        const std::string body = raw.substr(raw.find("\n\n") + 2);
        uLongf n = compressBound(uLong(body.size()));
        std::string z(n, '\0');
        ASSERT_EQ(compress(reinterpret_cast<Bytef*>(z.data()), &n,
                           reinterpret_cast<const Bytef*>(body.data()), uLong(body.size())), Z_OK);
        z.resize(n / 2);
        writeFile(dir.file("d_2.nrrd"), "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 20 18 9\n"
                                        "encoding: gzip\n\n" + z);
    }
    // A step placed otherwise in the world (i and j swapped): refused, the renderer places every
    // step by one transform.
    writeFile(dir.file("e_0.nrrd"), nrrd(20, 18, 9, 0));
    std::string turned = nrrd(20, 18, 9, 1);
    turned.insert(turned.find("\n\n") + 1, "space: LPS\nspace directions: (0,1,0) (1,0,0) (0,0,1)\n");
    writeFile(dir.file("e_1.nrrd"), turned);
    fs::create_directory(dir.path() / "out");
    // A manifest from an earlier run must survive a failed one untouched.
    writeFile(dir.file("out/old.vmdsm"), "old");
    const std::string out = " -o " + dir.file("out/old.vmdsm");
    struct Case {
        std::string args, expect[2];
    } cases[] = {
        {quoted(dir.file("a_%d.nrrd")) + " --timesteps 0:1" + out,
         {"a_1.nrrd (timestep 1): 20 x 18 x 8 uint8, but ",
          "a_0.nrrd (timestep 0) is 20 x 18 x 9"}},
        {dir.file("e_0.nrrd") + " " + dir.file("e_1.nrrd") + out,
         {"e_1.nrrd (timestep 1): its index-to-world transform", "placed alike in the world"}},
        {dir.file("b_0.nrrd") + " " + dir.file("b_1.nrrd") + out,
         {"b_1.nrrd (timestep 1): 20 x 18 x 9 uint16", "same dims and type"}},
        {quoted(dir.file("c_%d.nrrd")) + " --timesteps 0:2" + out,
         {"1 of 3 files do not exist", "c_1.nrrd (timestep 1)"}},
        {quoted(dir.file("nothing_*.nrrd")) + out, {"nothing_*.nrrd' matches no file", ""}},
        {dir.file("a_0.nrrd") + " " + dir.file("gone.nrrd") + out,
         {"gone.nrrd: no such file (input 2 of 2)", ""}},
        {quoted(dir.file("c_%d.nrrd")) + out, {"a printf pattern needs --timesteps", ""}},
        {dir.file("a_0.nrrd") + " --timesteps 0:3" + out,
         {"--timesteps needs a printf pattern", ""}},
        {quoted(dir.file("c_%d.nrrd")) + " --timesteps 2:0" + out, {"LAST is before FIRST", ""}},
        {quoted(dir.file("d_%d.nrrd")) + " --timesteps 0:2 --threads 1" + out,
         {"d_2.nrrd", ""}},
    };
    for (const Case& c : cases) {
        const RunResult r = runVmdsm("brick " + c.args);
        EXPECT_EQ(r.status, 1) << c.args << "\n" << r.err;
        for (const std::string& e : c.expect)
            EXPECT_NE(r.err.find(e), std::string::npos) << c.args << "\n" << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
        std::vector<std::string> left;
        for (const auto& e : fs::directory_iterator(dir.path() / "out"))
            left.push_back(e.path().filename().string());
        EXPECT_EQ(left, std::vector<std::string>{"old.vmdsm"}) << c.args;
        EXPECT_EQ(readFile(dir.file("out/old.vmdsm")), "old");
    }
}

// The volumes of a 4-D file, t = 0..T-1, in x-fastest order (uint8).
std::string volumes4d(uint64_t X, uint64_t Y, uint64_t Z, int T) {
    std::string all;
    for (int t = 0; t < T; ++t) {
        const std::string one = nrrd(X, Y, Z, t);
        all += one.substr(one.find("\n\n") + 2);
    }
    return all;
}

// A NIfTI-1 header (.nii, vox_offset 352) for X x Y x Z x T uint8.
std::string nifti4d(uint64_t X, uint64_t Y, uint64_t Z, int T) {
    std::string h(352, '\0');
    auto put16 = [&](size_t at, int16_t v) { std::memcpy(&h[at], &v, 2); };
    auto put32 = [&](size_t at, int32_t v) { std::memcpy(&h[at], &v, 4); };
    auto putf = [&](size_t at, float v) { std::memcpy(&h[at], &v, 4); };
    put32(0, 348);
    const int16_t dim[8] = {4, int16_t(X), int16_t(Y), int16_t(Z), int16_t(T), 1, 1, 1};
    for (int i = 0; i < 8; ++i) put16(40 + 2 * size_t(i), dim[i]);
    put16(70, 2);  // uint8
    put16(72, 8);
    for (int i = 0; i < 4; ++i) putf(76 + 4 * size_t(i), 1.0f);
    putf(108, 352.0f);
    putf(112, 1.0f);
    std::memcpy(&h[344], "n+1\0", 4);
    return h;
}

std::string gzipped(const std::string& bytes) {
    z_stream z{};
    EXPECT_EQ(deflateInit2(&z, 6, Z_DEFLATED, 31, 8, Z_DEFAULT_STRATEGY), Z_OK);
    std::string out(bytes.size() + 1024, '\0');
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
    z.avail_in = uInt(bytes.size());
    z.next_out = reinterpret_cast<Bytef*>(out.data());
    z.avail_out = uInt(out.size());
    EXPECT_EQ(deflate(&z, Z_FINISH), Z_STREAM_END);
    out.resize(z.total_out);
    deflateEnd(&z);
    return out;
}

TEST(BrickSeries, FourDimensionalNiftiAndNrrdImportAsSeries) {
    TempDir dir;
    const std::string data = volumes4d(20, 18, 9, 3);
    writeFile(dir.file("v.nrrd"), "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 20 18 9 3\n"
                                  "kinds: domain domain domain time\nencoding: raw\n\n" + data);
    writeFile(dir.file("v.nii"), nifti4d(20, 18, 9, 3) + data);
    writeFile(dir.file("v.nii.gz"), gzipped(nifti4d(20, 18, 9, 3) + data));
    writeFile(dir.file("g.nrrd"), "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 20 18 9 3\n"
                                  "encoding: gzip\n\n" + gzipped(data));
    for (int t = 0; t < 3; ++t)
        writeFile(dir.file("s" + std::to_string(t) + ".nrrd"), nrrd(20, 18, 9, t));
    RunResult r = runVmdsm("brick " + dir.file("s0.nrrd") + " " + dir.file("s1.nrrd") + " " +
                           dir.file("s2.nrrd") + " -o " + dir.file("ref.vmdsm"));
    ASSERT_EQ(r.status, 0) << r.err;
    auto ref = TimeSeries::open(dir.file("ref.vmdsm"));
    ASSERT_TRUE(ref.ok()) << ref.message();
    for (const char* in : {"v.nrrd", "v.nii", "v.nii.gz", "g.nrrd"}) {
        const std::string out = dir.file(std::string(in) + ".vmdsm");
        r = runVmdsm("brick " + dir.file(in) + " --timesteps 10:30:10 -o " + out);
        ASSERT_EQ(r.status, 0) << in << ": " << r.err;
        auto ts = TimeSeries::open(out);
        ASSERT_TRUE(ts.ok()) << ts.message();
        ASSERT_EQ(ts->size(), 3u) << in;
        EXPECT_EQ(ts->describeTimesteps(), "10..30 step 10 (3 timesteps)");
        for (size_t i = 0; i < 3; ++i)
            EXPECT_EQ(payload(ts->stepPath(i)), payload(ref->stepPath(i))) << in << " volume " << i;
    }
    // Bad 4-D input: a vector axis first, fewer bytes than T volumes, a range of another length.
    fs::create_directory(dir.path() / "out");
    writeFile(dir.file("vec.nrrd"), "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 3 20 18 9\n"
                                    "kinds: vector domain domain domain\nencoding: raw\n\n" +
                                        data.substr(0, 3 * 20 * 18 * 9));
    writeFile(dir.file("short.nii"), nifti4d(20, 18, 9, 3) + data.substr(0, data.size() - 1));
    struct Case {
        std::string args, expect;
    } cases[] = {
        {dir.file("vec.nrrd"), "axis 0 is of kind 'vector'"},
        {dir.file("short.nii"), "20 x 18 x 9 uint8 x 3 volumes needs 9720 bytes"},
        {dir.file("v.nii") + " --timesteps 0:5", "gives 6 timesteps for the file's 3 volumes"},
        {dir.file("v.nrrd") + " " + dir.file("s0.nrrd"), "a 4-D file (3 volumes) in a list"},
    };
    for (const Case& c : cases) {
        r = runVmdsm("brick " + c.args + " -o " + dir.file("out/x.vmdsm"));
        EXPECT_EQ(r.status, 1) << c.args;
        EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << "\n" << r.err;
        EXPECT_TRUE(fs::is_empty(dir.path() / "out")) << c.args;
    }
}

TEST(BrickSeries, SigintAfterAStepWasWrittenLeavesNothing) {
    TempDir dir;
    for (int t = 0; t < 3; ++t)
        writeSparseFile(dir.file("z" + std::to_string(t) + ".raw"), off_t(128) << 20);
    std::vector<std::string> args{vmdsmProgram(), "brick", dir.file("z0.raw"), dir.file("z1.raw"),
                                  dir.file("z2.raw"), "--dims", "512", "512", "512", "--type",
                                  "uint8", "--threads", "1", "-o", dir.file("z.vmdsm")};
    bool sawPart = false;
    auto partWritten = [&] {
        for (const auto& e : fs::directory_iterator(dir.path()))
            if (e.path().filename().string().find(".vmdsm.part-") != std::string::npos &&
                e.path().filename().string().find(".tmp-") == std::string::npos)
                return sawPart = true;
        return false;
    };
    auto interrupt = [&](pid_t pid) {
        interruptWhen(pid, partWritten, std::chrono::seconds(60), std::chrono::milliseconds(2));
    };
    const ProgramResult r =
        runProgram(args, std::chrono::seconds(120), dir.file("log"), interrupt);
    ASSERT_TRUE(sawPart) << "no step was finished before the run ended: " << r.output;
    EXPECT_EQ(r.status, 128 + SIGINT) << r.output;
    fs::remove(dir.file("log"));
    EXPECT_EQ(sortedFiles(dir), (std::vector<std::string>{"z0.raw", "z1.raw", "z2.raw"}));
}

TEST(BrickSeries, AManifestWhoseStepWasReplacedOrRemovedIsRefused) {
    TempDir dir;
    for (int t : {0, 1})
        writeFile(dir.file("s" + std::to_string(t) + ".nrrd"), nrrd(16, 16, 16, t));
    ASSERT_EQ(runVmdsm("brick " + dir.file("s0.nrrd") + " " + dir.file("s1.nrrd") + " -o " +
                       dir.file("s.vmdsm")).status, 0);
    ASSERT_TRUE(TimeSeries::open(dir.file("s.vmdsm")).ok());
    // Step 1 bricked again from another input: the manifest no longer describes it.
    ASSERT_EQ(
        runVmdsm("brick " + dir.file("s0.nrrd") + " -o " + dir.file("s.t0001.vmdsm")).status, 0);
    auto ts = TimeSeries::open(dir.file("s.vmdsm"));
    ASSERT_FALSE(ts.ok());
    EXPECT_NE(ts.message().find("s.t0001.vmdsm is not the file this series was written with"),
              std::string::npos) << ts.message();
    RunResult r = runVmdsm("info " + dir.file("s.vmdsm"));
    EXPECT_EQ(r.status, 1);
    fs::remove(dir.file("s.t0001.vmdsm"));
    ts = TimeSeries::open(dir.file("s.vmdsm"));
    ASSERT_FALSE(ts.ok());
    EXPECT_NE(ts.message().find("timestep 1: "), std::string::npos) << ts.message();
    EXPECT_NE(ts.message().find("cannot open"), std::string::npos) << ts.message();
}

}  // namespace
}  // namespace vmdsm::volume
