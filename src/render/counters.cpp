#include "render/counters.h"

namespace vmdsm::render {

std::string RenderCounters::toString() const {
    std::string s;
    auto line = [&](const char* name, uint64_t v) {
        s += name;
        s += ' ';
        s += std::to_string(v);
        s += '\n';
    };
    line("primary_rays", primaryRays);
    line("shadow_rays", shadowRays);
    line("hits", hits);
    line("macrocells_visited", macrocellsVisited);
    line("macrocells_skipped", macrocellsSkipped);
    line("cells_visited", cellsVisited);
    line("voxel_reads", voxelReads);
    line("load_cell_calls", loadCellCalls);
    line("load_cells_calls", loadCellsCalls);
    line("root_iterations", rootIterations);
    line("degenerate_normals", degenerateNormals);
    line("samples", samples);
    line("surface_crossings", surfaceCrossings);
    return s;
}

}  // namespace vmdsm::render
