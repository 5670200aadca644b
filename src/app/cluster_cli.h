// Command-line front of cluster::runCluster (src/cluster/cluster_run.h), shared by `vmdsm session`
// and the cluster path of `vmdsm render`: the volume (a dataset file or --gen), the DSM flags
// (dsm_options.h), the schedule and task geometry, the cluster flags (net_options.h), outputs.
// Main thread only.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "cluster/cluster_run.h"
#include "net/bootstrap.h"
#include "render/scene.h"

namespace vmdsm::app {

struct ClusterCliArgs {
    std::string volume;  // --dataset: the dataset file (or the scene's)
    std::string gen;     // procedural kind ("rm", …)
    std::vector<uint64_t> dims;
    int cube = 0;
    int timestep = volume::kMaxTimestep;
    uint64_t seed = 1;
    int brickEdge = 32;
    std::string scene;
    // A scene already loaded (and changed by command-line overrides: `vmdsm render`); used
    // instead of loading `scene`. Bound to the volume by makeRunOptions.
    std::optional<render::Scene> preparedScene;
    int width = 512, height = 512, tile = 16;
    double isovalue = std::numeric_limits<double>::quiet_NaN();
    std::string schedule = "dynamic";
    uint32_t tilesPerTask = 4;
    unsigned backlog = 2;
    unsigned threads = 2;
    uint32_t subtaskTiles = 1;
    std::string pixels = "rgb";
    double startTimeoutS = 180;
    double stallTimeoutS = 60;
    bool quiet = false;
    dsm::DsmOptions dsm;
    net::BootstrapOptions net;
};

void addClusterRunOptions(CLI::App* cmd, ClusterCliArgs& a);
// The part of addClusterRunOptions a command with its own volume, image, --threads and --quiet
// options adds (`vmdsm render`): scheduling and task geometry, timeouts, the DSM flags
// (dsm_options.h), the cluster flags (net_options.h).
void addClusterOnlyOptions(CLI::App* cmd, ClusterCliArgs& a);

// Fills everything but the session and the outputs; loads the scene if one was given (its
// dataset is the volume unless --dataset/--gen says otherwise).
Result<cluster::RunOptions> makeRunOptions(const ClusterCliArgs& a, render::Scene* sceneOut);

// For test programs only, before parsing: `seam` is applied to every RunOptions that
// makeRunOptions builds in this process (the lost-worker tests' program sets
// RunOptions::workerTick through it). The vmdsm program never calls this. Main thread only.
void setRunOptionsSeam(std::function<void(cluster::RunOptions&)> seam);

}  // namespace vmdsm::app

namespace vmdsm::app {

// What `vmdsm session` does, and what `vmdsm render SCENE` does when launched as a cluster
// (size > 1): `sessionSpec` "builtin:fig9", a session file, or "scene" (one frame: the scene's
// camera and isovalue). Returns the exit status (0 ok); errors are printed.
struct SessionOutputs {
    std::string sessionSpec = "builtin:fig9";
    int subsample = 1;
    int maxFrames = 0;
    int repeat = 1;
    std::string csv;
    std::string framesDir;
    int framesEvery = 1;
    std::string framesExt = "png";
    std::string output;       // the last frame
    std::string auxOutput;    // the last frame again as EXR with depth/normal/mask (needs
                              // --pixels full)
    std::string saveSession;  // the resolved session as JSON lines
    std::string summaryJson;  // run summary (frames, mean f/s, …) as JSON
};
int runSessionCommand(const ClusterCliArgs& a, const SessionOutputs& out);

}  // namespace vmdsm::app
