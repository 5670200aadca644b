// `vmdsm session`: replays a recorded interactive session (camera, isovalue, timestep per frame;
// docs/sessions.md) through the cluster — supervisor on rank 0, workers on the others, any DSM
// mode — and writes per-frame statistics as CSV and the frames on request (paper §5, Figure 9).
// Launch with `vmdsm launch --nodes N -- session …`, mpirun, or a host file.
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "app/cluster_cli.h"
#include "app/commands.h"
#include "app/deprecated_alias.h"
#include "render/scene.h"

namespace vmdsm::app {

namespace {

// The "scene" of a viewer's recording (a JSON document {"format": "vmdsm-session", ...,
// "scene": {...}, "frames": [...]}); nullopt for anything else (builtin:fig9, JSON lines, a
// document without it). Its errors name the file and the field ("s.json: scene.mode: ...").
Result<std::optional<render::Scene>> recordedScene(const std::string& spec) {
    if (spec.empty() || spec == "scene" || spec.rfind("builtin:", 0) == 0)
        return std::optional<render::Scene>{};
    std::ifstream in(spec);
    if (!in) return std::optional<render::Scene>{};  // loadSession names the missing file
    std::stringstream text;
    text << in.rdbuf();
    const nlohmann::json doc = nlohmann::json::parse(text.str(), nullptr, false);
    if (doc.is_discarded() || !doc.is_object() || !doc.contains("scene"))
        return std::optional<render::Scene>{};
    auto scene = render::parseScene(doc["scene"], spec);
    if (!scene) return fail("scene of the recording: ", scene.message());
    return std::optional<render::Scene>(std::move(*scene));
}

}  // namespace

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
    cmd->callback([a, out, &exitCode] {
        // A recording of `vmdsm view` carries its look as "scene" (docs/viewer.md): without
        // --scene it is the replay's, so the recording replays with its mode, transfer function,
        // windows, surfaces, effects and lights.
        if (a->scene.empty() && !a->preparedScene) {
            auto sc = recordedScene(out->sessionSpec);
            if (!sc) {
                std::fprintf(stderr, "vmdsm session: error: %s\n", sc.message().c_str());
                exitCode = 1;
                return;
            }
            if (*sc) a->preparedScene = std::move(**sc);
        }
        exitCode = runSessionCommand(*a, *out);
    });
}

}  // namespace vmdsm::app
