// SlabPipeline's kernel (brick_kernel.h): one task, a run of bricks out of one slab.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <mutex>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "volume/slab_pipeline.h"

namespace vmdsm::volume::bricking {

namespace {

#if defined(__SSE2__)
// Bytes [x, x + 16) of 16 rows, transposed: column x + i (one byte of each row, row 0 first) is
// stored at dst + tx[i]. A 16 × 16 byte transpose in four rounds of unpacks.
inline void transposeStore16(const uint8_t* const* rows, uint64_t x, uint8_t* dst,
                             const uint64_t* tx) {
    __m128i a[16], b[16];
    for (int i = 0; i < 16; ++i)
        a[i] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rows[i] + x));
    for (int i = 0; i < 8; ++i) {  // pairs of rows: 2-byte column pieces
        b[i] = _mm_unpacklo_epi8(a[2 * i], a[2 * i + 1]);      // columns 0..7
        b[i + 8] = _mm_unpackhi_epi8(a[2 * i], a[2 * i + 1]);  // columns 8..15
    }
    for (int h = 0; h < 2; ++h)  // quads of rows: 4-byte pieces
        for (int i = 0; i < 4; ++i) {
            a[h * 8 + i] = _mm_unpacklo_epi16(b[h * 8 + 2 * i], b[h * 8 + 2 * i + 1]);
            a[h * 8 + i + 4] = _mm_unpackhi_epi16(b[h * 8 + 2 * i], b[h * 8 + 2 * i + 1]);
        }
    // a[h*8 + i]: columns h*8 + 0..3 of rows 4i..4i+3; a[h*8 + 4 + i]: columns h*8 + 4..7.
    for (int c = 0; c < 4; ++c)  // octets of rows: 8-byte pieces
        for (int i = 0; i < 2; ++i) {
            b[c * 4 + i] = _mm_unpacklo_epi32(a[c * 4 + 2 * i], a[c * 4 + 2 * i + 1]);
            b[c * 4 + i + 2] = _mm_unpackhi_epi32(a[c * 4 + 2 * i], a[c * 4 + 2 * i + 1]);
        }
    // b[c*4 + i]: columns 4c + 0..1 of rows 8i..8i+7; b[c*4 + 2 + i]: columns 4c + 2..3.
    for (int c = 0; c < 4; ++c)
        for (int j = 0; j < 2; ++j) {
            const __m128i lo = b[c * 4 + 2 * j], hi = b[c * 4 + 2 * j + 1];
            _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + tx[4 * c + 2 * j]),
                             _mm_unpacklo_epi64(lo, hi));
            _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + tx[4 * c + 2 * j + 1]),
                             _mm_unpackhi_epi64(lo, hi));
        }
}
#endif

}  // namespace

Error SlabPipeline::valueError(BadValue bad, double v, uint64_t x, uint64_t y, uint64_t z,
                         uint64_t slab) {
    const char* why = bad == BadValue::kNonFinite
                          ? (std::isnan(v) ? " is NaN" : " is infinite")
                          : bad == BadValue::kInexact
                                ? " cannot be stored exactly as float32 (beyond 2^24)"
                                : " is beyond float32's range";
    Error e = fail(src_.dataPath, ": voxel (", x, ", ", y, ", ", z, ") = ", v, why);
    if (bad == BadValue::kNonFinite)
        e.message += "; NaN and Inf are refused unless mapped to a value (--nan-to VALUE)";
    recordError(x + src_.dims[0] * (y + src_.dims[1] * z), slab, e);
    return e;
}

Status SlabPipeline::brick(const Slab& s, uint64_t task, BrickScratch& sc) {
    const uint64_t bx0 = task % runsPerRow_ * run_;
    const uint64_t bx1 = std::min(bx0 + run_, layout_.bricksPerAxis()[0]);
    const uint64_t by = task / runsPerRow_;
    return dispatchSample(src_.sampleType, [&](auto src, auto dst) {
        using S = decltype(src);
        using D = decltype(dst);
        return swap_ ? brickRun<S, D, true>(s, bx0, bx1, by, sc)
                     : brickRun<S, D, false>(s, bx0, bx1, by, sc);
    });
}

template <typename Src, typename Dst, bool kSwap>
Status SlabPipeline::brickRun(const Slab& s, uint64_t bx0, uint64_t bx1, uint64_t by, BrickScratch& sc) {
    const uint64_t E = layout_.brickEdge(), vpb = layout_.voxelsPerBrick();
    const uint64_t X = src_.dims[0], Y = src_.dims[1], Z = src_.dims[2];
    const uint64_t G = bx1 - bx0;
    const uint64_t xa = bx0 * E, y0 = by * E, z0 = s.index * E;
    const uint64_t nx = std::min(G * E, X - xa);  // real voxels of the run along x
    const uint64_t ny = std::min(E, Y - y0), nz = std::min(E, Z - z0);
    const uint64_t* tx = layout_.tableX();  // brick (0,0,0)'s entries are local offsets
    const uint64_t* ty = layout_.tableY();
    const uint64_t* tz = layout_.tableZ();
    Dst* bricks = reinterpret_cast<Dst*>(sc.bricks.data());
    Dst* row = reinterpret_cast<Dst*>(sc.row.data());
    const uint64_t c = opt_.macrocell.cellsPerMacrocell;
    macroRanges(xa, nx, X, c, l0_[0], sc.xr);
    macroRanges(y0, ny, Y, c, l0_[1], sc.yr);
    macroRanges(z0, nz, Z, c, l0_[2], sc.zr);
    const uint64_t nr = sc.xr.size(), nq = sc.yr.size(), np = sc.zr.size();
    sc.b.assign(nr * nq * nz, MinMax{kInf, -kInf});
    sc.c.resize(nr * nq * np);
    // Plain copies need no per-voxel conversion or check.
    constexpr bool kCopy = std::is_same_v<Src, Dst> && !kSwap && !std::is_floating_point_v<Src>;
    uint64_t mapped = 0;

    // Rows go in blocks of n × n (n = level-1 edge): n rows (y) of n planes (z). Inside a level-1
    // brick the offset is x·n² + y·n + z (eq. 2), so for one x the block's n² voxels are n²
    // consecutive voxels of the brick: the block is transposed and written n² at a time.
    // A block slot holds row (y, z) at (y % n)·n + z % n; past the edge (y ≥ ny or z ≥ nz) a
    // slot is read from the clamped row's slot (clamp-to-edge), which is the last one converted
    // for it. A row that needs neither conversion nor padding is read from the input in place.
    const uint64_t n = layout_.shape().n, RW = G * E;
    Dst* rows = row;  // n² rows of RW voxels
    Dst* colMin = reinterpret_cast<Dst*>(sc.colMin.data());  // n × nq rows of RW
    Dst* colMax = reinterpret_cast<Dst*>(sc.colMax.data());
    const Dst* slot[64 * 64];
    const Dst* rowOf[64 * 64];  // row (y % n, z % n) of the block: its values, wherever they are
    for (uint64_t pz0 = 0; pz0 < nz; pz0 += n) {
        for (uint64_t py0 = 0; py0 < E; py0 += n) {
            for (uint64_t ky = 0; ky < n && py0 + ky < ny; ++ky) {
                const uint64_t ly = py0 + ky;
                for (uint64_t kz = 0; kz < n && pz0 + kz < nz; ++kz) {
                    const uint64_t lz = pz0 + kz;
                    Dst* rk = rows + (ky * n + kz) * RW;
                    const uint8_t* in = s.data + ((lz * Y + (y0 + ly)) * X + xa) * sizeof(Src);
                    const Dst* rv = rk;  // the row's values (rk, or the input itself)
                    if constexpr (kCopy) {
                        if (nx == RW && reinterpret_cast<uintptr_t>(in) % alignof(Dst) == 0) {
                            rv = reinterpret_cast<const Dst*>(in);  // nothing to convert or pad
                        } else {
                            for (uint64_t lx = 0; lx < nx; ++lx) rk[lx] = load<Src, false>(in + lx * sizeof(Src));
                        }
                    } else {
                        for (uint64_t lx = 0; lx < nx; ++lx) {
                            const Src v = load<Src, kSwap>(in + lx * sizeof(Src));
                            const BadValue bad = convert(v, rk[lx], opt_.nanTo, mapped);
                            if (bad != BadValue::kNone) [[unlikely]]
                                return valueError(bad, double(v), xa + lx, y0 + ly, z0 + lz,
                                                  s.index);
                        }
                    }
                    if (rv == rk)
                        for (uint64_t lx = nx; lx < RW; ++lx) rk[lx] = rk[nx - 1];  // clamp in x
                    rowOf[ky * n + kz] = rv;
                    // Macrocells: element-wise min/max over the rows of each y-range holding ly
                    // (vectorizes), then, at the range's last row, over each x-range.
                    for (uint64_t q = 0; q < nq; ++q) {
                        if (ly < sc.yr[q].lo || ly > sc.yr[q].hi) continue;
                        Dst* cmin = colMin + (kz * nq + q) * RW;
                        Dst* cmax = colMax + (kz * nq + q) * RW;
                        if (ly == sc.yr[q].lo) {
                            std::copy(rv, rv + nx, cmin);
                            std::copy(rv, rv + nx, cmax);
                        } else {
                            for (uint64_t lx = 0; lx < nx; ++lx) {
                                cmin[lx] = std::min(cmin[lx], rv[lx]);
                                cmax[lx] = std::max(cmax[lx], rv[lx]);
                            }
                        }
                        if (ly != sc.yr[q].hi) continue;
                        for (uint64_t r = 0; r < nr; ++r) {
                            Dst lo = cmin[sc.xr[r].lo], hi = cmax[sc.xr[r].lo];
                            for (uint32_t lx = sc.xr[r].lo + 1; lx <= sc.xr[r].hi; ++lx) {
                                lo = std::min(lo, cmin[lx]);
                                hi = std::max(hi, cmax[lx]);
                            }
                            sc.b[(r * nq + q) * nz + lz] = MinMax{float(lo), float(hi)};
                        }
                    }
                }
            }
            for (uint64_t ky = 0; ky < n; ++ky)
                for (uint64_t kz = 0; kz < n; ++kz) {
                    const uint64_t sy = std::min(py0 + ky, ny - 1) % n;
                    const uint64_t sz = std::min(pz0 + kz, nz - 1) % n;
                    slot[ky * n + kz] = rowOf[sy * n + sz];
                }
            const uint64_t base = ty[py0] + tz[pz0];
            for (uint64_t g = 0; g < G; ++g) {
                Dst* br = bricks + g * vpb + base;
                const uint64_t gx = g * E;
                uint64_t lx = 0;
#if defined(__SSE2__)
                if constexpr (sizeof(Dst) == 1) {
                    if (n == 4)
                        for (; lx + 16 <= E; lx += 16) transposeStore16(slot, gx + lx, br, tx + lx);
                }
#endif
                for (; lx < E; ++lx) {
                    Dst* d = br + tx[lx];
                    for (uint64_t k = 0; k < n * n; ++k) d[k] = slot[k][gx + lx];
                }
            }
        }
    }
    const uint64_t zDone = std::min(E, (nz + n - 1) / n * n);  // planes written above
    for (uint64_t g = 0; g < G; ++g) {
        Dst* br = bricks + g * vpb;
        // Clamp-to-edge in z: whole groups of planes past the volume repeat plane nz - 1.
        for (uint64_t lz = zDone; lz < E; ++lz)
            for (uint64_t lx = 0; lx < E; ++lx)
                for (uint64_t ly = 0; ly < E; ++ly)
                    br[tx[lx] + ty[ly] + tz[lz]] = br[tx[lx] + ty[ly] + tz[nz - 1]];
        Status st = writer_.writeBrick(layout_.brickNumber(bx0 + g, by, s.index), br);
        if (!st.ok()) {
            recordError(xa + g * E + X * (y0 + Y * z0), s.index, st.error());
            return st;
        }
    }

    // Reduce the partials over z (into sc.b's first entries, unlocked), then merge into level 0.
    for (uint64_t p = 0; p < np; ++p)
        for (uint64_t q = 0; q < nq; ++q)
            for (uint64_t r = 0; r < nr; ++r) {
                float lo = kInf, hi = -kInf;
                for (uint64_t lz = sc.zr[p].lo; lz <= sc.zr[p].hi; ++lz) {
                    const MinMax& m = sc.b[(r * nq + q) * nz + lz];
                    lo = std::min(lo, m.min);
                    hi = std::max(hi, m.max);
                }
                sc.c[(p * nq + q) * nr + r] = MinMax{lo, hi};
            }
    {
        std::lock_guard lk(mcMu_);
        for (uint64_t p = 0; p < np; ++p)
            for (uint64_t q = 0; q < nq; ++q) {
                MinMax* acc = &acc_[(sc.zr[p].index * l0_[1] + sc.yr[q].index) * l0_[0]];
                const MinMax* part = &sc.c[(p * nq + q) * nr];
                for (uint64_t r = 0; r < nr; ++r) {  // consecutive x-ranges: consecutive entries
                    MinMax& g = acc[sc.xr[r].index];
                    g.min = std::min(g.min, part[r].min);
                    g.max = std::max(g.max, part[r].max);
                }
            }
    }
    if (mapped) mapped_.fetch_add(mapped);
    brickedBytes_.fetch_add(nx * ny * nz * sizeof(Src));
    return {};
}

}  // namespace vmdsm::volume::bricking
