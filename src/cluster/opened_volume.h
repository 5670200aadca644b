// OpenedVolume: everything one rank of a run (runCluster, cluster_run.h) knows about the volume
// before any brick is read: its layout, spacing and value range, the macrocell parameters, the
// grid when a dataset file carries one, and the brick source the DSM fills from. A procedural
// volume has no grid until the workers' partial levels are merged (finishGrid).
//
// A time series (a manifest of one bricked file per timestep, volume/time_series.h) opens as its
// starting step's file; switching to another step (loadSeriesStep, then installSeriesStep) swaps
// the brick source for the new step's file and the grid for the one stored in it: no voxel is
// re-scanned.
//
// Ownership: an OpenedVolume owns its brick source and grid; a VolumeView made by viewOf()
// points into the grid, so it is valid until the next finishGrid() or the volume's end.
// Threads: one owner at a time (the run's main thread); nothing here is shared.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "cluster/cluster_run.h"
#include "render/frame_spec.h"
#include "vmdsm/brick_source.h"
#include "vmdsm/volume_store.h"
#include "volume/brick_layout.h"
#include "volume/macrocell_grid.h"
#include "volume/result.h"
#include "volume/time_series.h"

namespace vmdsm::cluster {

struct OpenedVolume {
    std::optional<volume::BrickLayout> layoutOpt;
    const volume::BrickLayout& layout() const { return *layoutOpt; }
    std::array<double, 3> spacing{1, 1, 1};
    std::optional<volume::WorldTransform> indexToWorld;  // the header's; none: spacing only
    double valueMin = 0, valueMax = 255;
    double defaultIso = 128;
    int timestep = 0;
    volume::MacrocellParams mc{};
    std::optional<volume::MacrocellGrid> grid;  // from the file; procedural: assembled later
    std::unique_ptr<dsm::BrickSource> source;
    // A time series' manifest (the volume is then its step `timestep`'s file); null otherwise.
    std::shared_ptr<const volume::TimeSeries> series;
    // Switches every rank to another timestep (procedural volumes and time series:
    // timestep_change.h); empty for a dataset file (one timestep). Set by the run that knows how
    // (local or supervisor).
    std::function<Status(int timestep)> switchTimestep;
};

// One step of a time series, opened: its file's brick source, header and stored macrocells.
struct SeriesStepData {
    int timestep = 0;
    std::unique_ptr<dsm::FileBrickSource> source;
    volume::VolumeHeader header;
    volume::MacrocellGrid grid;
};
// Opens the step `v.series` shows for `timestep` (TimeSeries::stepAtOrBefore); checks that its
// layout is v's. Any thread; touches nothing of v.
Result<SeriesStepData> loadSeriesStep(const OpenedVolume& v, int timestep);
// Makes `step` v's volume: its grid, value range and timestep, and (when `store` is given) its
// source, after VolumeStore::reload from it (between frames only; volume_store.h). v's old source
// is released after the reload.
Status installSeriesStep(OpenedVolume& v, SeriesStepData step, dsm::VolumeStore* store);

// Opens a bricked dataset file's description and brick source, or a procedural volume's.
Result<OpenedVolume> openVolume(const VolumeSource& v);

// The renderer's view of `v` (its grid must be there).
render::VolumeView viewOf(const OpenedVolume& v);

// The finest macrocell level over the bricks `rank` owns, read through the store (owned bricks
// are always present: no fault, no fetch).
std::vector<volume::MinMax> partialLevel(const OpenedVolume& v, const dsm::VolumeStore& store,
                                         int rank);

// Builds v's grid from a complete finest level; the value range becomes the grid root's.
Status finishGrid(OpenedVolume& v, std::vector<volume::MinMax> level0);

}  // namespace vmdsm::cluster
