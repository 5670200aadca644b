// The renderer for int16_t voxels, every access policy (render_instances.h).
#include "cluster/render_instances.h"

namespace vmdsm::render {

template class TileRenderer<volume::PointerAccess<int16_t>>;
template class TileRenderer<dsm::ObjectAccess1<int16_t>>;
template class TileRenderer<dsm::ObjectAccess8<int16_t>>;
template class TileRenderer<dsm::ObjectAccessMany<int16_t>>;

}  // namespace vmdsm::render
