// The real `vmdsm` program over a loopback cluster:
//   * `vmdsm render SCENE` launched as a cluster (vmdsm launch, mpirun, a host file) writes
//     the same image as the one-process render of the scene, in every DSM mode, and only
//     rank 0 writes it;
//   * a session whose frames change the timestep of a procedural volume mid-session renders
//     each frame exactly as a one-process run of that timestep's volume (page and object
//     DSM, and one process), and the CSV's timestep column follows the frames;
//   * a rank that never starts is named with its host-file address; Ctrl-C leaves no
//     process, no shared-memory file and no temporary file behind.
// Images are compared as EXR (float RGB), exactly.
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <set>
#include <string>
#include <vector>

#include "image_compare.h"
#include "net/event_loop.h"
#include "render/image_io.h"
#include "testutil/files.h"
#include "testutil/programs.h"

namespace {

namespace fs = std::filesystem;
using vmdsm::testutil::freeLoopbackPort;
using vmdsm::testutil::ProgramResult;
using vmdsm::testutil::readFile;
using vmdsm::testutil::runProgram;

class ClusterCommand : public ::testing::Test {
protected:
    void SetUp() override {
        exe_ = vmdsm::testutil::vmdsmProgram();
        if (exe_.empty()) GTEST_SKIP() << "the vmdsm program is not built next to the tests";
        // Every rank runs the message layer's io_uring loop.
        if (std::string why = vmdsm::net::ioUringUnavailableReason(); !why.empty())
            GTEST_SKIP() << "io_uring unavailable: " << why;
        dir_ = vmdsm::testutil::freshTestDirectory("vmdsm-cmd-test");
    }
    void TearDown() override {
        if (!dir_.empty()) fs::remove_all(dir_);
    }

    ProgramResult run(std::vector<std::string> args, const std::string& log, int seconds = 120) {
        return runProgram(args, std::chrono::seconds(seconds), (dir_ / (log + ".log")).string());
    }
    // `launcher` launch ... -- CMD: the vmdsm program, or (for --test-die-rank) the lost-worker
    // tests' program (dying_worker_node.cpp), which the launcher then starts for every rank.
    std::vector<std::string> launch(int nodes, std::vector<std::string> cmd,
                                    bool keepGoing = false, const std::string& launcher = {}) {
        std::vector<std::string> a{launcher.empty() ? exe_ : launcher, "launch", "--nodes",
                                   std::to_string(nodes), "--timeout", "100"};
        if (keepGoing) a.push_back("--keep-going");
        a.push_back("--");
        // The launcher starts this program itself: the subcommand and its arguments only.
        a.insert(a.end(), cmd.begin() + (!cmd.empty() && cmd[0] == exe_ ? 1 : 0), cmd.end());
        return a;
    }
    std::string secret() {
        const fs::path p = dir_ / "secret";
        std::ofstream(p) << "0123456789abcdef0123456789abcdef";
        fs::permissions(p, fs::perms::owner_read | fs::perms::owner_write,
                        fs::perm_options::replace);
        return p.string();
    }
    // A small bricked RM-like dataset and a scene over it (shadows and Phong on, so the effects
    // travel too).
    std::string makeScene() {
        auto g = run({exe_, "gen", "rm", "--size", "48", "--timestep", "200", "-o",
                      (dir_ / "vol.vmdsm").string(), "--quiet"},
                     "gen");
        EXPECT_EQ(g.status, 0) << g.output;
        const fs::path scene = dir_ / "scene.json";
        std::ofstream(scene) << R"({"dataset": "vol.vmdsm", "isovalue": 128,
            "camera": {"eye": [130, -60, 95], "up": [0, 0, 1], "fov": 38},
            "image": {"width": 64, "height": 48, "tile": 8},
            "effects": ["lambertian", "phong", "shadows"]})";
        return scene.string();
    }
    static vmdsm::render::Image image(const fs::path& p) {
        return vmdsm::testing::readImageOrFail(p);
    }
    static size_t lit(const vmdsm::render::Image& img) { return vmdsm::testing::litValues(img); }
    static size_t count(const std::string& s, const std::string& what) {
        size_t n = 0;
        for (size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
        return n;
    }

    std::string exe_;
    fs::path dir_;
};

// ---- vmdsm render over a cluster ------------------------------------------------------

TEST_F(ClusterCommand, RenderOverLaunchEqualsTheOneProcessImageInEveryMode) {
    const std::string scene = makeScene();
    auto ref = run({exe_, "render", scene, "-o", (dir_ / "ref.exr").string(), "--threads", "2"},
                   "ref");
    ASSERT_EQ(ref.status, 0) << ref.output;
    const auto refImg = image(dir_ / "ref.exr");
    ASSERT_GT(lit(refImg), 200u) << "the reference shows no surface";
    const std::vector<std::vector<std::string>> modes = {
        {"--dsm", "page", "--cache-bytes", "64k"},
        {"--dsm", "object", "--access", "many", "--cache-bytes", "128k", "--threads", "1"},
        {"--dsm", "replicated", "--schedule", "static"},
    };
    for (const auto& m : modes) {
        const std::string name = m[1];
        std::vector<std::string> cmd{exe_, "render", scene, "-o", (dir_ / (name + ".exr")).string(),
                                     "--quiet"};
        cmd.insert(cmd.end(), m.begin(), m.end());
        auto r = run(launch(3, cmd), name);
        ASSERT_EQ(r.status, 0) << name << ":\n" << r.output;
        // Rank 0 alone writes (the workers print nothing of the kind).
        EXPECT_EQ(count(r.output, "wrote "), 1u) << r.output;
        EXPECT_NE(r.output.find("(rank 0 of 3)"), std::string::npos) << r.output;
        const auto img = image(dir_ / (name + ".exr"));
        ASSERT_EQ(img.data.size(), refImg.data.size()) << name;
        EXPECT_TRUE(img.data == refImg.data) << name << ": differs from the one-process render";
    }
}

TEST_F(ClusterCommand, DvrOverLaunchEqualsTheOneProcessImageInEveryMode) {
    // Direct volume rendering reads far more bricks than a surface: every DSM mode and access
    // pattern must composite the same samples.
    makeScene();
    const fs::path scene = dir_ / "dvr.json";
    std::ofstream(scene) << R"({"dataset": "vol.vmdsm", "mode": "dvr",
        "camera": {"eye": [130, -60, 95], "up": [0, 0, 1], "fovy": 38},
        "image": {"width": 64, "height": 48, "tile": 8},
        "dvr": {"step": 0.7, "shading": true},
        "transfer_function": {"colormap": "viridis", "opacity": [[0, 0], [0.45, 0], [1, 0.4]]}})";
    auto ref = run({exe_, "render", scene.string(), "-o", (dir_ / "ref.exr").string(), "--threads",
                    "2"},
                   "ref");
    ASSERT_EQ(ref.status, 0) << ref.output;
    EXPECT_NE(ref.output.find("dvr+shading"), std::string::npos) << ref.output;
    const auto refImg = image(dir_ / "ref.exr");
    ASSERT_GT(lit(refImg), 200u) << "the reference shows no volume";
    const std::vector<std::vector<std::string>> modes = {
        {"--dsm", "page", "--cache-bytes", "64k"},
        {"--dsm", "object", "--access", "many", "--cache-bytes", "128k", "--threads", "1"},
        {"--dsm", "object", "--access", "1", "--cache-bytes", "128k"},
        {"--dsm", "replicated"},
    };
    for (const auto& m : modes) {
        const std::string name = m[1] + (m.size() > 3 && m[2] == "--access" ? "-" + m[3] : "");
        std::vector<std::string> cmd{exe_, "render", scene.string(), "-o",
                                     (dir_ / (name + ".exr")).string(), "--quiet"};
        cmd.insert(cmd.end(), m.begin(), m.end());
        auto r = run(launch(3, cmd), name);
        ASSERT_EQ(r.status, 0) << name << ":\n" << r.output;
        const auto img = image(dir_ / (name + ".exr"));
        ASSERT_EQ(img.data.size(), refImg.data.size()) << name;
        EXPECT_TRUE(img.data == refImg.data) << name << ": differs from the one-process render";
    }
}

TEST_F(ClusterCommand, TransparentSurfacesOverLaunchEqualTheOneProcessImageInEveryMode) {
    // Every crossing of three surfaces composited, shadows through them, 4 samples per pixel:
    // each rank reads the same cells in the same order whatever the DSM.
    makeScene();
    const fs::path scene = dir_ / "transparent.json";
    std::ofstream(scene) << R"({"dataset": "vol.vmdsm",
        "surfaces": [{"isovalue": 90, "color": [0.9, 0.8, 0.7], "opacity": 0.3},
                     {"isovalue": 128, "color": [0.9, 0.3, 0.2], "opacity": 0.5},
                     {"isovalue": 170, "color": [0.2, 0.4, 0.9]}],
        "camera": {"eye": [130, -60, 95], "up": [0, 0, 1], "fovy": 38},
        "image": {"width": 64, "height": 48, "tile": 8}, "samples_per_pixel": 4,
        "effects": ["lambertian", "phong", "shadows"]})";
    auto ref = run({exe_, "render", scene.string(), "-o", (dir_ / "ref.exr").string(), "--threads",
                    "2"},
                   "ref");
    ASSERT_EQ(ref.status, 0) << ref.output;
    EXPECT_NE(ref.output.find("lambertian+phong+shadows+transparent"), std::string::npos)
        << ref.output;
    const auto refImg = image(dir_ / "ref.exr");
    ASSERT_GT(lit(refImg), 200u) << "the reference shows no surface";
    const std::vector<std::vector<std::string>> modes = {
        {"--dsm", "page", "--cache-bytes", "64k"},
        {"--dsm", "object", "--access", "many", "--cache-bytes", "128k", "--threads", "1"},
        {"--dsm", "object", "--access", "1", "--cache-bytes", "128k"},
        {"--dsm", "replicated"},
    };
    for (const auto& m : modes) {
        const std::string name = m[1] + (m.size() > 3 && m[2] == "--access" ? "-" + m[3] : "");
        std::vector<std::string> cmd{exe_, "render", scene.string(), "-o",
                                     (dir_ / (name + ".exr")).string(), "--quiet"};
        cmd.insert(cmd.end(), m.begin(), m.end());
        auto r = run(launch(3, cmd), name);
        ASSERT_EQ(r.status, 0) << name << ":\n" << r.output;
        const auto img = image(dir_ / (name + ".exr"));
        ASSERT_EQ(img.data.size(), refImg.data.size()) << name;
        EXPECT_TRUE(img.data == refImg.data) << name << ": differs from the one-process render";
    }
}

TEST_F(ClusterCommand, RenderOverAHostFileEqualsTheOneProcessImage) {
    const std::string scene = makeScene();
    auto ref = run({exe_, "render", scene, "-o", (dir_ / "ref.exr").string()}, "ref");
    ASSERT_EQ(ref.status, 0) << ref.output;
    const fs::path hosts = dir_ / "hosts";
    {
        std::ofstream h(hosts);
        for (int r = 0; r < 3; ++r) h << "127.0.0.1:" << freeLoopbackPort() << "\n";
    }
    const std::string sec = secret();
    std::vector<std::future<ProgramResult>> ranks;
    for (int r = 0; r < 3; ++r)
        ranks.push_back(std::async(std::launch::async, [&, r] {
            return run({exe_, "render", scene, "-o", (dir_ / "hostfile.exr").string(), "--dsm",
                        "page", "--cache-bytes", "64k", "--hostfile", hosts.string(), "--rank",
                        std::to_string(r), "--secret-file", sec, "--quiet", "--start-timeout",
                        "30"},
                       "rank" + std::to_string(r), 90);
        }));
    std::vector<ProgramResult> out;
    for (auto& f : ranks) out.push_back(f.get());
    for (int r = 0; r < 3; ++r) ASSERT_EQ(out[size_t(r)].status, 0) << "rank " << r << ":\n" << out[size_t(r)].output;
    EXPECT_EQ(count(out[0].output, "wrote "), 1u) << out[0].output;
    EXPECT_EQ(count(out[1].output + out[2].output, "wrote "), 0u);
    EXPECT_TRUE(image(dir_ / "hostfile.exr").data == image(dir_ / "ref.exr").data);
}

// Every rank in its own network namespace, links shaped to 200 Mbit/s (bench/netns_cluster.py,
// what bench/compare.py --net netns uses): the host-file start across real (virtual) links.
TEST_F(ClusterCommand, RenderOverAnEmulatedNetworkEqualsTheOneProcessImage) {
    const std::string script = std::string(VMDSM_SOURCE_DIR) + "/bench/netns_cluster.py";
    auto probe = run({"python3", script, "--nodes", "3", "--prefix", "vmdsmtest", "--probe"},
                     "probe", 60);
    if (probe.status == 77)
        GTEST_SKIP() << "no network namespaces here: " << probe.output;
    ASSERT_EQ(probe.status, 0) << probe.output;
    const std::string scene = makeScene();
    auto ref = run({exe_, "render", scene, "-o", (dir_ / "ref.exr").string()}, "ref");
    ASSERT_EQ(ref.status, 0) << ref.output;
    auto r = run({"python3", script, "--nodes", "3", "--prefix", "vmdsmtest", "--rate", "200mbit",
                  "--vmdsm", exe_, "--timeout", "90", "--", "render", scene, "-o",
                  (dir_ / "netns.exr").string(), "--dsm", "page", "--cache-bytes", "64k",
                  "--quiet"},
                 "netns", 120);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_EQ(count(r.output, "wrote "), 1u) << r.output;
    EXPECT_NE(r.output.find("[0] "), std::string::npos) << r.output;
    EXPECT_TRUE(image(dir_ / "netns.exr").data == image(dir_ / "ref.exr").data);
    EXPECT_FALSE(fs::exists("/run/netns/vmdsmtest0")) << "a namespace was left behind";
}

TEST_F(ClusterCommand, RenderOverMpirunEqualsTheOneProcessImage) {
    // mpirun refuses root unless told; --oversubscribe: more ranks than cores.
    auto probe = run({"mpirun", "--allow-run-as-root", "--oversubscribe", "-np", "2", "true"},
                     "probe", 60);
    if (probe.status != 0)
        GTEST_SKIP() << "mpirun does not run here (exit " << probe.status << "): " << probe.output;
    const std::string scene = makeScene();
    auto ref = run({exe_, "render", scene, "-o", (dir_ / "ref.exr").string()}, "ref");
    ASSERT_EQ(ref.status, 0) << ref.output;
    const fs::path rendezvous = dir_ / "rank0-address";
    auto r = run({"mpirun", "--allow-run-as-root", "--oversubscribe", "-np", "3", exe_, "render",
                  scene, "-o", (dir_ / "mpi.exr").string(), "--dsm", "object", "--cache-bytes",
                  "128k", "--rendezvous", rendezvous.string(), "--secret-file", secret(),
                  "--quiet"},
                 "mpirun");
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_EQ(count(r.output, "wrote "), 1u) << r.output;
    EXPECT_NE(r.output.find("(rank 0 of 3)"), std::string::npos) << r.output;
    EXPECT_TRUE(image(dir_ / "mpi.exr").data == image(dir_ / "ref.exr").data);
    EXPECT_FALSE(fs::exists(rendezvous)) << "the rendezvous file was left behind";
}

// ---- the timestep per frame --------------------------------------------------------------

// A session of three frames whose timestep changes every frame (steps.jsonl: 0, 270, 0) on a
// procedural 64^3 RM volume, and its references: one process, one volume per timestep, no
// switching involved (ref0, ref270).
class TimestepSession : public ClusterCommand {
protected:
    void SetUp() override {
        ClusterCommand::SetUp();
        if (IsSkipped()) return;
        const std::string camera =
            R"("camera": {"eye": [150, -95, 110], "target": [31.5, 31.5, 31.5], "up": [0, 0, 1], "fovy": 38}, "isovalue": 120)";
        {
            std::ofstream s(dir_ / "steps.jsonl");
            for (int t : {0, 270, 0}) s << "{" << camera << ", \"timestep\": " << t << "}\n";
            std::ofstream(dir_ / "one.jsonl") << "{" << camera << "}\n";  // the run's --timestep
        }
        for (int t : {0, 270}) {
            auto r = run(session("ref" + std::to_string(t), "one.jsonl",
                                 {"--timestep", std::to_string(t), "--dsm", "replicated"}),
                         "ref" + std::to_string(t));
            ASSERT_EQ(r.status, 0) << r.output;
        }
        ref0 = image(dir_ / "ref0" / "frame_0000.exr");
        ref270 = image(dir_ / "ref270" / "frame_0000.exr");
        ASSERT_GT(lit(ref0), 100u);
        ASSERT_GT(lit(ref270), 100u);
        ASSERT_FALSE(ref0.data == ref270.data) << "timesteps 0 and 270 look the same";
    }
    std::vector<std::string> session(const std::string& name, const std::string& file,
                                     std::vector<std::string> extra) {
        std::vector<std::string> a{exe_, "session", "--gen", "rm", "--cube", "64", "--session",
                                   (dir_ / file).string(), "--width", "64", "--height", "48",
                                   "--tile", "8", "--frame-format", "exr", "--quiet", "--frames",
                                   (dir_ / name).string(), "--csv", (dir_ / (name + ".csv")).string()};
        a.insert(a.end(), extra.begin(), extra.end());
        return a;
    }
    // Every frame of run `name` is the one-process image of its timestep.
    void expectEveryFrameOfItsTimestep(const std::string& name) {
        const std::vector<const vmdsm::render::Image*> want{&ref0, &ref270, &ref0};
        for (int i = 0; i < 3; ++i) {
            char f[32];
            std::snprintf(f, sizeof f, "frame_%04d.exr", i);
            ASSERT_TRUE(fs::exists(dir_ / name / f)) << name << ": frame " << i << " not written";
            EXPECT_TRUE(image(dir_ / name / f).data == want[size_t(i)]->data)
                << name << " frame " << i << " is not the one-process image of its timestep";
        }
    }
    vmdsm::render::Image ref0, ref270;
};

TEST_F(TimestepSession, TimestepChangesMidSessionRenderEachFrameAsItsOwnVolume) {
    struct Config {
        std::string name;
        int nodes;
        std::vector<std::string> args;
        int startTimestep;  // the run's --timestep (default 270): frame 0 changes from it or not
    };
    for (const Config& c : std::vector<Config>{
             {"page", 3, {"--dsm", "page", "--cache-bytes", "64k", "--timestep", "200"}, 200},
             {"object", 3, {"--dsm", "object", "--access", "many", "--cache-bytes", "128k"}, 270},
             {"local", 1, {"--dsm", "page", "--cache-bytes", "64k"}, 270},
             // Rank 2 dies in frame 0: the timestep changes run without it (the supervisor
             // covers its bricks' macrocells, the others regenerate its bricks on a fault).
             {"killed", 4, {"--dsm", "page", "--cache-bytes", "64k", "--tiles-per-task", "1",
                            "--test-die-rank", "2", "--test-die-after-tiles", "5",
                            "--fetch-timeout-ms", "3000"}, 270}}) {
        std::vector<std::string> cmd = session(c.name, "steps.jsonl", c.args);
        const bool killed = c.name == "killed";
        auto r = run(c.nodes > 1 ? launch(c.nodes, cmd, killed,
                                          killed ? VMDSM_DYING_WORKER_NODE_PATH : "")
                                 : cmd,
                     c.name);
        ASSERT_EQ(r.status, 0) << c.name << ":\n" << r.output;
        EXPECT_EQ(r.output.find("note: the session asks"), std::string::npos) << r.output;
        if (c.name == "killed") {
            EXPECT_NE(r.output.find("lost worker rank 2"), std::string::npos) << r.output;
        }
        expectEveryFrameOfItsTimestep(c.name);
        // The CSV's timestep column follows the frames.
        std::istringstream csv(readFile(dir_ / (c.name + ".csv")));
        std::string line;
        std::getline(csv, line);
        std::vector<std::string> cols;
        for (size_t p = 0, q; p <= line.size(); p = q + 1) {
            q = std::min(line.find(',', p), line.size());
            cols.push_back(line.substr(p, q - p));
        }
        const size_t tcol = size_t(std::find(cols.begin(), cols.end(), "timestep") - cols.begin());
        ASSERT_LT(tcol, cols.size()) << line;
        // timestep_s: the phase's time, > 0 exactly on the frames whose timestep changed.
        const size_t scol =
            size_t(std::find(cols.begin(), cols.end(), "timestep_s") - cols.begin());
        ASSERT_LT(scol, cols.size()) << line;
        std::vector<std::string> steps;
        std::vector<double> phase;
        while (std::getline(csv, line)) {
            std::vector<std::string> v;
            for (size_t p = 0, q; p <= line.size(); p = q + 1) {
                q = std::min(line.find(',', p), line.size());
                v.push_back(line.substr(p, q - p));
            }
            if (v.size() > tcol) steps.push_back(v[tcol]);
            if (v.size() > scol) phase.push_back(std::stod(v[scol]));
        }
        EXPECT_EQ(steps, (std::vector<std::string>{"0", "270", "0"})) << c.name;
        ASSERT_EQ(phase.size(), 3u) << c.name;
        int previous = c.startTimestep;
        for (size_t i = 0; i < phase.size() && i < steps.size(); ++i) {
            const int t = std::stoi(steps[i]);
            if (t != previous)
                EXPECT_GT(phase[i], 0.0) << c.name << " frame " << i << " changed timestep";
            else
                EXPECT_EQ(phase[i], 0.0) << c.name << " frame " << i << " kept its timestep";
            previous = t;
        }
    }
}

// docs/reliability.md "A hung worker": a worker that stops (SIGSTOP) inside a timestep change
// is treated as lost after --stall-timeout, as one hung in a frame is: the supervisor covers its
// bricks' macrocells, the others drop it and regenerate its bricks, and under --keep-going the
// session goes on with every later frame written. Before, the phase waited --start-timeout and
// failed the run.
TEST_F(TimestepSession, AWorkerHungInATimestepChangeIsTreatedAsLostAndTheSessionGoesOn) {
    const auto t0 = std::chrono::steady_clock::now();
    auto r = run(launch(4,
                        session("hung", "steps.jsonl",
                                {"--dsm", "page", "--cache-bytes", "64k", "--timestep", "200",
                                 "--test-die-rank", "2", "--test-hang-in-timestep",
                                 "--stall-timeout", "2", "--start-timeout", "40",
                                 "--fetch-timeout-ms", "30000"}),
                        true, VMDSM_DYING_WORKER_NODE_PATH),
                 "hung");
    const auto took = std::chrono::steady_clock::now() - t0;
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("hanging in the change to timestep 0"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("timestep change: lost worker rank 2"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("hung, treated as lost"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("dropping the connection to it"), std::string::npos) << r.output;
    // Only rank 2 was given up on, not the others waiting with it.
    EXPECT_EQ(r.output.find("lost worker rank 1"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("lost worker rank 3"), std::string::npos) << r.output;
    // Neither the 40 s start timeout nor a 30 s fetch timeout was waited out.
    EXPECT_LT(took, std::chrono::seconds(30)) << r.output;
    expectEveryFrameOfItsTimestep("hung");
}

// The other side: a worker whose main thread is busy in a timestep change for longer than the
// stall timeout (regenerating is slow) still beats from its heartbeat thread and is waited for,
// not given up on.
TEST_F(TimestepSession, AWorkerBusyInASlowTimestepChangeIsNotTakenForHung) {
    auto r = run(launch(3,
                        session("slow", "steps.jsonl",
                                {"--dsm", "page", "--cache-bytes", "64k", "--timestep", "200",
                                 "--test-die-rank", "2", "--test-slow-timestep-ms", "2500",
                                 "--stall-timeout", "1"}),
                        false, VMDSM_DYING_WORKER_NODE_PATH),
                 "slow");
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("busy for 2500 ms in the change to timestep 0"), std::string::npos)
        << r.output;
    EXPECT_EQ(r.output.find("lost worker"), std::string::npos) << r.output;
    expectEveryFrameOfItsTimestep("slow");
}

TEST_F(ClusterCommand, ADatasetFileKeepsItsOneTimestepAndSaysSo) {
    makeScene();
    std::ofstream(dir_ / "s.jsonl")
        << R"({"camera": {"eye": [130, -60, 95], "target": [23.5, 23.5, 23.5]}, "isovalue": 128, "timestep": 5})"
        << "\n";
    auto r = run(launch(2, {exe_, "session", "--volume", (dir_ / "vol.vmdsm").string(),
                            "--session", (dir_ / "s.jsonl").string(), "--width", "32",
                            "--height", "32", "--dsm", "replicated"}),
                 "file");
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("note: the session asks for timestep 5"), std::string::npos)
        << r.output;
}

// ---- start-up and Ctrl-C ---------------------------------------------------------------

TEST_F(ClusterCommand, ARankThatNeverStartsIsNamedWithItsAddress) {
    const int p0 = freeLoopbackPort(), p1 = freeLoopbackPort(), p2 = freeLoopbackPort();
    const fs::path hosts = dir_ / "hosts";
    std::ofstream(hosts) << "127.0.0.1:" << p0 << "\n127.0.0.1:" << p1 << "\n127.0.0.1:" << p2
                         << "\n";
    const std::string sec = secret();
    auto rank = [&](int r) {
        return std::async(std::launch::async, [&, r] {
            return run({exe_, "session", "--gen", "rm", "--cube", "32", "--hostfile",
                        hosts.string(), "--rank", std::to_string(r), "--secret-file", sec,
                        "--start-timeout", "4", "--quiet"},
                       "rank" + std::to_string(r), 60);
        });
    };
    auto r0 = rank(0), r1 = rank(1);  // rank 2 never starts
    const ProgramResult a = r0.get(), b = r1.get();
    EXPECT_NE(a.status, 0) << a.output;
    const std::string want = "never heard from rank 2 (127.0.0.1:" + std::to_string(p2) +
                             " in the host file)";
    EXPECT_NE(a.output.find(want), std::string::npos) << a.output;
    EXPECT_NE(a.output.find("connected: rank 1 at 127.0.0.1:" + std::to_string(p1)),
              std::string::npos)
        << a.output;
    EXPECT_EQ(a.output.find("never heard from rank 1"), std::string::npos) << a.output;
    EXPECT_NE(b.status, 0) << b.output;
}

TEST_F(ClusterCommand, CtrlCLeavesNoProcessSharedMemoryOrTemporaryFile) {
    const std::string tag = "ctrlc-files-" + std::to_string(getpid());
    const auto shmBefore = vmdsm::testutil::snapshotSharedMemory();
    const fs::path frames = dir_ / tag;
    // Every process of the run gets a temporary directory of its own (TMPDIR): it must be empty
    // afterwards.
    const fs::path tmp = dir_ / "tmp";
    fs::create_directories(tmp);
    std::vector<std::string> a = launch(3, {exe_, "session", "--gen", "rm", "--cube", "48",
                                            "--width", "48", "--height", "48", "--dsm", "page",
                                            "--page-resolve", "continue", "--cache-bytes", "64k",
                                            "--repeat", "20", "--quiet", "--frames",
                                            frames.string()});
    a.insert(a.begin(), {"env", "TMPDIR=" + tmp.string()});
    auto r = runProgram(a, std::chrono::seconds(60), (dir_ / "ctrlc.log").string(), [&](pid_t pid) {
        vmdsm::testutil::interruptWhen(
            pid,
            [&] {
                std::error_code ec;
                return fs::exists(frames / "frame_0002.png", ec);
            },
            std::chrono::seconds(40), std::chrono::milliseconds(20));
    });
    EXPECT_EQ(r.status, 128 + SIGINT) << r.output;
    vmdsm::testutil::expectNoProcessOrSharedMemoryLeft(tag, shmBefore);
    for (const auto& e : fs::directory_iterator(tmp)) ADD_FAILURE() << "left behind: " << e.path();
    // Only frames in the frames directory (no temporary names).
    for (const auto& e : fs::directory_iterator(frames))
        EXPECT_EQ(e.path().filename().string().rfind("frame_", 0), 0u) << e.path();
}

// The Ctrl-C tests' /dev/shm check blames a run only for what it added: an entry named vmdsm
// that was there before (another program's, a killed fuzz run's) is not a failure, one that
// appeared during the run is. Before the snapshot, any such entry failed both Ctrl-C tests.
TEST(SharedMemoryCheck, OnlyWhatAppearedSinceTheSnapshotIsLeftBehind) {
    const std::string pid = std::to_string(getpid());
    const fs::path before = "/dev/shm/vmdsm-check-before-" + pid;
    const fs::path after = "/dev/shm/vmdsm-check-after-" + pid;
    std::ofstream(before).put('x');
    const auto snapshot = vmdsm::testutil::snapshotSharedMemory();
    EXPECT_TRUE(snapshot.names.count(before.filename().string())) << before;
    const std::string tag = "no-process-names-this-" + pid;
    vmdsm::testutil::expectNoProcessOrSharedMemoryLeft(tag, snapshot);  // only `before`: passes
    std::ofstream(after).put('x');
    EXPECT_EQ(vmdsm::testutil::sharedMemoryAddedSince(snapshot,
                                                      vmdsm::testutil::snapshotSharedMemory()),
              std::vector<std::string>{after.filename().string()});
    EXPECT_NONFATAL_FAILURE(vmdsm::testutil::expectNoProcessOrSharedMemoryLeft(tag, snapshot),
                            after.filename().string());
    fs::remove(before);
    fs::remove(after);
}

}  // namespace
