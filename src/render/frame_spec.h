// FrameSpec: everything one frame needs besides the voxels (camera, image, surfaces, lights,
// effects, method, view); VolumeView: what the renderer knows about the volume (the macrocell
// grid over the region rendered, where that region sits, the spacing); FrameContext: the two
// checked and bound together, with everything derived once per frame (camera basis, tiles,
// light vectors, depth-cue range).
//
// Effects are a bitmask. The tile renderer is specialised at compile time for the set enabled
// (tile_renderer.h dispatches once per frame), so a disabled effect costs nothing: no shadow ray
// is ever cast when kShadows is off. Lambertian shading is the base of isosurface mode and
// always on; kMip and kDvr are modes of their own and exclude the surface effects. kTransparent
// is not chosen but implied: allEffects() sets it when a surface's opacity is below 1, so a scene
// of opaque surfaces runs the first-hit kernel it always did.
//
// The region rendered is the grid's box of voxels [origin, origin + grid.volumeDims()) of a
// possibly larger volume; the access policy is addressed in global voxel coordinates. Usually
// origin is 0 and the grid is the dataset's; a sub-box renders a region of interest (and lets
// tests put a small grid at the far corner of a 1920×2048×2048 volume without building it).
//
// FrameContext::create() validates and names the offending field ("surfaces[1].isovalue: ...").
// Immutable after creation; shared read-only by all render threads of a frame. It keeps a
// pointer to the grid: the grid must outlive the context.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "render/camera.h"
#include "render/method.h"
#include "render/ray.h"
#include "render/transfer_function.h"
#include "volume/macrocell_grid.h"
#include "volume/result.h"
#include "volume/world_transform.h"

namespace vmdsm::render {

class DvrTable;  // render/dvr.h

using Effects = uint32_t;
namespace effect {
inline constexpr Effects kNone = 0;
inline constexpr Effects kPhong = 1u << 0;     // specular highlights (Phong reflection model)
inline constexpr Effects kShadows = 1u << 1;   // hard shadows: one shadow ray per light facing
inline constexpr Effects kDepthCue = 1u << 2;  // blend towards a cue colour with distance
inline constexpr Effects kMip = 1u << 3;       // maximum intensity projection (its own mode)
inline constexpr Effects kDvr = 1u << 4;       // direct volume rendering (its own mode)
inline constexpr Effects kGradientShading = 1u << 5;  // DVR: samples lit by their gradient
// Isosurfaces: every crossing of every surface composited front to back by its opacity (implied
// by a surface with opacity < 1; shadows then take the transmittance along the shadow ray).
inline constexpr Effects kTransparent = 1u << 6;
inline constexpr Effects kAllSurface = kPhong | kShadows | kDepthCue;
}  // namespace effect
// True for the sets the renderer is specialised for: any subset of kAllSurface with or without
// kTransparent, kMip alone, or kDvr with or without kGradientShading.
constexpr bool validEffects(Effects e) {
    return e == effect::kMip || e == effect::kDvr || e == (effect::kDvr | effect::kGradientShading) ||
           (e & ~(effect::kAllSurface | effect::kTransparent)) == 0;
}
std::string effectsName(Effects e);  // "lambertian+phong+shadows", "mip", "dvr+shading"

enum class View {
    kShaded,       // the scene's shading
    kNormal,       // outward normal as colour (0.5 + 0.5·n)
    kTiles,        // shading × a brightness per tile (paper Figure 6: work subdivision)
    kBricks,       // a hue per level-3 brick of the hit point × diffuse (data subdivision)
    kTilesBricks,  // both, as in Figure 6
};
Result<View> parseView(const std::string& s);
std::string viewName(View v);

inline constexpr int kMaxSurfaces = 8;

struct Surface {
    double isovalue = 0;
    Vec3 color{0.85, 0.85, 0.85};
    double opacity = 1.0;  // [0, 1]; below 1 (any surface): the transparent kernel (kTransparent)
};

// kHeadlight: a directional light along the view direction, wherever the camera looks (its
// direction field is ignored).
enum class LightType { kDirectional, kPoint, kHeadlight };
struct Light {
    LightType type = LightType::kDirectional;
    Vec3 direction{0.0, 0.0, -1.0};  // directional: the direction the light travels
    Vec3 position{0.0};              // point: world position
    Vec3 color{1.0};
    double intensity = 1.0;
};

struct PhongParams {
    double specular = 0.4;  // k_s
    double shininess = 32;  // exponent
};

struct DepthCueParams {
    double start = -1;  // distance where the cue begins; < 0: nearest point of the volume
    double end = -1;    // distance where it is strongest; < 0: farthest point of the volume
    double strength = 0.75;          // blend weight at `end` (0..1)
    bool useBackground = true;       // cue towards the background colour ...
    Vec3 color{0.0};                 // ... or towards this
};

struct MipParams {
    double lo = 0, hi = -1;  // value window mapped to [0, 1]; hi < lo: the data range
    Vec3 color{1.0};         // without a transfer function: colour = color × the window's t
    // With one: colour = its colour at t, composited over the background by its opacity at t.
    // Shared and immutable: frame specs are copied per frame.
    std::shared_ptr<const TransferFunction> transfer;
};

// Direct volume rendering (render/dvr.h): emission–absorption through the transfer function.
struct DvrParams {
    double lo = 0, hi = -1;  // value window mapped to the transfer function's [0, 1]; hi < lo: data range
    // Shared and immutable; null: a grayscale ramp whose opacity rises from 0 to 0.1 per voxel.
    // One opaque everywhere (a colour map without an opacity curve) takes that opacity ramp.
    std::shared_ptr<const TransferFunction> transfer;
    double step = 0.5;              // sample spacing along the ray, in voxels [0.01, 8]
    double unitDistance = 1.0;      // the transfer function's opacity is per this many voxels
    double earlyTermination = 0.99; // stop a ray once its opacity reaches this; 1: never
    bool shading = false;           // light each sample by its gradient (Lambert, the frame's lights)
    bool preintegrated = false;     // segments through pre-integrated tables instead of point samples
};

enum class Mode { kIsosurface, kMip, kDvr };

// Surface normals (render/smooth_gradient.h). kCell: the gradient of the hit cell's trilinear
// field, exact for that field but discontinuous across cell faces (terracing on 8-bit data).
// kSmooth: central differences at the cell's corners interpolated trilinearly, continuous across
// faces; 24 more voxel reads per shaded hit.
enum class Normals { kCell, kSmooth };

struct FrameSpec {
    CameraSpec camera;
    int width = 512, height = 512;
    int tileSize = 16;  // tiles are tileSize² pixels (the last row and column may be smaller)
    Mode mode = Mode::kIsosurface;
    // 1..kMaxSurfaces. All opaque: the first crossing wins. Any with opacity < 1: every crossing
    // is shaded and composited front to back, until the ray's opacity reaches
    // surfaceEarlyTermination (1: never; an opaque surface always ends the ray).
    std::vector<Surface> surfaces = std::vector<Surface>(1);
    double surfaceEarlyTermination = 0.99;
    // Empty: a key light from above left of the camera and a weak fill light from below right,
    // both moving with the camera (defaultLights); a headlight would hide every shadow.
    std::vector<Light> lights;
    double ambient = 0.15;
    double diffuse = 0.85;
    Effects effects = effect::kNone;  // kMip is set from mode
    PhongParams phong;
    DepthCueParams depthCue;
    MipParams mip;
    DvrParams dvr;
    Vec3 background{0.08, 0.08, 0.1};
    Method method;
    Normals normals = Normals::kCell;
    View view = View::kShaded;
    bool useMacrocells = true;  // false: walk every cell (the plain ray caster baseline)
    // Trace primary rays in packets of 8 (packet.h; isosurfaces only, MIP ignores it). The images
    // are bitwise the scalar path's; off by default while the packet path is incomplete.
    bool packets = false;
    double shadowBias = 0.05;   // shadow rays start this many voxels off the surface
    // Where in each pixel the primary ray goes: (0.5, 0.5) is the centre. Jitter tests move it.
    double pixelOffsetX = 0.5, pixelOffsetY = 0.5;
    // Antialiasing: rays per pixel, 1..kMaxSamplesPerPixel, at stratified positions fixed per
    // pixel (the offsets above are then unused); their mean is the pixel.
    int samplesPerPixel = 1;
    static constexpr int kMaxSamplesPerPixel = 256;

    bool anyTransparent() const {
        for (const Surface& s : surfaces)
            if (!(s.opacity >= 1)) return true;
        return false;
    }
    Effects allEffects() const {
        if (mode == Mode::kMip) return effect::kMip;
        if (mode == Mode::kDvr) return effect::kDvr | (dvr.shading ? effect::kGradientShading : 0);
        return (effects & ~effect::kTransparent) | (anyTransparent() ? effect::kTransparent : 0);
    }
};

// The lights of a frame whose spec gives none: a key and a fill light in the camera's frame.
std::vector<Light> defaultLights(const Camera& camera);

struct VolumeView {
    const volume::MacrocellGrid* grid = nullptr;  // over the region; not owned
    volume::Dims3 origin{0, 0, 0};                // global voxel coordinates of region voxel 0
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    uint64_t brickEdge = 32;                      // level-3 brick edge in voxels (bricks view)
    double valueMin = 0, valueMax = 1;            // data range (MIP window default)
    // The dataset's index-to-world transform (VolumeHeader::worldTransform). The frame's camera
    // and lights are given in that world; FrameContext maps them into the grid space above
    // (voxel × spacing) once per frame, so rays are traced in index space whatever the volume's
    // orientation. nullopt or the spacing-only transform: world and grid space are one and
    // nothing is mapped (the images of volumes without orientation are what they always were).
    std::optional<volume::WorldTransform> indexToWorld;

    const volume::Dims3& dims() const { return grid->volumeDims(); }
    // World-space box of the region: voxel centres origin .. origin + dims - 1, scaled.
    Vec3 worldMin() const;
    Vec3 worldMax() const;
};

struct Tile {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // pixels [x0, x1) × [y0, y1)
    int index = 0;                       // row-major among the frame's tiles
    int tx = 0, ty = 0;                  // tile column and row
};

class FrameContext {
public:
    static Result<FrameContext> create(const FrameSpec& spec, const VolumeView& volume);

    const FrameSpec& spec() const { return spec_; }
    const VolumeView& volume() const { return volume_; }
    const Camera& camera() const { return camera_; }
    Effects effects() const { return spec_.allEffects(); }

    int tilesX() const { return tilesX_; }
    int tilesY() const { return tilesY_; }
    int numTiles() const { return tilesX_ * tilesY_; }
    Tile tile(int index) const;
    // The primary ray through pixel (x, y) at the spec's offset inside the pixel.
    Ray primaryRay(int x, int y) const {
        return camera_.ray(x + spec_.pixelOffsetX, y + spec_.pixelOffsetY);
    }

    // Derived once per frame.
    struct LightVec {
        LightType type;
        Vec3 dir;  // directional: unit vector towards the light
        Vec3 pos;
        Vec3 radiance;  // color · intensity
    };
    const std::vector<LightVec>& lights() const { return lights_; }
    double cueStart() const { return cueStart_; }
    double cueEnd() const { return cueEnd_; }
    Vec3 cueColor() const { return cueColor_; }
    double mipLo() const { return mipLo_; }
    double mipHi() const { return mipHi_; }
    double shadowBiasWorld() const { return shadowBiasWorld_; }
    // True when the volume's world is not its grid space (VolumeView::indexToWorld).
    bool mapped() const { return mapped_; }
    // A grid-space normal as a world-space unit normal (the framebuffer's normals, the normal
    // view); unchanged when not mapped.
    Vec3 normalToWorld(const Vec3& n) const {
        if (!mapped_) return n;
        const Vec3 w = toGrid_.transposedVector(n);
        const double l = std::sqrt(w.x * w.x + w.y * w.y + w.z * w.z);
        return l > 0 ? w / l : w;
    }
    // DVR frames: the transfer function's table (null in the other modes).
    const DvrTable* dvr() const { return dvr_.get(); }

private:
    FrameSpec spec_;
    VolumeView volume_;
    Camera camera_;
    int tilesX_ = 0, tilesY_ = 0;
    std::vector<LightVec> lights_;
    double cueStart_ = 0, cueEnd_ = 1;
    Vec3 cueColor_{0.0};
    double mipLo_ = 0, mipHi_ = 1;
    double shadowBiasWorld_ = 0.05;
    bool mapped_ = false;
    AffineMap toGrid_;  // world → grid space, when mapped_
    std::shared_ptr<const DvrTable> dvr_;
};

}  // namespace vmdsm::render
