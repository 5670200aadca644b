// `vmdsm session`: replays a recorded interactive session (camera, isovalue, timestep per frame;
// docs/sessions.md) through the cluster — supervisor on rank 0, workers on the others, any DSM
// mode — and writes per-frame statistics as CSV and the frames on request (paper §5, Figure 9).
// Launch with `vmdsm launch --nodes N -- session …`, mpirun, or a host file.
#include <memory>

#include "app/cluster_cli.h"
#include "app/commands.h"
#include "app/deprecated_alias.h"

namespace vmdsm::app {

void addSessionCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "session",
        "Replay a recorded session (builtin:fig9 = the paper's Figure 9) over a cluster and write "
        "per-frame statistics and frames");
    auto a = std::make_shared<ClusterCliArgs>();
    auto out = std::make_shared<SessionOutputs>();
    cmd->add_option("--session", out->sessionSpec,
                    "builtin:fig9, a session file (JSON lines), or 'scene' (the scene's one view)")
        ->capture_default_str();
    cmd->add_option("--frames-subsample", out->subsample, "Replay every k-th frame only")
        ->capture_default_str();
    cmd->add_option("--max-frames", out->maxFrames, "Replay at most N frames (0: all)");
    cmd->add_option("--repeat", out->repeat,
                    "Render every frame R times (the paper's steady-state run: 20)")
        ->capture_default_str();
    cmd->add_option("--csv", out->csv, "Per-frame statistics (CSV; '-' for stdout)");
    cmd->add_option("--frames-dir", out->framesDir, "Write frames into this directory");
    cmd->add_option("--frames-every", out->framesEvery, "... every k-th session frame")
        ->capture_default_str();
    cmd->add_option("--frames-format", out->framesExt, "png | exr")->capture_default_str();
    deprecateAlias(cmd->add_option("--frames", out->framesDir), "session", "--frames-dir");
    deprecateAlias(cmd->add_option("--frame-format", out->framesExt), "session",
                   "--frames-format");
    cmd->add_option("-o,--output", out->output, "Write the last frame here");
    cmd->add_option("--save-session", out->saveSession,
                    "Write the session replayed (after subsampling) as JSON lines");
    cmd->add_option("--summary-file", out->summaryJson, "Write the run's summary as JSON");
    deprecateAlias(cmd->add_option("--summary-json", out->summaryJson), "session",
                   "--summary-file");
    addClusterRunOptions(cmd, *a);
    cmd->footer(
        "Example: vmdsm launch --nodes 5 -- session --gen rm --cube 256 --dsm page "
        "--cache-bytes 8M --csv stats.csv --frames-dir out --frames-every 20");
    cmd->callback([a, out, &exitCode] { exitCode = runSessionCommand(*a, *out); });
}

}  // namespace vmdsm::app
