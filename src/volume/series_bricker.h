// brickSeries: bricks the timesteps of a time series (time_series.h) into one bricked dataset
// file per step and writes the manifest last (docs/formats.md, "Time series").
//
// Checks first, before anything is written: every step has step 0's dims, sample type and
// spacing (else an error naming both files), and the memory bound holds. Steps run in parallel
// when the bound allows: `k` steps at a time, each with memoryBytes / k, programBytes / k (the
// program is one) and threads / k, k the largest up to min(steps, threads) whose plans
// (brick_memory_plan.h) all fit; else one at a time with the whole bound.
//
// Files: step i is written as "<stem>.t<timestep>.vmdsm.part-<pid>" (through DatasetWriter's own
// temporary file), beside the manifest, where <stem> is the manifest's name without ".vmdsm"
// and the timestep has at least 4 digits. Only when every step has succeeded are they renamed to
// their final names and the manifest written (TimeSeries::writeManifest: temporary name, fsync,
// rename). On any error the remaining steps are not started, the running ones finish or fail,
// every .part file is removed and the error of the earliest failed step is returned; an
// existing manifest at the same path is left as it was. A signal that main turns into
// removeTemporaryFilesOnSignal (dataset_writer.h) removes the .part files as well.
//
// Threads: brickSeries runs on the calling thread and starts/joins its step threads. The
// progress callback is called from the step threads, one call at a time, with the bytes of every
// step together.
#pragma once

#include <string>
#include <vector>

#include "volume/bricker.h"
#include "volume/time_series.h"

namespace vmdsm::volume {

struct SeriesStepSource {
    ImportSource source;
    int timestep = 0;
};

struct SeriesBrickReport {
    std::vector<BrickReport> steps;  // in step order
    std::vector<std::string> files;  // the steps' final paths
    unsigned concurrent = 1;         // steps bricked at a time
    uint64_t planBytes = 0;          // the memory plans of `concurrent` steps together
    double seconds = 0;
};

// The final file name of a step: "<dir>/<stem>.t0030.vmdsm".
std::string seriesStepPath(const std::string& manifestPath, int timestep, int lastTimestep);

Result<SeriesBrickReport> brickSeries(const std::vector<SeriesStepSource>& steps,
                                      const std::string& manifestPath,
                                      const BrickerOptions& options);

}  // namespace vmdsm::volume
