// The packet kernels (packet.h). Compiled with -ffp-contract=off (src/render/CMakeLists.txt):
// the lanes must round like Traverser::begin, which has no fused multiply-add.
#include "render/packet.h"

#include <cmath>
#include <limits>

#include <immintrin.h>

namespace vmdsm::render {
namespace {

// A culled lane must miss by more than this (relative), so that a rounding difference between
// this code and Traverser::begin (a compiler that fuses there, say) can never cull a ray that
// begin() would trace; such near-grazing rays are simply traced.
constexpr double kCullMargin = 1e-9;

}  // namespace

unsigned packetBoxMaskScalar(const RayPacket& p, const PacketBox& box) {
    unsigned mask = 0;
    for (int i = 0; i < p.n; ++i) {
        const double org[3] = {p.ox[i], p.oy[i], p.oz[i]}, dir[3] = {p.dx[i], p.dy[i], p.dz[i]};
        double tNear = 0, tFar = std::numeric_limits<double>::infinity();
        bool special = false;
        for (int a = 0; a < 3; ++a) {
            const double o = org[a] * box.invSpacing[a] - box.origin[a];
            const double d = dir[a] * box.invSpacing[a];
            const double inv = 1.0 / d;
            if (!std::isfinite(o) || !std::isfinite(d) || !std::isfinite(inv) || d == 0) {
                special = true;  // begin() treats it specially: trace it
                break;
            }
            double ta = (0.0 - o) * inv, tb = (box.hi[a] - o) * inv;
            if (ta > tb) std::swap(ta, tb);
            tNear = std::max(tNear, ta);
            tFar = std::min(tFar, tb);
        }
        if (special || !(tNear - tFar > kCullMargin * (1.0 + std::abs(tFar)))) mask |= 1u << i;
    }
    return mask;
}

__attribute__((target("avx2,fma"))) unsigned packetBoxMaskAvx2(const RayPacket& p,
                                                                 const PacketBox& box) {
    const __m256d inf = _mm256_set1_pd(std::numeric_limits<double>::infinity());
    const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0);
    const __m256d absMask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL));
    const double* po[3] = {p.ox, p.oy, p.oz};
    const double* pd[3] = {p.dx, p.dy, p.dz};
    unsigned mask = 0;
    for (int h = 0; h < kPacketWidth; h += 4) {
        __m256d tNear = zero, tFar = inf;
        __m256d special = _mm256_setzero_pd();  // all ones where a lane is special
        for (int a = 0; a < 3; ++a) {
            const __m256d is = _mm256_set1_pd(box.invSpacing[a]);
            const __m256d o = _mm256_sub_pd(_mm256_mul_pd(_mm256_load_pd(po[a] + h), is),
                                            _mm256_set1_pd(box.origin[a]));
            const __m256d d = _mm256_mul_pd(_mm256_load_pd(pd[a] + h), is);
            const __m256d inv = _mm256_div_pd(one, d);
            // |x| not below inf (unordered: NaN too) marks a non-finite lane.
            special = _mm256_or_pd(special,
                                   _mm256_cmp_pd(_mm256_and_pd(o, absMask), inf, _CMP_NLT_UQ));
            special = _mm256_or_pd(special,
                                   _mm256_cmp_pd(_mm256_and_pd(d, absMask), inf, _CMP_NLT_UQ));
            special = _mm256_or_pd(special,
                                   _mm256_cmp_pd(_mm256_and_pd(inv, absMask), inf, _CMP_NLT_UQ));
            special = _mm256_or_pd(special, _mm256_cmp_pd(d, zero, _CMP_EQ_OQ));
            const __m256d ta = _mm256_mul_pd(_mm256_sub_pd(zero, o), inv);
            const __m256d tb = _mm256_mul_pd(_mm256_sub_pd(_mm256_set1_pd(box.hi[a]), o), inv);
            tNear = _mm256_max_pd(tNear, _mm256_min_pd(ta, tb));
            tFar = _mm256_min_pd(tFar, _mm256_max_pd(ta, tb));
        }
        // Cull where tNear - tFar > margin·(1 + |tFar|) and the lane is ordinary.
        const __m256d thr = _mm256_mul_pd(_mm256_set1_pd(kCullMargin),
                                          _mm256_add_pd(one, _mm256_and_pd(tFar, absMask)));
        const __m256d miss = _mm256_andnot_pd(
            special, _mm256_cmp_pd(_mm256_sub_pd(tNear, tFar), thr, _CMP_GT_OQ));
        mask |= unsigned(~_mm256_movemask_pd(miss) & 0xf) << h;
    }
    return p.n >= kPacketWidth ? mask : mask & ((1u << p.n) - 1);
}

bool cpuHasAvx2Fma() {
    static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    return has;
}

}  // namespace vmdsm::render
