// The renderer for uint16_t voxels, every access policy (render_instances.h).
#include "cluster/render_instances.h"

namespace vmdsm::render {

template class TileRenderer<volume::PointerAccess<uint16_t>>;
template class TileRenderer<dsm::ObjectAccess1<uint16_t>>;
template class TileRenderer<dsm::ObjectAccess8<uint16_t>>;
template class TileRenderer<dsm::ObjectAccessMany<uint16_t>>;

}  // namespace vmdsm::render
