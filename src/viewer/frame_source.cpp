#include "viewer/frame_source.h"

#include <algorithm>
#include <cmath>

#include "volume/bricked_volume.h"

namespace vmdsm::viewer {

Histogram computeHistogram(const volume::BrickedVolume& vol, int bins, uint64_t maxSamples) {
    const auto& h = vol.header();
    Histogram out;
    out.min = h.valueMin;
    out.max = h.valueMax;
    out.counts.assign(size_t(std::max(1, bins)), 0);
    const uint64_t total = h.dims[0] * h.dims[1] * h.dims[2];
    uint64_t stride = 1;
    while (total / (stride * stride * stride) > maxSamples) ++stride;
    const double range = out.max - out.min;
    const double perBin = range > 0 ? double(out.counts.size()) / range : 0.0;
    const auto last = int64_t(out.counts.size()) - 1;
    for (uint64_t x = 0; x < h.dims[0]; x += stride)
        for (uint64_t y = 0; y < h.dims[1]; y += stride)
            for (uint64_t z = 0; z < h.dims[2]; z += stride) {
                const double v = vol.voxel(x, y, z);
                const auto b = int64_t((v - out.min) * perBin);
                ++out.counts[size_t(std::clamp<int64_t>(b, 0, last))];
            }
    return out;
}

double otsuThreshold(const Histogram& h) {
    const size_t n = h.counts.size();
    if (n < 2 || !(h.max > h.min)) return h.min;
    double total = 0, sumAll = 0;
    for (size_t i = 0; i < n; ++i) {
        total += double(h.counts[i]);
        sumAll += double(i) * double(h.counts[i]);
    }
    double wB = 0, sumB = 0, best = -1;
    size_t bestI = n / 2;
    for (size_t i = 0; i + 1 < n; ++i) {
        wB += double(h.counts[i]);
        sumB += double(i) * double(h.counts[i]);
        const double wF = total - wB;
        if (wB == 0 || wF == 0) continue;
        const double mB = sumB / wB, mF = (sumAll - sumB) / wF;
        const double between = wB * wF * (mB - mF) * (mB - mF);
        if (between > best) {
            best = between;
            bestI = i;
        }
    }
    const double w = (h.max - h.min) / double(n);
    return std::clamp(h.min + (double(bestI) + 1.0) * w, h.min, h.max);
}

ViewState defaultView(const DataInfo& info, const Histogram& h, uint32_t width, uint32_t height) {
    ViewState v;
    // The world box of the voxel centres, as vmdsm render frames it (render::bindScene).
    std::array<double, 3> lo{}, hi{};
    const volume::Dims3 d2{std::max<uint64_t>(info.dims[0], 2), std::max<uint64_t>(info.dims[1], 2),
                           std::max<uint64_t>(info.dims[2], 2)};
    (info.indexToWorld ? *info.indexToWorld : volume::WorldTransform::fromSpacing(info.spacing))
        .worldBox(d2, lo, hi);
    Vec3 ext{}, c{};
    for (int a = 0; a < 3; ++a) {
        ext[a] = hi[a] - lo[a];
        c[a] = lo[a] + ext[a] / 2;
    }
    const double radius = 0.5 * std::sqrt(ext[0] * ext[0] + ext[1] * ext[1] + ext[2] * ext[2]);
    v.camera.fovY = render::kDefaultFovY;
    const double dist = radius / std::sin(v.camera.fovY * M_PI / 360.0) * 1.05;
    // Three-quarter view from above, with +z up (the usual convention for scanned volumes).
    Vec3 dir{0.62, -0.70, 0.36};
    const double len = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    for (int a = 0; a < 3; ++a) v.camera.eye[a] = c[a] + dir[a] / len * dist;
    v.camera.target = c;
    v.camera.up = {0, 0, 1};
    v.isovalue = otsuThreshold(h);
    // DVR and MIP over the whole data range; the opacity transparent up to the Otsu threshold
    // (the background, which would otherwise fog the volume) and rising to opaque at the top.
    const double range = info.valueMax - info.valueMin;
    if (range > 0) {
        v.dvr.window = v.mip.window = Window{info.valueMin, info.valueMax};
        const double t0 = std::clamp((v.isovalue - info.valueMin) / range, 0.01, 0.99);
        v.transfer.opacity = {{0.0, 0.0}, {t0, 0.0}, {1.0, 1.0}};
    } else {
        v.dvr.window = v.mip.window = Window{info.valueMin, info.valueMin + 1};
    }
    v.width = width;
    v.height = height;
    return v;
}

ViewLimits limitsFor(const DataInfo& info, uint32_t maxWidth, uint32_t maxHeight) {
    ViewLimits l;
    l.valueMin = info.valueMin;
    l.valueMax = info.valueMax;
    l.timesteps = info.timesteps;
    l.maxWidth = maxWidth;
    l.maxHeight = maxHeight;
    double ext = 1;
    for (int a = 0; a < 3; ++a) ext = std::max(ext, double(info.dims[a]) * info.spacing[a]);
    if (info.indexToWorld)  // the camera may sit around a world origin far from 0
        for (int a = 0; a < 3; ++a) ext = std::max(ext, std::fabs(info.indexToWorld->m[a][3]));
    l.maxCoordinate = std::max(1e6, ext * 1e3);
    return l;
}

}  // namespace vmdsm::viewer
