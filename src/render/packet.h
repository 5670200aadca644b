// Ray packets: 8 coherent primary rays of one tile, traced together (the packet path, switched
// by FrameSpec::packets / "packets" / --packets; off by default). This is the first piece of the
// SIMD packet renderer: the packet's rays are clipped against the region's box 8 at a time
// (AVX2 when the CPU has AVX2 and FMA, chosen at run time; the scalar loop otherwise), rays
// that miss the box are background without entering the traversal, and every other ray is traced
// by the scalar Traverser, which stays the reference. Not yet SIMD: the macrocell walk, the cell
// walk and the cell intersection (docs/renderer.md, "Ray packets").
//
// Exactness: the box test does, lane by lane, the operations of Traverser::begin in the same
// order (this file is compiled with -ffp-contract=off, so no multiply-add is fused), so a lane is
// culled exactly when begin() would reject its ray; a lane with anything begin() treats specially
// (a zero, subnormal or non-finite component) is never culled. Images are therefore bitwise
// those of the scalar path (Render.PacketsGiveBitwiseTheScalarImage).
//
// Determinism: a tile is cut into 4×2 pixel blocks in row-major order; a packet depends only on
// the tile and the frame, never on the thread.
//
// Pure functions; any thread.
#pragma once

#include <cstdint>

#include "render/ray.h"

namespace vmdsm::render {

inline constexpr int kPacketWidth = 8;
inline constexpr int kPacketCols = 4, kPacketRows = 2;  // pixels of one packet

// Eight rays in SoA form (world space). Lanes >= n are unused.
struct RayPacket {
    alignas(32) double ox[kPacketWidth], oy[kPacketWidth], oz[kPacketWidth];
    alignas(32) double dx[kPacketWidth], dy[kPacketWidth], dz[kPacketWidth];
    int n = 0;
    void set(int lane, const Ray& r) {
        ox[lane] = r.origin.x;
        oy[lane] = r.origin.y;
        oz[lane] = r.origin.z;
        dx[lane] = r.dir.x;
        dy[lane] = r.dir.y;
        dz[lane] = r.dir.z;
    }
};

// The region's box as Traverser::begin sees it: world → region-local voxel space by
// p·invSpacing - origin, the box [0, hi] per axis.
struct PacketBox {
    double invSpacing[3];
    double origin[3];
    double hi[3];  // nCells per axis (dims - 1)
};

// Bit i set: lane i may meet the box for t in [0, inf) and must be traced; clear: it misses
// (Traverser::begin would return false). Lanes >= n are clear.
unsigned packetBoxMaskScalar(const RayPacket& p, const PacketBox& box);
unsigned packetBoxMaskAvx2(const RayPacket& p, const PacketBox& box);  // needs AVX2 + FMA

// Whether this CPU runs the AVX2 kernels (checked once).
bool cpuHasAvx2Fma();
// The kernel for this CPU.
inline unsigned packetBoxMask(const RayPacket& p, const PacketBox& box) {
    return cpuHasAvx2Fma() ? packetBoxMaskAvx2(p, box) : packetBoxMaskScalar(p, box);
}

}  // namespace vmdsm::render
