#include "app/cluster_cli.h"

#include <cmath>

#include "app/cluster_bootstrap.h"
#include "app/dataset_input.h"
#include "app/deprecated_alias.h"
#include "app/dsm_cli.h"
#include "app/net_options.h"
#include "render/image_io.h"
#include "render/scene.h"
#include "volume/bricked_volume.h"

namespace vmdsm::app {

void addClusterRunOptions(CLI::App* cmd, ClusterCliArgs& a) {
    const char* vg = "Volume";
    cmd->add_option("--dataset", a.volume,
                    "Bricked dataset (.vmdsm) to render, or a time series (the manifest vmdsm "
                    "brick writes from several inputs; frames switch its timesteps)")
        ->group(vg);
    deprecateAlias(cmd->add_option("--volume", a.volume), cmd->get_name(), "--dataset");
    cmd->add_option("--gen", a.gen,
                    "Procedural volume instead of a file: rm | sphere | torus | marschner-lobb; "
                    "every owner generates its own bricks")
        ->group(vg);
    cmd->add_option("--dims", a.dims, "--gen: dimensions X Y Z")->expected(3)->group(vg);
    cmd->add_option("--cube", a.cube, "--gen: a cube of N^3 voxels (default 256)")->group(vg);
    cmd->add_option("--timestep", a.timestep,
                    "--gen rm: time step 0..270; a time series: the timestep to start from (its "
                    "last step at or before this)")
        ->capture_default_str()
        ->group(vg);
    cmd->add_option("--seed", a.seed, "--gen rm: noise seed")->group(vg);
    cmd->add_option("--brick-edge", a.brickEdge,
                    "--gen: level-3 brick edge in voxels: 16 (4 KB for uint8), 32 (32 KB), 48 "
                    "(108 KB)")
        ->capture_default_str()
        ->group(vg);
    const char* ig = "Image";
    cmd->add_option("--scene", a.scene,
                    "Scene file (lights, effects, method, colours; its dataset if no --dataset)")
        ->group(ig);
    cmd->add_option("--width", a.width, "Image width")->capture_default_str()->group(ig);
    cmd->add_option("--height", a.height, "Image height")->capture_default_str()->group(ig);
    cmd->add_option("--tile", a.tile, "Tile edge in pixels")->capture_default_str()->group(ig);
    cmd->add_option("--isovalue", a.isovalue, "Starting isovalue (default: the volume's)")
        ->group(ig);
    cmd->add_option("--threads", a.threads, "Render threads per worker")
        ->capture_default_str()
        ->group("Scheduling");
    cmd->add_flag("-q,--quiet", a.quiet, "Less logging");
    addClusterOnlyOptions(cmd, a);
}

void addClusterOnlyOptions(CLI::App* cmd, ClusterCliArgs& a) {
    const char* sg = "Scheduling";
    cmd->add_option("--schedule", a.schedule,
                    "Task assignment: dynamic (in order, a backlog per worker), static (task t to "
                    "worker t mod W, no assignment messages) or affinity (dynamic, each worker "
                    "starting on the tiles it rendered last frame, idle ones stealing: "
                    "frame-to-frame cache coherence)")
        ->capture_default_str()
        ->group(sg);
    cmd->add_option("--tiles-per-task", a.tilesPerTask, "Tiles per task")
        ->capture_default_str()
        ->group(sg);
    cmd->add_option("--backlog", a.backlog, "Tasks queued per worker (dynamic)")
        ->capture_default_str()
        ->group(sg);
    cmd->add_option("--subtask-tiles", a.subtaskTiles, "Tiles per subtask (TaskManager)")
        ->capture_default_str()
        ->group(sg);
    cmd->add_option("--pixels", a.pixels, "Result pixels on the wire: rgb | full")
        ->capture_default_str()
        ->group(sg);
    cmd->add_option("--start-timeout", a.startTimeoutS, "Seconds to wait for every worker")
        ->capture_default_str()
        ->group(sg);
    cmd->add_option("--stall-timeout", a.stallTimeoutS,
                    "Seconds a worker may make no progress before it is treated as lost (its tasks "
                    "re-issued, its bricks read by fallback); the frame fails when none is left")
        ->capture_default_str()
        ->group(sg);
    addDsmOptions(*cmd, a.dsm);
    addClusterOptions(cmd, a.net);
}

namespace {

// setRunOptionsSeam's function; empty in the vmdsm program.
std::function<void(cluster::RunOptions&)>& runOptionsSeam() {
    static std::function<void(cluster::RunOptions&)> seam;
    return seam;
}

}  // namespace

void setRunOptionsSeam(std::function<void(cluster::RunOptions&)> seam) {
    runOptionsSeam() = std::move(seam);
}

Result<cluster::RunOptions> makeRunOptions(const ClusterCliArgs& a, render::Scene* sceneOut) {
    cluster::RunOptions o;
    o.dsm = a.dsm;
    o.threads = a.threads;
    o.tilesPerSubtask = a.subtaskTiles;
    o.quiet = a.quiet;
    o.startTimeout = std::chrono::milliseconds(int64_t(a.startTimeoutS * 1000));
    if (!a.net.hostFile.empty()) {  // for naming a rank that never joins
        auto hosts = net::readHostFile(a.net.hostFile);
        if (!hosts) return hosts.error();
        o.peerAddresses = std::move(*hosts);
    }
    auto sched = cluster::parseSchedule(a.schedule);
    if (!sched) return sched.error();
    o.schedule.schedule = *sched;
    o.schedule.tilesPerTask = std::max<uint32_t>(1, a.tilesPerTask);
    o.schedule.backlog = std::max(1u, a.backlog);
    o.schedule.stallTimeout = std::chrono::milliseconds(int64_t(a.stallTimeoutS * 1000));
    if (a.pixels == "rgb")
        o.schedule.pixels = cluster::PixelFormat::kRgbF;
    else if (a.pixels == "full")
        o.schedule.pixels = cluster::PixelFormat::kFull;
    else
        return fail("--pixels: unknown format '", a.pixels, "' (known: rgb, full)");

    render::Scene scene;
    bool haveScene = false;
    if (a.preparedScene) {
        scene = *a.preparedScene;
        haveScene = true;
    } else if (!a.scene.empty()) {
        auto s = render::loadScene(a.scene);
        if (!s) return s.error();
        scene = std::move(*s);
        haveScene = true;
    }
    if (!a.gen.empty()) {
        volume::GenSpec g;
        auto kind = volume::GenSpec::canonicalKind(a.gen);
        if (!kind) return fail("--gen: unknown kind '", a.gen, "'");
        g.kind = *kind;
        if (a.dims.size() == 3)
            g.dims = {a.dims[0], a.dims[1], a.dims[2]};
        else if (a.cube > 0)
            g.dims = {uint64_t(a.cube), uint64_t(a.cube), uint64_t(a.cube)};
        g.timestep = a.timestep;
        g.seed = a.seed;
        if (a.brickEdge % 16 != 0 || a.brickEdge < 16 || a.brickEdge > 128)
            return fail("--brick-edge: must be a multiple of 16 in 16..128, not ", a.brickEdge);
        g.shape = volume::BrickShape{4, 4, uint32_t(a.brickEdge / 16)};
        o.volume.gen = g;
    } else if (!a.volume.empty()) {
        o.volume.file = a.volume;
        o.volume.timestep = a.timestep;
    } else if (haveScene) {
        o.volume.file = scene.dataset;
        o.volume.timestep = a.timestep;
    } else {
        return fail("no volume: give --dataset FILE, --gen KIND or --scene FILE");
    }

    if (haveScene) {
        o.base = scene.frame;
        // Complete the scene's camera from the volume's box so a one-frame session can use it.
        volume::VolumeHeader hdr;
        if (o.volume.gen) {
            auto pv = volume::ProceduralVolume::create(*o.volume.gen);
            if (!pv) return pv.error();
            hdr.dims = (*pv)->layout().dims();
            hdr.voxelType = (*pv)->layout().voxelType();
            hdr.valueMin = 0;
            hdr.valueMax = 255;
        } else {
            auto file = datasetFileFor(o.volume.file, o.volume.timestep);  // a series: a step
            if (!file) return file.error();
            auto h = volume::BrickedVolume::readHeader(*file);
            if (!h) return h.error();
            hdr = *h;
        }
        if (Status s = render::bindScene(scene, hdr); !s) return s.error();
        o.base = scene.frame;
        if (sceneOut) *sceneOut = scene;
    } else {
        o.base.width = a.width;
        o.base.height = a.height;
    }
    o.base.tileSize = a.tile;
    if (!haveScene || a.width != 512) o.base.width = a.width;
    if (!haveScene || a.height != 512) o.base.height = a.height;
    if (runOptionsSeam()) runOptionsSeam()(o);
    return o;
}

}  // namespace vmdsm::app

#include <cstdio>
#include <fstream>

#include <nlohmann/json.hpp>

namespace vmdsm::app {

int runSessionCommand(const ClusterCliArgs& a, const SessionOutputs& out) {
    render::Scene scene;
    auto opts = makeRunOptions(a, &scene);
    if (!opts) {
        std::fprintf(stderr, "vmdsm session: error: %s\n", opts.message().c_str());
        return 1;
    }
    auto cluster = app::resolveCluster(a.net);
    if (!cluster) {
        std::fprintf(stderr, "vmdsm session: error: %s\n", cluster.message().c_str());
        return 1;
    }
    cluster::RunOptions& o = *opts;
    const bool haveScene = !a.scene.empty() || a.preparedScene.has_value();
    const double isoOverride = a.isovalue;
    const render::FrameSpec base = o.base;
    const bool isSupervisor = cluster->rank == 0;
    o.session = [=](const cluster::SessionVolume& vIn) -> Result<cluster::Session> {
        cluster::SessionVolume v = vIn;
        if (!std::isnan(isoOverride))
            v.isovalue = isoOverride;
        else if (haveScene && !base.surfaces.empty())
            v.isovalue = base.surfaces[0].isovalue;
        Result<cluster::Session> s = fail("no session");
        if (out.sessionSpec == "scene") {
            if (!haveScene) return fail("--session scene needs --scene FILE");
            cluster::Session one;
            one.name = "scene " + a.scene;
            cluster::SessionFrame f;
            f.camera = base.camera;
            f.isovalue = v.isovalue;
            f.timestep = v.timestep;
            one.frames.push_back(f);
            s = std::move(one);
        } else {
            s = cluster::resolveSession(out.sessionSpec, v);
        }
        if (!s) return s;
        cluster::Session r = cluster::subsample(*s, out.subsample, out.maxFrames);
        if (isSupervisor && !out.saveSession.empty()) {
            std::ofstream f(out.saveSession);
            f << cluster::toJsonLines(r);
            if (!f) return fail(out.saveSession, ": cannot write the session");
        }
        return r;
    };
    o.repeat = out.repeat;
    o.csvPath = out.csv;
    o.framesDir = out.framesDir;
    o.framesEvery = out.framesEvery;
    o.framesExt = out.framesExt;
    o.lastFramePath = out.output;
    std::optional<render::Framebuffer> last;  // for the aux EXR (rank 0)
    cluster::FrameCallback onFrame;
    if (!out.auxOutput.empty())
        onFrame = [&last](const cluster::SessionFrame&, const cluster::FrameRecord&,
                          const render::Framebuffer& fb) { last = fb; };
    auto sum = cluster::runCluster(*cluster, o, onFrame);
    if (!sum) {
        std::fprintf(stderr, "vmdsm session: rank %d: error: %s\n", cluster->rank,
                     sum.message().c_str());
        return 1;
    }
    if (sum->supervisor) {
        std::printf("frames %d  time %.3f s  average %.3f f/s  (%s, %s, %d process(es))\n",
                    sum->frames, sum->seconds, sum->meanFps, o.dsm.describe().c_str(),
                    o.volume.describe().c_str(), cluster->size);
        if (sum->reissued || !sum->lost.empty()) {
            std::printf("re-issued %llu task(s) of lost workers:\n",
                        (unsigned long long)sum->reissued);
            for (const auto& l : sum->lost) std::printf("  %s\n", l.c_str());
        }
        if (!o.quiet) {
            auto mib = [](uint64_t b) { return double(b) / (1024.0 * 1024.0); };
            for (const cluster::RankMemory& m : sum->memory)
                std::printf("memory: rank %d (%s) peak %.1f MiB resident; at the end %.1f MiB "
                            "(anon %.1f, file %.1f, shmem %.1f)\n",
                            m.rank, m.role.c_str(), mib(m.resident.peakBytes),
                            mib(m.resident.bytes), mib(m.resident.anonBytes),
                            mib(m.resident.fileBytes), mib(m.resident.shmemBytes));
        }
        if (sum->dropped)
            std::printf("dropped %d frame(s) whose voxels could not all be read (written: none "
                        "of them); the first: %s\n",
                        sum->dropped, sum->firstDropped.c_str());
        if (last) {
            if (Status st = render::writeImage(*last, out.auxOutput, {.aux = true}); !st) {
                std::fprintf(stderr, "vmdsm session: error: %s\n", st.message().c_str());
                return 1;
            }
        }
        if (!out.output.empty())
            std::printf("wrote %s%s%s (rank 0 of %d)\n", out.output.c_str(),
                        last ? " and " : "", last ? out.auxOutput.c_str() : "", cluster->size);
        std::fflush(stdout);
        if (!out.summaryJson.empty()) {
            nlohmann::json j{{"frames", sum->frames},
                             {"seconds", sum->seconds},
                             {"timestep_s", sum->timestepSeconds},
                             {"mean_fps", sum->meanFps},
                             {"reissued", sum->reissued},
                             {"dropped", sum->dropped},
                             {"lost", sum->lost},
                             {"dsm", o.dsm.describe()},
                             {"volume", o.volume.describe()},
                             {"processes", cluster->size}};
            nlohmann::json mem = nlohmann::json::array();
            for (const cluster::RankMemory& m : sum->memory)
                mem.push_back({{"rank", m.rank},
                               {"role", m.role},
                               {"peak_rss_bytes", m.resident.peakBytes},
                               {"rss_bytes", m.resident.bytes},
                               {"rss_anon_bytes", m.resident.anonBytes},
                               {"rss_file_bytes", m.resident.fileBytes},
                               {"rss_shmem_bytes", m.resident.shmemBytes}});
            j["memory"] = std::move(mem);
            std::ofstream f(out.summaryJson);
            f << j.dump(2) << "\n";
        }
        // Frames are missing from the output: a script must not take it for a whole run.
        if (sum->dropped) {
            std::fprintf(stderr, "vmdsm session: error: %d of %d frame(s) dropped (%s)\n",
                         sum->dropped, sum->dropped + sum->frames, sum->firstDropped.c_str());
            return 1;
        }
    }
    return 0;
}

}  // namespace vmdsm::app
