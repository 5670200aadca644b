#include "cluster/protocol.h"
#include "cluster/tile_scheduler.h"

#include <bit>
#include <cmath>

namespace vmdsm::cluster {

size_t bytesPerPixel(PixelFormat f) {
    return f == PixelFormat::kFull ? sizeof(render::Pixel) : 3 * sizeof(float);
}

void packPixel(PixelFormat f, const render::Pixel& p, std::byte* out) {
    if (f == PixelFormat::kFull)
        std::memcpy(out, &p, sizeof(render::Pixel));
    else
        std::memcpy(out, p.rgb, sizeof p.rgb);
}

void unpackPixel(PixelFormat f, const std::byte* in, render::Pixel& p) {
    if (f == PixelFormat::kFull) {
        std::memcpy(&p, in, sizeof(render::Pixel));
    } else {
        p = render::Pixel{};
        std::memcpy(p.rgb, in, sizeof p.rgb);
    }
}

namespace {
void putVec(Writer& w, const render::Vec3& v) {
    w.put(v.x);
    w.put(v.y);
    w.put(v.z);
}
bool getVec(Reader& r, render::Vec3& v) { return r.get(v.x) && r.get(v.y) && r.get(v.z); }
constexpr uint32_t kFrameMagic = 0x464d5256;  // "VRMF"

// The surfaces of a look: at most kMaxSurfaces, every number finite, colours ≥ 0.
Status decodeLookSurfaces(Reader& r, FrameLook& look) {
    uint32_t n = 0;
    if (!r.get(n)) return fail("frame message: truncated look (surfaces)");
    if (n > uint32_t(render::kMaxSurfaces))
        return fail("frame message: ", n, " surfaces (at most ", render::kMaxSurfaces, ")");
    look.surfaces.resize(n);
    for (render::Surface& sf : look.surfaces) {
        if (!r.get(sf.isovalue) || !getVec(r, sf.color)) return fail("frame message: truncated surface");
        const render::Vec3& c = sf.color;
        if (!std::isfinite(sf.isovalue) || !std::isfinite(c.x) || !std::isfinite(c.y) ||
            !std::isfinite(c.z) || c.x < 0 || c.y < 0 || c.z < 0)
            return fail("frame message: a surface with a non-finite or negative value");
    }
    return {};
}

// The MIP/DVR part of a look: windows, DVR settings, transfer function. Every number is checked
// here and the transfer function rebuilt through its validating constructor.
Status decodeLookVolume(Reader& r, FrameLook& look) {
    uint8_t flags = 0;
    uint32_t np = 0;
    if (!r.get(look.mipLo) || !r.get(look.mipHi) || !r.get(look.dvrLo) || !r.get(look.dvrHi) ||
        !r.get(look.dvrStep) || !r.get(flags) || !r.get(np))
        return fail("frame message: truncated look (MIP/DVR)");
    for (double v : {look.mipLo, look.mipHi, look.dvrLo, look.dvrHi, look.dvrStep})
        if (!std::isfinite(v)) return fail("frame message: a non-finite MIP/DVR setting in the look");
    if (flags > 3) return fail("frame message: bad DVR flags in the look");
    look.dvrShading = (flags & 1) != 0;
    look.dvrPreintegrated = (flags & 2) != 0;
    if (np == 0) return decodeLookSurfaces(r, look);
    if (np > kMaxFrameTfPoints)
        return fail("frame message: ", np, " transfer-function points (at most ", kMaxFrameTfPoints, ")");
    std::vector<render::TfPoint> pts(np);
    for (render::TfPoint& q : pts)
        if (!r.get(q.x) || !getVec(r, q.color) || !r.get(q.opacity))
            return fail("frame message: truncated transfer function");
    auto tf = render::TransferFunction::fromPoints(std::move(pts), "frame message: transfer function");
    if (!tf) return tf.error();
    uint32_t nc = 0;
    if (!r.get(nc)) return fail("frame message: truncated transfer function");
    if (nc > kMaxFrameTfPoints)
        return fail("frame message: ", nc, " opacity points (at most ", kMaxFrameTfPoints, ")");
    if (nc == 1) return fail("frame message: an opacity curve of one point");
    std::vector<std::pair<double, double>> curve(nc);
    for (size_t i = 0; i < curve.size(); ++i) {
        auto& [x, a] = curve[i];
        if (!r.get(x) || !r.get(a)) return fail("frame message: truncated opacity curve");
        if (!(x >= 0 && x <= 1 && a >= 0 && a <= 1) || (i > 0 && !(x > curve[i - 1].first)))
            return fail("frame message: opacity curve point ", i, " out of order or outside [0, 1]");
    }
    if (nc > 0 && (curve.front().first != 0 || curve.back().first != 1))
        return fail("frame message: the opacity curve must run from 0 to 1");
    look.transfer = std::make_shared<const render::TransferFunction>(
        nc > 0 ? tf->withOpacityCurve(std::move(curve)) : std::move(*tf));
    return decodeLookSurfaces(r, look);
}
}  // namespace

std::vector<std::byte> encodeFrame(const FrameParams& p) {
    Writer w;
    w.put(kFrameMagic);
    w.put(p.frame);
    w.put(p.sessionFrame);
    w.put(uint8_t(p.camera.projection));
    putVec(w, p.camera.eye);
    putVec(w, p.camera.target);
    putVec(w, p.camera.up);
    w.put(p.camera.fovDeg);
    w.put(p.camera.height);
    w.put(p.isovalue);
    w.put(p.timestep);
    w.put(p.width);
    w.put(p.height);
    w.put(p.tileSize);
    w.put(p.tilesPerTask);
    w.put(p.schedule);
    w.put(uint8_t(p.pixels));
    w.put(uint8_t(p.look ? 1 : 0));
    if (p.look) {
        w.put(p.look->mode);
        w.put(p.look->effects);
        w.put(p.look->view);
        w.put(uint32_t(p.look->lights.size()));
        for (const render::Light& l : p.look->lights) {
            w.put(uint8_t(l.type));
            putVec(w, l.direction);
            putVec(w, l.position);
            putVec(w, l.color);
            w.put(l.intensity);
        }
        w.put(p.look->mipLo);
        w.put(p.look->mipHi);
        w.put(p.look->dvrLo);
        w.put(p.look->dvrHi);
        w.put(p.look->dvrStep);
        w.put(uint8_t((p.look->dvrShading ? 1 : 0) | (p.look->dvrPreintegrated ? 2 : 0)));
        const render::TransferFunction* tf = p.look->transfer.get();
        w.put(uint32_t(tf ? tf->points().size() : 0));
        if (tf) {
            for (const render::TfPoint& q : tf->points()) {
                w.put(q.x);
                putVec(w, q.color);
                w.put(q.opacity);
            }
            w.put(uint32_t(tf->opacityCurve().size()));
            for (const auto& [x, a] : tf->opacityCurve()) {
                w.put(x);
                w.put(a);
            }
        }
        w.put(uint32_t(p.look->surfaces.size()));
        for (const render::Surface& sf : p.look->surfaces) {
            w.put(sf.isovalue);
            putVec(w, sf.color);
        }
    }
    w.put(uint32_t(p.workers.size()));
    for (int32_t r : p.workers) w.put(r);
    return std::move(w.bytes());
}

Result<FrameParams> decodeFrame(std::span<const std::byte> body) {
    Reader r(body);
    FrameParams p;
    uint32_t magic = 0;
    uint8_t proj = 0, pixels = 0;
    uint32_t n = 0;
    if (!r.get(magic) || magic != kFrameMagic) return fail("frame message: bad magic");
    bool ok = r.get(p.frame) && r.get(p.sessionFrame) && r.get(proj) && getVec(r, p.camera.eye) &&
              getVec(r, p.camera.target) && getVec(r, p.camera.up) && r.get(p.camera.fovDeg) &&
              r.get(p.camera.height) && r.get(p.isovalue) && r.get(p.timestep) && r.get(p.width) &&
              r.get(p.height) && r.get(p.tileSize) && r.get(p.tilesPerTask) && r.get(p.schedule) &&
              r.get(pixels);
    if (!ok) return fail("frame message: truncated");
    if (proj > 1 || pixels > 1 || p.schedule > kLastSchedule)
        return fail("frame message: bad enum value");
    uint8_t hasLook = 0;
    if (!r.get(hasLook) || hasLook > 1) return fail("frame message: truncated or bad look flag");
    if (hasLook) {
        FrameLook look;
        uint32_t nl = 0;
        if (!r.get(look.mode) || !r.get(look.effects) || !r.get(look.view) || !r.get(nl))
            return fail("frame message: truncated look");
        if (look.mode > uint8_t(render::Mode::kDvr) ||
            look.view > uint8_t(render::View::kTilesBricks) ||
            (look.effects & ~render::effect::kAllSurface) != 0)
            return fail("frame message: bad mode, view or effects in the look");
        if (nl > kMaxFrameLights) return fail("frame message: ", nl, " lights (at most ", kMaxFrameLights, ")");
        look.lights.resize(nl);
        for (render::Light& l : look.lights) {
            uint8_t type = 0;
            if (!r.get(type) || !getVec(r, l.direction) || !getVec(r, l.position) ||
                !getVec(r, l.color) || !r.get(l.intensity))
                return fail("frame message: truncated light");
            if (type > uint8_t(render::LightType::kPoint)) return fail("frame message: bad light type");
            l.type = render::LightType(type);
            auto finite = [](const render::Vec3& v) {
                return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
            };
            if (!finite(l.direction) || !finite(l.position) || !finite(l.color) ||
                !std::isfinite(l.intensity))
                return fail("frame message: a light with a non-finite value");
        }
        VMDSM_TRY(decodeLookVolume(r, look));
        p.look = std::move(look);
    }
    if (!r.get(n)) return fail("frame message: truncated");
    if (n > net::limits::kMaxFrameWorkers)
        return fail(ErrorCode::kInvalidArgument, "frame message: ", n,
                    " workers, beyond the limit of ", net::limits::kMaxFrameWorkers,
                    " (kMaxFrameWorkers)");
    if (r.remaining() != size_t(n) * 4) return fail("frame message: bad worker list");
    p.camera.projection = render::Projection(proj);
    p.pixels = PixelFormat(pixels);
    // Before anything is sized by it.
    if (Status s = checkFrameLimits(p); !s) return prefixed(s.error(), "frame message: ");
    p.workers.resize(n);
    for (auto& w : p.workers) r.get(w);
    return p;
}

uint64_t tilesOfFrame(const FrameParams& p) {
    if (p.tileSize == 0) return 0;
    return ((uint64_t(p.width) + p.tileSize - 1) / p.tileSize) *
           ((uint64_t(p.height) + p.tileSize - 1) / p.tileSize);
}

Status checkFrameLimits(const FrameParams& p) {
    namespace L = net::limits;
    const auto over = [](const char* what, uint64_t v, uint64_t limit, const char* name) {
        return fail(ErrorCode::kInvalidArgument, what, " ", v, " is beyond the limit of ", limit,
                    " (", name, ", net/message_limits.h)");
    };
    if (p.width == 0 || p.height == 0 || p.tileSize == 0 || p.tilesPerTask == 0)
        return fail(ErrorCode::kInvalidArgument, "bad image geometry: ", p.width, "x", p.height,
                    ", tile ", p.tileSize, ", ", p.tilesPerTask, " tile(s) per task");
    if (p.width > L::kMaxImageSide)
        return over("image width", p.width, L::kMaxImageSide, "kMaxImageSide");
    if (p.height > L::kMaxImageSide)
        return over("image height", p.height, L::kMaxImageSide, "kMaxImageSide");
    const uint64_t pixels = uint64_t(p.width) * p.height;
    if (pixels > L::kMaxImagePixels)
        return over("image of pixels", pixels, L::kMaxImagePixels, "kMaxImagePixels");
    if (p.tileSize > L::kMaxTileSide)
        return over("tile size", p.tileSize, L::kMaxTileSide, "kMaxTileSide");
    if (tilesOfFrame(p) > L::kMaxTilesPerFrame)
        return over("tile count", tilesOfFrame(p), L::kMaxTilesPerFrame, "kMaxTilesPerFrame");
    if (p.tilesPerTask > L::kMaxTilesPerTask)
        return over("tiles per task", p.tilesPerTask, L::kMaxTilesPerTask, "kMaxTilesPerTask");
    const uint64_t taskPixels = uint64_t(p.tilesPerTask) * p.tileSize * p.tileSize;
    if (taskPixels > L::kMaxTaskPixels)
        return over("pixels per task", taskPixels, L::kMaxTaskPixels, "kMaxTaskPixels");
    return {};
}

std::vector<std::byte> encodeAssign(uint64_t frame, const std::vector<uint32_t>& tasks) {
    Writer w;
    w.put(frame);
    w.put(uint32_t(tasks.size()));
    for (uint32_t t : tasks) w.put(t);
    return std::move(w.bytes());
}

Result<AssignMsg> decodeAssign(std::span<const std::byte> body) {
    Reader r(body);
    AssignMsg a;
    uint32_t n = 0;
    if (!r.get(a.frame) || !r.get(n)) return fail("assign message: truncated");
    if (n > net::limits::kMaxAssignTasks)
        return fail(ErrorCode::kInvalidArgument, "assign message: ", n,
                    " tasks, beyond the limit of ", net::limits::kMaxAssignTasks,
                    " (kMaxAssignTasks)");
    if (r.remaining() != size_t(n) * 4) return fail("assign message: bad length");
    a.tasks.resize(n);
    for (auto& t : a.tasks) r.get(t);
    return a;
}

Result<ResultView> decodeResult(std::span<const std::byte> body) {
    Reader r(body);
    ResultView v;
    if (!r.get(v.header)) return fail("result message: truncated header");
    if (v.header.pixelFormat > 1) return fail("result message: bad pixel format");
    if (v.header.numTiles > net::limits::kMaxTilesPerTask)
        return fail(ErrorCode::kInvalidArgument, "result message: ", v.header.numTiles,
                    " tiles, beyond the limit of ", net::limits::kMaxTilesPerTask,
                    " (kMaxTilesPerTask)");
    if ((v.header.flags & ~kResultUnreadable) != 0) return fail("result message: unknown flags");
    if (v.unreadable() ? v.header.pixelBytes != 0 || v.header.reasonBytes > kMaxResultReasonBytes
                       : v.header.reasonBytes != 0)
        return fail("result message: an unreadable result carries a reason and no pixels");
    if (size_t(v.header.numTiles) * 4 + v.header.pixelBytes + v.header.reasonBytes !=
        r.remaining())
        return fail("result message: length does not match its header");
    v.tiles.resize(v.header.numTiles);
    for (auto& t : v.tiles) r.get(t);
    v.pixels = r.take(v.header.pixelBytes);
    const auto reason = r.take(v.header.reasonBytes);
    v.reason.assign(reinterpret_cast<const char*>(reason.data()), reason.size());
    return v;
}

namespace {
constexpr uint32_t kTimestepMagic = 0x53544d56;  // "VMTS"
}

std::vector<std::byte> encodeTimestepMsg(uint64_t phase, int32_t timestep,
                                         std::span<const std::byte> payload) {
    Writer w;
    w.put(kTimestepMagic);
    w.put(phase);
    w.put(timestep);
    w.putBytes(payload.data(), payload.size());
    return std::move(w.bytes());
}

Result<TimestepMsg> decodeTimestepMsg(std::span<const std::byte> body) {
    Reader r(body);
    uint32_t magic = 0;
    TimestepMsg m;
    if (!r.get(magic) || !r.get(m.phase) || !r.get(m.timestep))
        return fail("timestep message: truncated (", body.size(), " bytes)");
    if (magic != kTimestepMagic) return fail("timestep message: bad magic");
    if (m.timestep < 0) return fail("timestep message: negative timestep ", m.timestep);
    m.payload = r.take(r.remaining());
    return m;
}

Status registerTypes(net::Communicator& comm, const Handlers& h, const RunMessageSizes& sizes) {
    if (sizes.levelBytes + 64 > net::kMaxBodyLimit)
        return fail("a finest macrocell level of ", sizes.levelBytes,
                    " bytes is beyond the message layer's limit of ", net::kMaxBodyLimit);
    const uint32_t level = uint32_t(sizes.levelBytes);
    const uint32_t tsLevel = uint32_t(sizes.levelBytes + 64);  // behind the timestep header
    struct T {
        net::MessageType type;
        const char* name;
        uint32_t max;
        const net::Handler* handler;
    };
    const T types[] = {
        {msg::kFrame, "cluster.frame", kMaxFrameBody, &h.frame},
        {msg::kAssign, "cluster.assign", kMaxAssignBody, &h.assign},
        {msg::kResult, "cluster.result", kMaxResultBody, &h.result},
        {msg::kReady, "cluster.ready", 4096, &h.ready},
        {msg::kPartialMc, "cluster.mc-partial", level, &h.partialMc},
        {msg::kFullMc, "cluster.mc-full", level, &h.fullMc},
        {msg::kShutdown, "cluster.shutdown", 64, &h.shutdown},
        {msg::kTimestep, "cluster.timestep", 64, &h.timestep},
        {msg::kTimestepMc, "cluster.timestep-mc", tsLevel, &h.timestepMc},
        {msg::kTimestepGrid, "cluster.timestep-grid", tsLevel, &h.timestepGrid},
        {msg::kTimestepDone, "cluster.timestep-done", 4096, &h.timestepDone},
        {msg::kWorkerLost, "cluster.worker-lost", 4, &h.workerLost},
        {msg::kAlive, "cluster.alive", 0, &h.alive},
    };
    for (const T& t : types) {
        // A rank that only sends a type still registers it (with a handler that drops it), so a
        // misdirected message is harmless instead of closing the connection.
        net::Handler handler = *t.handler ? *t.handler : net::Handler([](const net::Message&) {});
        if (Status s = comm.registerType(t.type, t.name, t.max, handler); !s) return s;
    }
    return {};
}

}  // namespace vmdsm::cluster
