// The renderer for uint8_t voxels, every access policy (render_instances.h).
#include "cluster/render_instances.h"

namespace vmdsm::render {

template class TileRenderer<volume::PointerAccess<uint8_t>>;
template class TileRenderer<dsm::ObjectAccess1<uint8_t>>;
template class TileRenderer<dsm::ObjectAccess8<uint8_t>>;
template class TileRenderer<dsm::ObjectAccessMany<uint8_t>>;

}  // namespace vmdsm::render
