#include "render/frame_spec.h"

#include "render/dvr.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace vmdsm::render {

namespace {

// Numbers in messages as people write them (17, 0.5, 1e+06), not std::to_string's 17.000000.
std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

bool finite3(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
double norm(const Vec3& v) { return std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }

Status checkColor(const Vec3& c, const std::string& field) {
    if (!finite3(c) || c.x < 0 || c.y < 0 || c.z < 0)
        return fail(field, ": colour components must be finite and ≥ 0");
    return Status::Ok();
}

}  // namespace

std::string effectsName(Effects e) {
    if (e & effect::kMip) return "mip";
    if (e & effect::kDvr) return (e & effect::kGradientShading) ? "dvr+shading" : "dvr";
    std::string s = "lambertian";
    if (e & effect::kPhong) s += "+phong";
    if (e & effect::kShadows) s += "+shadows";
    if (e & effect::kDepthCue) s += "+depth_cue";
    if (e & effect::kTransparent) s += "+transparent";
    return s;
}

Result<View> parseView(const std::string& s) {
    if (s == "shaded") return View::kShaded;
    if (s == "normal") return View::kNormal;
    if (s == "tiles") return View::kTiles;
    if (s == "bricks") return View::kBricks;
    if (s == "tiles+bricks" || s == "figure6") return View::kTilesBricks;
    return fail("view: unknown view \"", s, "\" (known: shaded, normal, tiles, bricks, tiles+bricks)");
}

std::string viewName(View v) {
    switch (v) {
        case View::kShaded: return "shaded";
        case View::kNormal: return "normal";
        case View::kTiles: return "tiles";
        case View::kBricks: return "bricks";
        case View::kTilesBricks: return "tiles+bricks";
    }
    return "?";
}

Vec3 VolumeView::worldMin() const {
    return {double(origin[0]) * spacing[0], double(origin[1]) * spacing[1],
            double(origin[2]) * spacing[2]};
}

Vec3 VolumeView::worldMax() const {
    const volume::Dims3& d = dims();
    return {double(origin[0] + d[0] - 1) * spacing[0], double(origin[1] + d[1] - 1) * spacing[1],
            double(origin[2] + d[2] - 1) * spacing[2]};
}

namespace {

// World → grid space for a volume whose voxel (i, j, k) is at M·(i, j, k) + t in the world and
// at S·(i, j, k) in grid space (S = diag(spacing)): grid = S·M⁻¹·(w − t).
Result<AffineMap> worldToGrid(const volume::WorldTransform& x, const std::array<double, 3>& sp) {
    VMDSM_TRY(x.check("volume: index_to_world"));
    const auto& m = x.m;
    const double det = x.determinant();
    double inv[3][3];
    inv[0][0] = (m[1][1] * m[2][2] - m[1][2] * m[2][1]) / det;
    inv[0][1] = (m[0][2] * m[2][1] - m[0][1] * m[2][2]) / det;
    inv[0][2] = (m[0][1] * m[1][2] - m[0][2] * m[1][1]) / det;
    inv[1][0] = (m[1][2] * m[2][0] - m[1][0] * m[2][2]) / det;
    inv[1][1] = (m[0][0] * m[2][2] - m[0][2] * m[2][0]) / det;
    inv[1][2] = (m[0][2] * m[1][0] - m[0][0] * m[1][2]) / det;
    inv[2][0] = (m[1][0] * m[2][1] - m[1][1] * m[2][0]) / det;
    inv[2][1] = (m[0][1] * m[2][0] - m[0][0] * m[2][1]) / det;
    inv[2][2] = (m[0][0] * m[1][1] - m[0][1] * m[1][0]) / det;
    AffineMap g;
    for (int r = 0; r < 3; ++r) {
        double off = 0;
        for (int c = 0; c < 3; ++c) {
            g.m[r][c] = sp[size_t(r)] * inv[r][c];
            off -= g.m[r][c] * m[c][3];
        }
        g.m[r][3] = off;
    }
    return g;
}

}  // namespace

Tile FrameContext::tile(int index) const {
    const int ts = spec_.tileSize;
    Tile t;
    t.index = index;
    t.tx = index % tilesX_;
    t.ty = index / tilesX_;
    t.x0 = t.tx * ts;
    t.y0 = t.ty * ts;
    t.x1 = std::min(t.x0 + ts, spec_.width);
    t.y1 = std::min(t.y0 + ts, spec_.height);
    return t;
}

std::vector<Light> defaultLights(const Camera& camera) {
    // Travel directions in the camera's frame: the key light comes from above left of the eye
    // (so shadows fall down and to the right, visible beside what casts them), the fill from
    // below right at a quarter of its strength, so the side away from the key still shows its
    // shape. The viewer's lights are the same (viewer/tile_renderer_source.cpp).
    const Vec3 f = camera.forward(), r = camera.right(), u = camera.up();
    auto unit = [](Vec3 v) { return v / std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); };
    Light key;
    key.type = LightType::kDirectional;
    key.direction = unit(f * 1.0 + r * 0.55 - u * 0.75);
    key.intensity = 0.95;
    Light fill;
    fill.type = LightType::kDirectional;
    fill.direction = unit(f * 1.0 - r * 0.6 + u * 0.4);
    fill.intensity = 0.22;
    return {key, fill};
}

Result<FrameContext> FrameContext::create(const FrameSpec& spec, const VolumeView& volume) {
    if (!volume.grid) return fail("volume: no macrocell grid");
    for (int a = 0; a < 3; ++a)
        if (!(volume.spacing[a] > 0) || !std::isfinite(volume.spacing[a]))
            return fail("volume: spacing[", a, "] = ", num(volume.spacing[a]), " must be positive");
    if (spec.width < 1 || spec.width > 65536)
        return fail("image.width: ", spec.width, " must be in 1..65536 pixels");
    if (spec.height < 1 || spec.height > 65536)
        return fail("image.height: ", spec.height, " must be in 1..65536 pixels");
    if (spec.tileSize < 1 || spec.tileSize > 4096)
        return fail("image.tile: ", spec.tileSize, " must be in 1..4096 pixels");
    if (!validEffects(spec.allEffects()))
        return fail("effects: mip is its own mode and takes no other effect");
    if (spec.effects & effect::kTransparent)
        return fail("effects: transparent is implied by a surface's opacity below 1, not chosen");
    if (spec.mode != Mode::kIsosurface && spec.effects != 0)
        return fail("effects: ", effectsName(spec.effects).substr(11), " do not apply to mode \"",
                    spec.mode == Mode::kMip ? "mip" : "dvr", "\" (only to isosurfaces",
                    spec.mode == Mode::kDvr ? "; dvr.shading lights the samples" : "", ")");
    if (spec.mode == Mode::kDvr) {
        const DvrParams& d = spec.dvr;
        if (!(d.step >= 0.01 && d.step <= 8))
            return fail("dvr.step: ", num(d.step), " voxels must be in [0.01, 8]");
        if (!(d.unitDistance > 0 && d.unitDistance <= 1e6))
            return fail("dvr.unit_distance: ", num(d.unitDistance), " voxels must be in (0, 1e6]");
        if (!(d.earlyTermination > 0 && d.earlyTermination <= 1))
            return fail("dvr.early_termination: ", num(d.earlyTermination), " must be in (0, 1]");
        if (d.hi > d.lo && !(std::isfinite(d.lo) && std::isfinite(d.hi)))
            return fail("dvr.window: must be finite");
    }
    if (spec.mode == Mode::kIsosurface) {
        if (spec.surfaces.empty()) return fail("surfaces: at least one isovalue is needed");
        if (spec.surfaces.size() > size_t(kMaxSurfaces))
            return fail("surfaces: ", spec.surfaces.size(), " surfaces, at most ", kMaxSurfaces);
        for (size_t i = 0; i < spec.surfaces.size(); ++i) {
            const std::string f = "surfaces[" + std::to_string(i) + "]";
            if (!std::isfinite(spec.surfaces[i].isovalue))
                return fail(f, ".isovalue: not a finite number");
            VMDSM_TRY(checkColor(spec.surfaces[i].color, f + ".color"));
            const double a = spec.surfaces[i].opacity;
            if (!(a >= 0 && a <= 1)) return fail(f, ".opacity: ", num(a), " must be in [0, 1]");
        }
        const double et = spec.surfaceEarlyTermination;
        if (!(et > 0 && et <= 1))
            return fail("surface_early_termination: ", num(et), " must be in (0, 1]");
    }
    if (spec.samplesPerPixel < 1 || spec.samplesPerPixel > FrameSpec::kMaxSamplesPerPixel)
        return fail("samples_per_pixel: ", spec.samplesPerPixel, " must be in 1..",
                    FrameSpec::kMaxSamplesPerPixel);
    VMDSM_TRY(spec.method.validate("method"));
    VMDSM_TRY(checkColor(spec.background, "background"));
    if (!(spec.ambient >= 0) || !std::isfinite(spec.ambient)) return fail("ambient: must be ≥ 0");
    if (!(spec.diffuse >= 0) || !std::isfinite(spec.diffuse)) return fail("diffuse: must be ≥ 0");
    if (!(spec.phong.specular >= 0) || !std::isfinite(spec.phong.specular))
        return fail("phong.specular: must be ≥ 0");
    if (!(spec.phong.shininess >= 1 && spec.phong.shininess <= 1e4))
        return fail("phong.shininess: ", num(spec.phong.shininess), " must be in [1, 10000]");
    if (!(spec.depthCue.strength >= 0 && spec.depthCue.strength <= 1))
        return fail("depth_cue.strength: ", num(spec.depthCue.strength), " must be in [0, 1]");
    if (!spec.depthCue.useBackground) VMDSM_TRY(checkColor(spec.depthCue.color, "depth_cue.color"));
    if (!(spec.shadowBias > 0 && spec.shadowBias < 10))
        return fail("shadow_bias: ", num(spec.shadowBias), " must be in (0, 10) voxels");
    if (!(spec.pixelOffsetX >= 0 && spec.pixelOffsetX <= 1 && spec.pixelOffsetY >= 0 &&
          spec.pixelOffsetY <= 1))
        return fail("pixel offset: must be within the pixel, [0, 1]");

    FrameContext c;
    auto cam = Camera::create(spec.camera, spec.width, spec.height);
    if (!cam) return cam.error();
    c.camera_ = *cam;
    if (volume.indexToWorld && !volume.indexToWorld->isSpacingOnly(volume.spacing)) {
        auto g = worldToGrid(*volume.indexToWorld, volume.spacing);
        if (!g) return g.error();
        c.toGrid_ = *g;
        c.mapped_ = true;
        c.camera_ = c.camera_.mapped(*g);
    }
    c.spec_ = spec;
    c.volume_ = volume;
    c.tilesX_ = (spec.width + spec.tileSize - 1) / spec.tileSize;
    c.tilesY_ = (spec.height + spec.tileSize - 1) / spec.tileSize;

    // Lights are given in the world (the camera's space before mapping), the defaults too.
    const std::vector<Light> lights = spec.lights.empty() ? defaultLights(*cam) : spec.lights;
    for (size_t i = 0; i < lights.size(); ++i) {
        Light l = lights[i];
        if (l.type == LightType::kHeadlight) {
            l.type = LightType::kDirectional;
            l.direction = cam->forward();
        }
        const std::string f = "lights[" + std::to_string(i) + "]";
        VMDSM_TRY(checkColor(l.color, f + ".color"));
        if (!(l.intensity >= 0) || !std::isfinite(l.intensity))
            return fail(f, ".intensity: must be ≥ 0");
        LightVec v{l.type, Vec3(0.0), l.position, l.color * l.intensity};
        if (l.type == LightType::kDirectional) {
            const double n = norm(l.direction);
            if (!finite3(l.direction) || !(n > 0))
                return fail(f, ".direction: must be a finite non-zero vector");
            v.dir = -l.direction / n;
            if (c.mapped_) {
                v.dir = c.toGrid_.vector(v.dir);
                v.dir /= norm(v.dir);
            }
        } else if (!finite3(l.position)) {
            return fail(f, ".position: not a finite point");
        } else if (c.mapped_) {
            v.pos = c.toGrid_.point(l.position);
        }
        c.lights_.push_back(v);
    }

    // Depth cue range: the nearest and farthest points of the region's bounding sphere.
    const Vec3 lo = volume.worldMin(), hi = volume.worldMax();
    const Vec3 centre = (lo + hi) * 0.5;
    const double radius = norm(hi - lo) * 0.5;
    const double dc = norm(centre - c.camera_.spec().eye);  // grid space, as the box
    c.cueStart_ = spec.depthCue.start >= 0 ? spec.depthCue.start : std::max(0.0, dc - radius);
    c.cueEnd_ = spec.depthCue.end >= 0 ? spec.depthCue.end : dc + radius;
    if ((spec.effects & effect::kDepthCue) && !(c.cueEnd_ > c.cueStart_))
        return fail("depth_cue.end: ", num(c.cueEnd_), " must be beyond depth_cue.start ", num(c.cueStart_));
    c.cueColor_ = spec.depthCue.useBackground ? spec.background : spec.depthCue.color;

    if (spec.mip.hi > spec.mip.lo) {
        c.mipLo_ = spec.mip.lo;
        c.mipHi_ = spec.mip.hi;
    } else {
        c.mipLo_ = volume.valueMin;
        c.mipHi_ = volume.valueMax > volume.valueMin ? volume.valueMax : volume.valueMin + 1;
    }
    if (spec.mode == Mode::kMip) VMDSM_TRY(checkColor(spec.mip.color, "mip.color"));
    if (spec.mode == Mode::kDvr) {
        const DvrParams& d = spec.dvr;
        double wlo = volume.valueMin, whi = volume.valueMax > wlo ? volume.valueMax : wlo + 1;
        if (d.hi > d.lo) wlo = d.lo, whi = d.hi;
        std::shared_ptr<const TransferFunction> tf = d.transfer;
        // A colour map alone (opaque everywhere, as for a MIP) would show DVR nothing but the
        // box's faces: it takes the default opacity ramp instead.
        if (tf && tf->opaqueEverywhere())
            tf = std::make_shared<const TransferFunction>(
                tf->withOpacityCurve({{0.0, 0.0}, {1.0, 0.1}}));
        if (!tf) {
            auto ramp = TransferFunction::fromPoints(
                {TfPoint{0, Vec3(0.0), 0.0}, TfPoint{1, Vec3(1.0), 0.1}}, "dvr default ramp");
            if (!ramp) return ramp.error();
            tf = std::make_shared<const TransferFunction>(std::move(*ramp));
        }
        c.dvr_ = std::make_shared<const DvrTable>(std::move(tf), wlo, whi, d.step, d.unitDistance,
                                                  d.earlyTermination, d.preintegrated);
    }
    double minSpacing = std::min({volume.spacing[0], volume.spacing[1], volume.spacing[2]});
    c.shadowBiasWorld_ = spec.shadowBias * minSpacing;
    return c;
}

}  // namespace vmdsm::render
