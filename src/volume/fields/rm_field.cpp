// The Richtmyer–Meshkov-like mixing layer (docs/design.md "The Richtmyer–Meshkov-like volume",
// docs/generators.md "rm"). In voxel coordinates, with S = the largest dimension, τ = t/270:
//
//     value = unit · (lo + (hi − lo) · e),   e = clamp(e0 + 4·e0·(1 − e0)·M(x,y,z), 0, 1)
//     e0    = smoothstep(−1, 1, (x − c − H(y,z) − D(x,y,z)) / W)
//
//   c  = (Dx − 1)/2: the mean interface position. The interface is normal to x, the 1920 axis of
//        the paper's 1920×2048×2048 volume; low values (lo) below it, high values (hi) above.
//   H  = the interface perturbation: 2D gradient noise, wavelengths S/2 … S/16, amplitude
//        S·(kH0 + kH1·τ): the long-wavelength modes that grow into bubbles and spikes.
//   D  = large-scale 3D displacement (lattice spacings S/8, S/16), amplitude S·kD·τ^kExp: it
//        depends on x too, so the sheet folds over (mushroom caps, overhangs).
//   W  = the mixing layer's half-thickness, max(kMinWidth voxels, S·(kW0 + kW1·τ^kExp)).
//   M  = the mixing: 3D gradient noise octaves k = 0, 1, … with lattice spacing S/16 / 2^k and
//        dimensionless amplitude kM·τ^kMExp·kMGain^k·ramp_k(τ), where ramp_k switches octave k on
//        between τ = kOnset·k and kOnset·k + kRamp: finer scales appear later (the turbulent
//        cascade). Octaves finer than the sampling carries (lattice spacing < 4 voxels) fade out
//        and < 2 are dropped, so a small volume looks like a box-filtered large one.
//
// The weight 4·e0·(1 − e0) confines the mixing to the layer: outside |x − c − H − D| < W the value
// is exactly lo or hi, so macrocells there are constant and skipped. Inside, every isovalue
// between lo and hi is a level set of a smooth profile plus multi-scale noise, i.e. a folded,
// blobby, multi-scale sheet at its own depth in the layer ("very turbulent surfaces at all
// isovalues", paper §5), and a change of isovalue moves the surface into other bricks.
#include <algorithm>
#include <cassert>
#include <cmath>

#include "volume/fields/field.h"
#include "volume/fields/lattice_noise.h"

namespace vmdsm::volume::detail {

namespace {

// Calibration constants, chosen so that the ray proxy of iso_complexity.h grows like the brick
// accesses of the paper's Table 5 (docs/generators.md, "Calibration").
constexpr double kLo = 0.1, kHi = 0.9;     // the two sides, as a fraction of the type's range
constexpr double kH0 = 0.003, kH1 = 0.15;  // interface perturbation amplitude / S
constexpr double kD = 0.25, kExp = 0.85;   // large-scale displacement amplitude / S; growth exponent
constexpr double kW0 = 0.003, kW1 = 0.12;  // layer half-thickness / S
constexpr double kMinWidth = 1.5;          // voxels
constexpr double kM = 1.5, kMExp = 0.65;   // mixing amplitude (dimensionless) and growth exponent
constexpr double kMGain = 0.7;             // mixing amplitude ratio between octaves
constexpr double kOnset = 0.09, kRamp = 0.2;  // octave k appears over [kOnset·k, +kRamp]
constexpr int kOctavesH = 4, kOctavesD = 2, kMaxOctavesM = 12;

struct Octave {
    double inv;      // 1 / lattice spacing (voxels)
    double off[3];   // lattice offset, in lattice units
    uint64_t key;
    float amp;       // voxels
};

double unitFloat(uint64_t h) { return double(h >> 11) * (1.0 / 9007199254740992.0); }

Octave makeOctave(uint64_t seed, uint64_t salt, double spacing, double amp) {
    Octave o;
    o.inv = 1.0 / spacing;
    o.key = mix64(mix64(seed) ^ mix64(salt));
    for (int a = 0; a < 3; ++a) o.off[a] = unitFloat(mix64(o.key + uint64_t(a) + 1));
    o.amp = float(amp);
    return o;
}

// 1 for λ ≥ 4 voxels, 0 for λ ≤ 2, linear between.
double resolutionFade(double spacing) { return std::clamp((spacing - 2.0) / 2.0, 0.0, 1.0); }

class RmField final : public Field {
public:
    explicit RmField(const GenSpec& s) {
        const double S = double(std::max({s.dims[0], s.dims[1], s.dims[2]}));
        const double tau = double(s.timestep) / double(kMaxTimestep);
        c_ = float(0.5 * double(s.dims[0] - 1));
        const double unit = unitScale(s.type);
        base_ = float(unit * kLo);
        span_ = float(unit * (kHi - kLo));
        iso_ = unit * 0.5 * (kLo + kHi);
        invW_ = float(1.0 / std::max(kMinWidth, S * (kW0 + kW1 * std::pow(tau, kExp))));

        const double ampH = S * (kH0 + kH1 * tau);
        for (int k = 0; k < kOctavesH; ++k) {
            const double spacing = S / 2.0 / double(1 << k);
            const double a = ampH * std::pow(0.5, k) * resolutionFade(spacing);
            if (a > 0) octH_.push_back(makeOctave(s.seed, 0x100 + uint64_t(k), spacing, a));
        }
        const double ampD = S * kD * std::pow(tau, kExp);
        for (int k = 0; k < kOctavesD; ++k) {
            const double spacing = S / 8.0 / double(1 << k);
            const double a = ampD * std::pow(0.5, k) * resolutionFade(spacing);
            if (a > 0) octD_.push_back(makeOctave(s.seed, 0x200 + uint64_t(k), spacing, a));
        }
        const double ampM = kM * std::pow(tau, kMExp);
        for (int k = 0; k < kMaxOctavesM; ++k) {
            const double spacing = S / 16.0 / double(1 << k);
            if (spacing < 2.0) break;
            const double ramp = std::clamp((tau - kOnset * k) / kRamp, 0.0, 1.0);
            const double a = ampM * std::pow(kMGain, k) * ramp * resolutionFade(spacing);
            if (a > 0) octM_.push_back(makeOctave(s.seed, 0x300 + uint64_t(k), spacing, a));
        }
    }

    double value(double x, double y, double z) const override {
        return double(shade(float(x), interface(y, z), noise3(octD_, x, y, z), noise3(octM_, x, y, z)));
    }

    void evalBox(const double* xs, size_t nx, const double* ys, size_t ny, const double* zs,
                 size_t nz, double* out, std::vector<float>& scratch) const override;

    double defaultIsovalue() const override { return iso_; }

private:
    float shade(float x, float h, float d, float m) const {
        float t = std::clamp(((x - c_) - h - d) * invW_ * 0.5f + 0.5f, 0.0f, 1.0f);
        const float e0 = t * t * (3.0f - 2.0f * t);
        const float e = std::clamp(e0 + 4.0f * e0 * (1.0f - e0) * m, 0.0f, 1.0f);
        return base_ + span_ * e;
    }

    // H(y, z): 2D gradient noise, one point.
    float interface(double y, double z) const {
        float h = 0.0f;
        for (const Octave& o : octH_) {
            const AxisSample sy = axisSample(y, o.inv, o.off[0]), sz = axisSample(z, o.inv, o.off[1]);
            float c[2][2];
            for (int a = 0; a < 2; ++a)
                for (int b = 0; b < 2; ++b) {
                    const Gradient g = latticeGradient(o.key, sy.i + a, sz.i + b, 0);
                    c[a][b] = g.x * (sy.f - float(a)) + g.y * (sz.f - float(b));
                }
            h += o.amp * lerp(lerp(c[0][0], c[0][1], sz.w), lerp(c[1][0], c[1][1], sz.w), sy.w);
        }
        return h;
    }

    // Σ over `octaves` of amp·noise at one point, in the passes accumulateOctave makes over a
    // box (z, then y, then x):
    //   z: X1 = lerp(g.x), Y1 = lerp(g.y), Z1 = lerp(g.z·(fz − c))   for each of the 4 (a, b)
    //   y: X2 = lerp(X1),  R2 = lerp(Y1·(fy − b) + Z1)                 for each a
    //   x: v  = lerp(X2·(fx − a) + R2)
    static float noise3(const std::vector<Octave>& octaves, double x, double y, double z) {
        float t = 0.0f;
        for (const Octave& o : octaves) {
            const AxisSample sx = axisSample(x, o.inv, o.off[0]);
            const AxisSample sy = axisSample(y, o.inv, o.off[1]);
            const AxisSample sz = axisSample(z, o.inv, o.off[2]);
            float x1[2][2], y1[2][2], z1[2][2];
            for (int a = 0; a < 2; ++a)
                for (int b = 0; b < 2; ++b) {
                    const Gradient g0 = latticeGradient(o.key, sx.i + a, sy.i + b, sz.i);
                    const Gradient g1 = latticeGradient(o.key, sx.i + a, sy.i + b, sz.i + 1);
                    x1[a][b] = lerp(g0.x, g1.x, sz.w);
                    y1[a][b] = lerp(g0.y, g1.y, sz.w);
                    z1[a][b] = lerp(g0.z * sz.f, g1.z * (sz.f - 1.0f), sz.w);
                }
            float x2[2], r2[2];
            for (int a = 0; a < 2; ++a) {
                x2[a] = lerp(x1[a][0], x1[a][1], sy.w);
                r2[a] = lerp(y1[a][0] * sy.f + z1[a][0], y1[a][1] * (sy.f - 1.0f) + z1[a][1], sy.w);
            }
            t += o.amp * lerp(x2[0] * sx.f + r2[0], x2[1] * (sx.f - 1.0f) + r2[1], sx.w);
        }
        return t;
    }

    static void accumulateOctave(const Octave& o, const double* xs, size_t nx, const double* ys,
                                 size_t ny, const double* zs, size_t nz, float* acc,
                                 std::vector<float>& tmp);

    float c_ = 0, base_ = 0, span_ = 0, invW_ = 1;
    double iso_ = 0;
    std::vector<Octave> octH_, octD_, octM_;
};

// Adds o.amp·noise over the box to acc (row-major, x slowest): the footprint's gradients once,
// then the three passes of turbulence(), each over a whole plane of the box.
void RmField::accumulateOctave(const Octave& o, const double* xs, size_t nx, const double* ys,
                               size_t ny, const double* zs, size_t nz, float* acc,
                               std::vector<float>& tmp) {
    assert(nx <= 256 && ny <= 256 && nz <= 256);  // a level-3 brick edge is at most 256
    AxisSample sx[256], sy[256], sz[256];
    int64_t lo[3], hi[3];
    const double* cs[3] = {xs, ys, zs};
    const size_t ns[3] = {nx, ny, nz};
    AxisSample* ss[3] = {sx, sy, sz};
    for (int a = 0; a < 3; ++a) {
        lo[a] = INT64_MAX;
        hi[a] = INT64_MIN;
        for (size_t i = 0; i < ns[a]; ++i) {
            ss[a][i] = axisSample(cs[a][i], o.inv, o.off[a]);
            lo[a] = std::min(lo[a], ss[a][i].i);
            hi[a] = std::max(hi[a], ss[a][i].i);
        }
    }
    const size_t f0 = size_t(hi[0] - lo[0] + 2), f1 = size_t(hi[1] - lo[1] + 2),
                 f2 = size_t(hi[2] - lo[2] + 2);
    const size_t n1 = f0 * f1 * nz, n2 = f0 * ny * nz;
    static thread_local std::vector<Gradient> grads;
    grads.resize(f0 * f1 * f2);
    Gradient* G = grads.data();
    tmp.resize(3 * n1 + 2 * n2);
    float* X1 = tmp.data();
    float* Y1 = X1 + n1;
    float* Z1 = Y1 + n1;
    float* X2 = Z1 + n1;
    float* R2 = X2 + n2;
    for (size_t a = 0; a < f0; ++a)
        for (size_t b = 0; b < f1; ++b)
            for (size_t c = 0; c < f2; ++c)
                G[(a * f1 + b) * f2 + c] = latticeGradient(o.key, lo[0] + int64_t(a),
                                                           lo[1] + int64_t(b), lo[2] + int64_t(c));
    // z pass
    for (size_t ab = 0; ab < f0 * f1; ++ab)
        for (size_t k = 0; k < nz; ++k) {
            const Gradient* g = G + ab * f2 + size_t(sz[k].i - lo[2]);
            const float f = sz[k].f, w = sz[k].w;
            X1[ab * nz + k] = lerp(g[0].x, g[1].x, w);
            Y1[ab * nz + k] = lerp(g[0].y, g[1].y, w);
            Z1[ab * nz + k] = lerp(g[0].z * f, g[1].z * (f - 1.0f), w);
        }
    // y pass
    for (size_t a = 0; a < f0; ++a)
        for (size_t j = 0; j < ny; ++j) {
            const size_t r0 = (a * f1 + size_t(sy[j].i - lo[1])) * nz, r1 = r0 + nz;
            float* x2 = X2 + (a * ny + j) * nz;
            float* r2 = R2 + (a * ny + j) * nz;
            const float f = sy[j].f, f1m = f - 1.0f, w = sy[j].w;
            for (size_t k = 0; k < nz; ++k) {
                x2[k] = lerp(X1[r0 + k], X1[r1 + k], w);
                r2[k] = lerp(Y1[r0 + k] * f + Z1[r0 + k], Y1[r1 + k] * f1m + Z1[r1 + k], w);
            }
        }
    // x pass
    const size_t plane = ny * nz;
    for (size_t i = 0; i < nx; ++i) {
        const size_t p0 = size_t(sx[i].i - lo[0]) * plane, p1 = p0 + plane;
        const float f = sx[i].f, f1m = f - 1.0f, w = sx[i].w, amp = o.amp;
        float* d = acc + i * plane;
        for (size_t jk = 0; jk < plane; ++jk)
            d[jk] += amp * lerp(X2[p0 + jk] * f + R2[p0 + jk], X2[p1 + jk] * f1m + R2[p1 + jk], w);
    }
}

void RmField::evalBox(const double* xs, size_t nx, const double* ys, size_t ny, const double* zs,
                      size_t nz, double* out, std::vector<float>& scratch) const {
    const size_t plane = ny * nz, nv = nx * plane;
    scratch.assign(2 * nv + plane, 0.0f);
    static thread_local std::vector<float> tmp;  // octave temporaries (footprint × box faces)
    float* accD = scratch.data();
    float* accM = accD + nv;
    float* h = accM + nv;
    for (const Octave& o : octD_) accumulateOctave(o, xs, nx, ys, ny, zs, nz, accD, tmp);
    for (const Octave& o : octM_) accumulateOctave(o, xs, nx, ys, ny, zs, nz, accM, tmp);
    for (size_t j = 0; j < ny; ++j)
        for (size_t k = 0; k < nz; ++k) h[j * nz + k] = interface(ys[j], zs[k]);
    for (size_t i = 0; i < nx; ++i) {
        const float x = float(xs[i]);
        const float* d = accD + i * plane;
        const float* m = accM + i * plane;
        double* o = out + i * plane;
        for (size_t jk = 0; jk < plane; ++jk) o[jk] = double(shade(x, h[jk], d[jk], m[jk]));
    }
}

}  // namespace

std::unique_ptr<Field> makeRmField(const GenSpec& s) { return std::make_unique<RmField>(s); }

}  // namespace vmdsm::volume::detail
