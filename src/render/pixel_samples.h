// pixelSample(): where sample s of n goes inside pixel (x, y) for antialiasing
// (FrameSpec::samplesPerPixel): correlated multi-jittered sampling (Kensler 2013, "Correlated
// Multi-Jittered Sampling", Pixar TM 13-01). The n points are stratified in 2D (an m × ⌈n/m⌉
// grid, m = ⌊√n⌋) and in each axis alone (n strata in y, m in x), which plain jitter is not.
//
// Deterministic: the pattern is a hash of the pixel's coordinates, so a pixel's samples are the
// same whatever thread, tile order or DSM mode renders it (images stay bitwise reproducible),
// and neighbouring pixels get different patterns (no visible structure). Integer hashing in
// uint32 (wraparound is the hash), the positions in double.
//
// Pure functions; any thread.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace vmdsm::render {

namespace detail {

// A pseudo-random permutation of 0..l-1 chosen by p (Kensler's permute).
inline uint32_t cmjPermute(uint32_t i, uint32_t l, uint32_t p) {
    uint32_t w = l - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    do {
        i ^= p;
        i *= 0xe170893du;
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i *= 0x0929eb3fu;
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i *= 1u | p >> 27;
        i *= 0x6935fa69u;
        i ^= (i & w) >> 11;
        i *= 0x74dcb303u;
        i ^= (i & w) >> 2;
        i *= 0x9e501cc3u;
        i ^= (i & w) >> 2;
        i *= 0xc860a3dfu;
        i &= w;
        i ^= i >> 5;
    } while (i >= l);  // cycle-walking: at most a few rounds (l > w / 2)
    return (i + p) % l;
}

// A number in [0, 1) from (i, p) (Kensler's randfloat).
inline double cmjRandom(uint32_t i, uint32_t p) {
    i ^= p;
    i ^= i >> 17;
    i ^= i >> 10;
    i *= 0xb36534e5u;
    i ^= i >> 12;
    i ^= i >> 21;
    i *= 0x93fc4795u;
    i ^= 0xdf6e307fu;
    i ^= i >> 17;
    i *= 1u | p >> 18;
    return double(i) * (1.0 / 4294967296.0);
}

}  // namespace detail

struct PixelOffset {
    double x, y;  // inside the pixel, [0, 1)
};

// Sample s (0..n-1) of n in pixel (x, y).
inline PixelOffset pixelSample(uint32_t s, uint32_t n, int x, int y) {
    uint32_t p = uint32_t(x) * 0x8da6b343u ^ uint32_t(y) * 0xd8163841u;
    p ^= p >> 15;
    p *= 0x2c1b3c6du;
    p ^= p >> 12;
    const uint32_t m = std::max<uint32_t>(1, uint32_t(std::sqrt(double(n))));
    const uint32_t rows = (n + m - 1) / m;
    s = detail::cmjPermute(s, n, p * 0x51633e2du);
    const uint32_t sx = detail::cmjPermute(s % m, m, p * 0x68bc21ebu);
    const uint32_t sy = detail::cmjPermute(s / m, rows, p * 0x02e5be93u);
    const double jx = detail::cmjRandom(s, p * 0x967a889bu);
    const double jy = detail::cmjRandom(s, p * 0x368cc8b7u);
    return {(double(sx) + (double(sy) + jx) / double(rows)) / double(m),
            (double(s) + jy) / double(n)};
}

}  // namespace vmdsm::render
