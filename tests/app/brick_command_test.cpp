// `vmdsm brick` and `vmdsm info` end to end, run as a user would: every importer on the real
// datasets (skipped with a message where ../shared/datasets, or $VMDSM_DATASETS_DIR, is absent),
// a progress bar on a terminal (a pseudo-terminal here) and none in a pipe, and bad input: each
// case exits with status 1, prints one error naming the file and the reason, and leaves nothing
// in the output directory. Also a full disk (a small tmpfs, as root), a read-only directory, and
// an interrupted run (SIGINT while writing).
#include <gtest/gtest.h>
#include <fcntl.h>
#include <pty.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "testutil/datasets.h"
#include "testutil/files.h"
#include "testutil/programs.h"
#include "volume/bricked_volume.h"

namespace vmdsm::volume {
namespace {

namespace fs = std::filesystem;

using namespace vmdsm::testutil;  // TempDir, readFile, runVmdsm, ... (tests/testutil)

// Runs `vmdsm ARGV...` on a pseudo-terminal; returns the exit status and everything it printed.
RunResult vmdsmOnTerminal(const std::vector<std::string>& args) {
    int master = -1;
    const pid_t pid = ::forkpty(&master, nullptr, nullptr, nullptr);
    if (pid < 0) return {-2, "", std::string("forkpty: ") + std::strerror(errno)};
    if (pid == 0) execVmdsm(args);
    std::string out;
    char buf[4096];
    for (;;) {
        const ssize_t n = ::read(master, buf, sizeof buf);
        if (n > 0) {
            out.append(buf, size_t(n));
        } else if (n < 0 && errno == EINTR) {
            continue;
        } else {
            break;  // EIO once the child has exited and closed the terminal
        }
    }
    ::close(master);
    int status = 0;
    ::waitpid(pid, &status, 0);
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out, ""};
}

// x + 3y + 7z mod 251 as uint8, x fastest.
std::string rampBytes(uint64_t X, uint64_t Y, uint64_t Z) {
    std::string b(X * Y * Z, '\0');
    for (uint64_t z = 0; z < Z; ++z)
        for (uint64_t y = 0; y < Y; ++y)
            for (uint64_t x = 0; x < X; ++x) b[x + X * (y + Y * z)] = char((x + 3 * y + 7 * z) % 251);
    return b;
}

// A time series (several inputs) draws one bar over every step's bytes, not one per step.
TEST(BrickCommand, ATimeSeriesDrawsOneProgressBarOverAllSteps) {
    TempDir dir;
    for (int t = 0; t < 3; ++t)
        writeFile(dir.file("s" + std::to_string(t) + ".raw"), rampBytes(128, 128, 64));
    const RunResult t = vmdsmOnTerminal({"brick", dir.file("s0.raw"), dir.file("s1.raw"),
                                         dir.file("s2.raw"), "--dims", "128", "128", "64",
                                         "--type", "uint8", "-o", dir.file("s.vmdsm")});
    if (t.status == -2) GTEST_SKIP() << "no pseudo-terminal here: " << t.err;
    ASSERT_EQ(t.status, 0) << t.out;
    EXPECT_NE(t.out.find("bricked 3.0 MiB"), std::string::npos) << t.out;
    EXPECT_EQ(t.out.find("/ 1.0 MiB"), std::string::npos) << t.out;
    EXPECT_EQ(t.out.find("bricked 1.0 MiB"), std::string::npos) << t.out;
    EXPECT_NE(t.out.find("(timestep 0 of 3 timesteps)"), std::string::npos) << t.out;
}

TEST(BrickCommand, EveryImporterOnTheRealDatasets) {
    const std::string d = datasetsDir();
    VMDSM_REQUIRE_DATASET(d + "/betagal_cryoem_float32/betaGal.mrc");
    TempDir dir;
    const std::string beta = d + "/betagal_cryoem_float32/betaGal.mrc";
    writeFile(dir.file("beta.nhdr"),
         "NRRD0004\ntype: float\ndimension: 3\nsizes: 100 100 100\nencoding: raw\nendian: little\n"
         "byte skip: 1024\ndata file: " + beta + "\n");
    writeFile(dir.file("beta.mhd"),
         "ObjectType = Image\nNDims = 3\nDimSize = 100 100 100\nElementType = MET_FLOAT\n"
         "HeaderSize = 1024\nElementDataFile = " + beta + "\n");
    struct Case {
        std::string args, dims, type, format;
    };
    const Case cases[] = {
        {d + "/bonsai_ct_uint8/bonsai.nii.gz", "256 x 256 x 256", "uint8", "nifti"},
        {d + "/lidc_chest_ct_uint8/lidc2_256x256x133_uint8.raw.gz --dims 256 256 133 --type uint8",
         "256 x 256 x 133", "uint8", "raw"},
        {d + "/headsq_ct_int16/headsq_64x64x93_int16_le.raw.gz --dims 64 64 93 --type int16 "
             "--endian little --spacing 3.2 3.2 1.5",
         "64 x 64 x 93", "int16", "raw"},
        {d + "/ironprot_uint8/ironProt.vtk", "68 x 68 x 68", "uint8", "vtk"},
        {beta, "100 x 100 x 100", "float32", "mrc"},
        {dir.file("beta.nhdr"), "100 x 100 x 100", "float32", "nrrd"},
        {dir.file("beta.mhd") + " --threads 1 --memory 256M", "100 x 100 x 100", "float32", "metaimage"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.args);
        if (!fs::exists(c.args.substr(0, c.args.find(' ')))) {
            ADD_FAILURE() << "dataset missing while its folder exists";
            continue;
        }
        const std::string out = dir.file("out.vmdsm");
        const RunResult r = runVmdsm("brick " + c.args + " -o " + out);
        ASSERT_EQ(r.status, 0) << r.err;
        EXPECT_NE(r.out.find(out + ": " + c.dims + " " + c.type), std::string::npos) << r.out;
        EXPECT_EQ(r.err.find('\r'), std::string::npos) << "progress bar drawn into a file";
        EXPECT_EQ(r.err.find('\033'), std::string::npos) << "escape sequence in a file";
        auto v = BrickedVolume::open(out);
        ASSERT_TRUE(v.ok()) << v.message();
        EXPECT_EQ(v->header().provenance["format"], c.format);
    }
    // The mrc's value range is the README's DMIN/DMAX.
    auto v = BrickedVolume::open(dir.file("out.vmdsm"));
    ASSERT_TRUE(v.ok());
    EXPECT_NEAR(v->header().valueMin, -0.052969, 1e-6);
    EXPECT_NEAR(v->header().valueMax, 0.196958, 1e-6);
    EXPECT_EQ(sortedFiles(dir), (std::vector<std::string>{"beta.mhd", "beta.nhdr", "out.vmdsm"}));
}

TEST(BrickCommand, ProgressBarOnATerminalOnly) {
    TempDir dir;
    writeFile(dir.file("v.raw"), rampBytes(70, 65, 130));
    const std::vector<std::string> args = {"brick", dir.file("v.raw"), "--dims", "70", "65", "130",
                                           "--type", "uint8", "-o", dir.file("t.vmdsm")};
    const RunResult t = vmdsmOnTerminal(args);
    if (t.status == -2) GTEST_SKIP() << "no pseudo-terminal here: " << t.err;
    ASSERT_EQ(t.status, 0) << t.out;
    // The bar redraws in place (carriage return, erase line) and is erased at the end.
    EXPECT_NE(t.out.find("\r\033[K"), std::string::npos) << t.out;
    EXPECT_NE(t.out.find("raw 70x65x130 uint8"), std::string::npos) << t.out;
    EXPECT_NE(t.out.find("t.vmdsm: 70 x 65 x 130 uint8"), std::string::npos) << t.out;
    auto q = args;
    q.push_back("--quiet");
    const RunResult tq = vmdsmOnTerminal(q);
    ASSERT_EQ(tq.status, 0) << tq.out;
    EXPECT_TRUE(tq.out.empty()) << "--quiet printed: " << tq.out;

    const RunResult p = runVmdsm("brick " + dir.file("v.raw") + " --dims 70 65 130 --type uint8 -o " +
                              dir.file("p.vmdsm") + " 2>&1 | cat");
    ASSERT_EQ(p.status, 0);
    EXPECT_EQ(p.out.find('\r'), std::string::npos) << p.out;
    EXPECT_EQ(p.out.find('\033'), std::string::npos) << p.out;
    EXPECT_NE(p.out.find("p.vmdsm: 70 x 65 x 130 uint8"), std::string::npos) << p.out;
    EXPECT_EQ(readFile(dir.file("t.vmdsm")).substr(65536), readFile(dir.file("p.vmdsm")).substr(65536))
        << "the same input gave different bricks";
}

TEST(BrickCommand, BadInputFailsClearlyAndLeavesNothing) {
    TempDir dir;
    const std::string ramp = rampBytes(20, 30, 40);
    writeFile(dir.file("v.raw"), ramp);
    writeFile(dir.file("trunc.raw"), ramp.substr(0, ramp.size() - 1));
    const std::string nrrd = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 20 30 40\nencoding: ";
    writeFile(dir.file("bz.nrrd"), nrrd + "bzip2\n\n" + ramp);
    writeFile(dir.file("cut.nrrd"), nrrd + "raw\n\n" + ramp.substr(0, 5000));
    std::vector<float> f(4 * 4 * 4, 1.5f);
    f[1 + 4 * (2 + 4 * 3)] = NAN;
    f[3] = INFINITY;
    writeFile(dir.file("nan.raw"), std::string(reinterpret_cast<const char*>(f.data()), f.size() * 4));
    writeFile(dir.file("noise.bin"), "this is not a volume file at all\n");
    const std::vector<std::string> inputs = sortedFiles(dir);

    const std::string o = " -o " + dir.file("out.vmdsm");
    struct Case {
        std::string args;
        std::vector<std::string> message;
    };
    // One case per kind of bad input (every program start costs about a second here; the
    // library tests cover the variants).
    const Case cases[] = {
        {"brick " + dir.file("trunc.raw") + " --dims 20 30 40 --type uint8" + o,
         {"trunc.raw", "truncated", "23999 bytes"}},
        {"brick " + dir.file("v.raw") + " --dims 10 30 20 --type uint16" + o,
         {"v.raw", "size mismatch", "wrong dims, type or offset?"}},
        {"brick " + dir.file("v.raw") + " --dims 4294967296 4294967296 4294967296 --type uint8" + o,
         {"v.raw", "overflow 64 bits"}},
        {"brick " + dir.file("bz.nrrd") + o, {"bz.nrrd", "unsupported encoding 'bzip2'"}},
        {"brick " + dir.file("cut.nrrd") + o, {"cut.nrrd", "truncated"}},
        {"brick " + dir.file("nan.raw") + " --dims 4 4 4 --type float32" + o,
         {"nan.raw", "voxel (3, 0, 0) = inf", "--nan-to"}},
        {"brick " + dir.file("noise.bin") + o, {"noise.bin", "needs its dims and voxel type"}},
        {"brick " + dir.file("missing.nii") + o, {"missing.nii", "no such file"}},
        {"brick " + dir.file("v.raw") + " --dims 20 30 40 --type uint8 -o " + dir.file("no/dir/x.vmdsm"),
         {"x.vmdsm", "does not exist"}},
        {"brick " + dir.file("v.raw") + " --dims 20 30 40 --type uint8 -o " + dir.file("v.raw"),
         {"v.raw", "overwrite the input"}},
        {"brick " + dir.file("v.raw") + " --dims 20 30 40 --type uint8 --memory 1M" + o,
         {"v.raw", "memory bound", "allow at least"}},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.args);
        const RunResult r = runVmdsm(c.args);
        EXPECT_EQ(r.status, 1);
        EXPECT_EQ(r.err.rfind("vmdsm brick: error: ", 0), 0u) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one line: " << r.err;
        for (const std::string& m : c.message) EXPECT_NE(r.err.find(m), std::string::npos) << r.err;
        EXPECT_EQ(sortedFiles(dir), inputs) << "a failed run left something behind";
    }
    // NaN and Inf mapped to a stated value instead.
    const RunResult m = runVmdsm("brick " + dir.file("nan.raw") + " --dims 4 4 4 --type float32 --nan-to -7" + o);
    ASSERT_EQ(m.status, 0) << m.err;
    EXPECT_NE(m.err.find("2 NaN/Inf voxels stored as -7"), std::string::npos) << m.err;
    auto v = BrickedVolume::open(dir.file("out.vmdsm"));
    ASSERT_TRUE(v.ok()) << v.message();
    EXPECT_EQ(v->voxel(3, 0, 0), -7);
    EXPECT_EQ(v->voxel(1, 2, 3), -7);
    EXPECT_EQ(v->voxel(0, 0, 0), 1.5);
    EXPECT_EQ(v->header().valueMin, -7);
    EXPECT_EQ(v->header().provenance["non_finite_mapped_count"], 2);
}

TEST(BrickCommand, FullDiskAndReadOnlyOutput) {
    if (::geteuid() != 0) GTEST_SKIP() << "mounting a small tmpfs needs root; not run";
    TempDir dir;
    writeFile(dir.file("v.raw"), rampBytes(100, 100, 100));  // 128^3 bytes of bricks: > 1 MiB
    const std::string small = dir.file("small"), ro = dir.file("ro");
    fs::create_directories(small);
    fs::create_directories(ro);
    if (::mount("tmpfs", small.c_str(), "tmpfs", 0, "size=1m") != 0)
        GTEST_SKIP() << "cannot mount a 1 MiB tmpfs (" << std::strerror(errno) << "); not run";
    struct Unmount {
        std::string p;
        ~Unmount() { ::umount(p.c_str()); }
    } u1{small};
    const RunResult r = runVmdsm("brick " + dir.file("v.raw") + " --dims 100 100 100 --type uint8 -o " +
                              small + "/out.vmdsm");
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find("out.vmdsm"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
    EXPECT_TRUE(fs::is_empty(small)) << "a run on a full disk left a file";
    // The same from `vmdsm gen`.
    const RunResult g = runVmdsm("gen rm --size 128 --quiet -o " + small + "/rm.vmdsm");
    EXPECT_EQ(g.status, 1);
    EXPECT_NE(g.err.find("rm.vmdsm"), std::string::npos) << g.err;
    EXPECT_NE(g.err.find("No space left on device"), std::string::npos) << g.err;
    EXPECT_TRUE(fs::is_empty(small)) << "gen on a full disk left a file";

    if (::mount("tmpfs", ro.c_str(), "tmpfs", MS_RDONLY, "size=1m") != 0)
        GTEST_SKIP() << "cannot mount a read-only tmpfs (" << std::strerror(errno) << ")";
    Unmount u2{ro};
    const RunResult w = runVmdsm("brick " + dir.file("v.raw") + " --dims 100 100 100 --type uint8 -o " +
                              ro + "/out.vmdsm");
    EXPECT_EQ(w.status, 1);
    EXPECT_NE(w.err.find("out.vmdsm"), std::string::npos) << w.err;
    EXPECT_NE(w.err.find("Read-only file system"), std::string::npos) << w.err;
}

// Starts `vmdsm ARGS`, waits until its temporary output appears in `dir`, sends SIGINT, and
// returns the wait status. -1 if the temporary never appeared (the run ended first).
int interruptWhenWriting(const std::vector<std::string>& args, const TempDir& dir) {
    const pid_t pid = ::fork();
    if (pid == 0) {
        const int null = ::open("/dev/null", O_WRONLY);
        ::dup2(null, 1);
        ::dup2(null, 2);
        execVmdsm(args);
    }
    bool seen = false;
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (!seen && std::chrono::steady_clock::now() < until) {
        for (const std::string& f : sortedFiles(dir)) seen |= f.find(".tmp-") != std::string::npos;
        if (!seen) {
            int st = 0;
            if (::waitpid(pid, &st, WNOHANG) == pid) return -1;
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
    }
    ::kill(pid, SIGINT);
    int status = 0;
    ::waitpid(pid, &status, 0);
    return status;
}

TEST(BrickCommand, InterruptedRunLeavesNothing) {
    TempDir dir;
    // A sparse 512 MiB input (reads as zeros, takes no disk): several seconds of bricking.
    ASSERT_NO_FATAL_FAILURE(writeSparseFile(dir.file("big.raw"), off_t(512) << 20));
    int st = interruptWhenWriting({"brick", dir.file("big.raw"), "--dims", "1024", "1024", "512",
                                   "--type", "uint8", "--threads", "1", "-o", dir.file("big.vmdsm")},
                                  dir);
    ASSERT_NE(st, -1) << "the run ended before its temporary file was seen";
    EXPECT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGINT) << "status " << st;
    EXPECT_EQ(sortedFiles(dir), std::vector<std::string>{"big.raw"});

    st = interruptWhenWriting({"gen", "rm", "--size", "512", "--threads", "1", "-o",
                               dir.file("rm.vmdsm")},
                              dir);
    ASSERT_NE(st, -1) << "the run ended before its temporary file was seen";
    EXPECT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGINT) << "status " << st;
    EXPECT_EQ(sortedFiles(dir), std::vector<std::string>{"big.raw"});
}

TEST(BrickCommand, PeakResidentMemoryStaysWithinTheBound) {
    // A sparse 384 MiB input (zeros, no disk) bricked under --memory 256M: the whole process's
    // peak resident size (code and shared libraries, mapped input, macrocells) stays below it.
    TempDir dir;
    ASSERT_NO_FATAL_FAILURE(writeSparseFile(dir.file("in.raw"), off_t(384) << 20));
    const uint64_t bound = uint64_t(256) << 20;
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        const int null = ::open("/dev/null", O_WRONLY);
        ::dup2(null, 1);
        ::execl(VMDSM_BINARY, VMDSM_BINARY, "brick", dir.file("in.raw").c_str(), "--dims", "512",
                "512", "1536", "--type", "uint8", "--memory", "256M", "--quiet", "-o",
                dir.file("out.vmdsm").c_str(), static_cast<char*>(nullptr));
        ::_exit(127);
    }
    int status = 0;
    rusage ru{};
    ASSERT_EQ(::wait4(pid, &status, 0, &ru), pid);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status;
    const uint64_t peak = uint64_t(ru.ru_maxrss) * 1024;
    EXPECT_LE(peak, bound) << "peak resident " << (peak >> 20) << " MiB";
    auto v = BrickedVolume::readHeader(dir.file("out.vmdsm"));
    ASSERT_TRUE(v.ok()) << v.message();
    const auto& b = v->provenance["bricker"];
    EXPECT_LE(b["memory_planned"].get<uint64_t>(), bound);
    EXPECT_GE(b["memory_planned"].get<uint64_t>(), peak) << "the plan undercounts what was resident";
}

TEST(InfoCommand, PrintsHeaderRangeBricksAndMacrocells) {
    TempDir dir;
    writeFile(dir.file("v.raw"), rampBytes(17, 33, 65));
    ASSERT_EQ(runVmdsm("brick " + dir.file("v.raw") + " --dims 17 33 65 --type uint8 --spacing 1 2 3 "
                    "--quiet -o " + dir.file("v.vmdsm")).status, 0);
    const RunResult r = runVmdsm("info " + dir.file("v.vmdsm") + " --isovalue 100");
    ASSERT_EQ(r.status, 0) << r.err;
    for (const char* s : {"dims         17 x 33 x 65  (36465 voxels, uint8)", "spacing      1 2 3",
                          "value range  [0, 250]", "1 x 2 x 3 = 6 level-3 bricks of 32^3 voxels",
                          "padded dims  32 x 64 x 96", "macrocells   3 levels, bottom 8^3 cells",
                          "level 0    2 x 4 x 8", "span isovalue 100", "\"format\":\"raw\"",
                          "to world     spacing only, no orientation in the input",
                          "M row 1    0 2 0 0", "M row 2    0 0 3 0"})
        EXPECT_NE(r.out.find(s), std::string::npos) << "missing '" << s << "' in\n" << r.out;
    const RunResult j = runVmdsm("info --json " + dir.file("v.vmdsm"));
    ASSERT_EQ(j.status, 0) << j.err;
    auto h = nlohmann::json::parse(j.out, nullptr, false);
    ASSERT_FALSE(h.is_discarded()) << j.out;
    EXPECT_EQ(h["dims"], (nlohmann::json{17, 33, 65}));
    EXPECT_EQ(h["voxel_type"], "uint8");

    // Bad datasets: missing, truncated, an unfinished temporary (no magic yet).
    const std::string good = readFile(dir.file("v.vmdsm"));
    writeFile(dir.file("cut.vmdsm"), good.substr(0, good.size() - 100));
    std::string unfinished = good;
    std::memset(unfinished.data(), 0, 16);  // a left-over temporary has no magic yet
    writeFile(dir.file("x.vmdsm.tmp-1-0"), unfinished);
    struct Case {
        std::string file, message;
    };
    for (const Case& c : {Case{"none.vmdsm", "No such file"}, Case{"cut.vmdsm", "bytes but its header says"},
                          Case{"x.vmdsm.tmp-1-0", "unfinished"}}) {
        SCOPED_TRACE(c.file);
        const RunResult b = runVmdsm("info " + dir.file(c.file));
        EXPECT_EQ(b.status, 1);
        EXPECT_EQ(b.err.rfind("vmdsm info: error: " + dir.file(c.file), 0), 0u) << b.err;
        EXPECT_NE(b.err.find(c.message), std::string::npos) << b.err;
    }
}

TEST(Help, BrickGenAndInfoExplainThemselves) {
    const RunResult b = runVmdsm("brick --help");
    EXPECT_EQ(b.status, 0);
    for (const char* s : {"--dims", "--type", "--endian", "--skip", "--memory", "--threads", "--nan-to",
                          "--format", "--quiet", "nrrd", "mhd", "nifti", "vtk", "mrc", "Examples",
                          "docs/formats.md", "terminal"})
        EXPECT_NE(b.out.find(s), std::string::npos) << "brick --help lacks '" << s << "'";
    const RunResult g = runVmdsm("gen --help");
    EXPECT_EQ(g.status, 0);
    for (const char* s : {"--timestep", "--seed", "--dims", "--size", "--type", "--stats", "sphere",
                          "torus", "marschner-lobb", "Examples", "docs/generators.md"})
        EXPECT_NE(g.out.find(s), std::string::npos) << "gen --help lacks '" << s << "'";
    const RunResult i = runVmdsm("info --help");
    EXPECT_EQ(i.status, 0);
    for (const char* s : {"--json", "--isovalue", "Examples", "docs/formats.md"})
        EXPECT_NE(i.out.find(s), std::string::npos) << "info --help lacks '" << s << "'";
}

}  // namespace
}  // namespace vmdsm::volume
