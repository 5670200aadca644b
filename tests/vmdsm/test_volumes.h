// Oracles shared by the DSM tests: small layouts and a voxel function whose every value is known.
#pragma once

#include <cstdint>
#include <memory>

#include "testutil/oracle_field.h"
#include "vmdsm/brick_source.h"
#include "volume/brick_layout.h"

namespace vmdsm::dsm::testing {

// Distinct-looking values everywhere (padding included), exact in every voxel type; shared with
// the cluster test node (tests/testutil/oracle_field.h).
using vmdsm::testutil::oracleValue;

inline volume::BrickLayout makeLayout(volume::Dims3 dims,
                                      volume::VoxelType t = volume::VoxelType::kUint8) {
    return volume::BrickLayout::create(dims, t).value();
}

inline std::unique_ptr<FunctionBrickSource> makeOracleSource(const volume::BrickLayout& l) {
    return makeVoxelFunctionSource(l, oracleValue, "oracle");
}

}  // namespace vmdsm::dsm::testing
