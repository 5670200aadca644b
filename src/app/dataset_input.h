// What a file named on the command line is, before a subcommand opens it: a bricked dataset (it
// starts with the .vmdsm magic), a scene file (JSON), or neither. A scan in an importer's format
// (NRRD, NIfTI, raw, ...) given where a bricked dataset is wanted gets an error that says what to
// do: "run vmdsm brick first", with the command.
//
// Pure functions over the file system; any thread.
#pragma once

#include <string>

#include "base/result.h"

namespace vmdsm::app {

enum class InputKind {
    kDataset,  // the bricked-dataset magic
    kSeries,   // a time series' manifest (volume/time_series.h)
    kScene,    // a name ending in .json, or a file whose first non-blank byte is '{'
    kOther,    // a file that is neither (a scan to brick, a truncated file, ...)
    kMissing,  // no such file (or it cannot be read)
};

InputKind classifyInput(const std::string& path);

// Ok when `path` is a bricked dataset; else an error naming the path: it cannot be read, or it
// is not a bricked dataset, with the hint "run vmdsm brick first: vmdsm brick PATH -o NAME.vmdsm".
Status checkBrickedDataset(const std::string& path);

// The bricked dataset file to read for `timestep`: a time series' step file (the last step at
// or before it, else the first; the manifest and every step checked), or `path` itself.
Result<std::string> datasetFileFor(const std::string& path, int timestep);

}  // namespace vmdsm::app
