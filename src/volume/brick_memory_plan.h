// The bricker's memory plan (bricker.h, "Memory"): what one slab of input takes, how many slab
// buffers fit, and everything else the process allocates (macrocells, address tables, per-thread
// scratch, decoder state, the program itself), counted against the bound before anything is
// read or written. Pure functions; any thread.
#pragma once

#include <cstdint>

#include "volume/brick_layout.h"
#include "volume/importers/import_source.h"
#include "volume/result.h"
#include "volume/volume_header.h"

namespace vmdsm::volume {

// The allowance for the program itself (code, libraries, stacks, allocator slack) counted in
// every plan, so that the bound holds for the whole process's resident memory. A program that is
// already larger (`vmdsm` maps a few hundred shared libraries) passes its own figure in
// BrickerOptions::programBytes.
inline constexpr uint64_t kProgramAllowance = uint64_t(24) << 20;

struct MemoryPlan {
    uint64_t planes = 0;        // z-planes per slab (brickEdge, fewer if the volume is thinner)
    uint64_t slabBytes = 0;     // one slab as stored in the input
    unsigned slabBuffers = 0;   // 2: overlapped reading, 1: not
    uint64_t fixedBytes = 0;    // everything else, program allowance included
    uint64_t totalBytes() const { return slabBytes * slabBuffers + fixedBytes; }
};

// Fails (naming the input) when one slab and the fixed part exceed `budget`.
Result<MemoryPlan> planMemory(const ImportSource& src, const BrickLayout& layout, unsigned threads,
                              const MacrocellParams& macrocell, uint64_t budget,
                              uint64_t programBytes = kProgramAllowance);

}  // namespace vmdsm::volume
