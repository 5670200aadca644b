// The renderer for float voxels, every access policy (render_instances.h).
#include "cluster/render_instances.h"

namespace vmdsm::render {

template class TileRenderer<volume::PointerAccess<float>>;
template class TileRenderer<dsm::ObjectAccess1<float>>;
template class TileRenderer<dsm::ObjectAccess8<float>>;
template class TileRenderer<dsm::ObjectAccessMany<float>>;

}  // namespace vmdsm::render
