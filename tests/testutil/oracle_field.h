// The DSM tests' oracle field (tests/vmdsm and the cluster test node tests/cluster/dsm_node.cpp):
// distinct-looking values everywhere, padding included, exact in every voxel type, so a voxel
// read through any store can be compared with its known value. Pure function; any thread.
#pragma once

#include <cstdint>

namespace vmdsm::testutil {

inline double oracleValue(uint64_t x, uint64_t y, uint64_t z) {
    return double((x * 7 + y * 13 + z * 31 + (x * y) % 11 + (y * z) % 5) & 0xff);
}

}  // namespace vmdsm::testutil
