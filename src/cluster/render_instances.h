// The renderer, compiled once per voxel type and access policy that dsm::visitAccess can hand it
// (volume::dispatchVoxel × {PointerAccess, ObjectAccess1, ObjectAccess8, ObjectAccessMany}), in
// render_instances_<type>.cpp, and declared extern here. Every file that renders a dataset (the
// local and the worker runs, the viewer's frame sources, `vmdsm render`) includes this header,
// so it links those instances instead of compiling its own: a TileRenderer<A> holds nine tile
// kernels, one per effects set (tile_renderer.h), and each of those files instantiating all
// sixteen of them made them the slowest of the build. A policy not listed here (the tests' own)
// is instantiated where it is used, as before.
#pragma once

#include <cstdint>

#include "render/tile_renderer.h"
#include "vmdsm/object_access.h"
#include "volume/voxel_access.h"

namespace vmdsm::render {

extern template class TileRenderer<volume::PointerAccess<uint8_t>>;
extern template class TileRenderer<dsm::ObjectAccess1<uint8_t>>;
extern template class TileRenderer<dsm::ObjectAccess8<uint8_t>>;
extern template class TileRenderer<dsm::ObjectAccessMany<uint8_t>>;
extern template class TileRenderer<volume::PointerAccess<uint16_t>>;
extern template class TileRenderer<dsm::ObjectAccess1<uint16_t>>;
extern template class TileRenderer<dsm::ObjectAccess8<uint16_t>>;
extern template class TileRenderer<dsm::ObjectAccessMany<uint16_t>>;
extern template class TileRenderer<volume::PointerAccess<int16_t>>;
extern template class TileRenderer<dsm::ObjectAccess1<int16_t>>;
extern template class TileRenderer<dsm::ObjectAccess8<int16_t>>;
extern template class TileRenderer<dsm::ObjectAccessMany<int16_t>>;
extern template class TileRenderer<volume::PointerAccess<float>>;
extern template class TileRenderer<dsm::ObjectAccess1<float>>;
extern template class TileRenderer<dsm::ObjectAccess8<float>>;
extern template class TileRenderer<dsm::ObjectAccessMany<float>>;

}  // namespace vmdsm::render
