// Value scaling for importers: turns an ImportSource whose file holds raw values into one that
// delivers slope · value + intercept (NIfTI scl_slope/scl_inter), so the bricked dataset stores
// the values the format means and not the bytes it keeps.
//
// The delivered type: for integer samples with an integral slope and intercept, the narrowest of
// uint8, uint16, int16 that holds the whole range of the sample type after scaling, else int32
// (stored as float32 when exact, as int32 samples always are); otherwise float64, computed in
// double and rounded once to float32 by the bricker (which refuses values beyond float32's range
// and NaN/Inf as for any float input). The decoder reads the original description through a
// VoxelStream (so truncation, gzip CRCs and trailing data are found as before) one 1 MiB chunk at
// a time.
//
// Pure function; the decoder it installs is a copyable factory like every other.
#pragma once

#include <string>

#include "volume/importers/import_source.h"

namespace vmdsm::volume {

// `s` must be a validated description without a decoder; slope finite and non-zero, intercept
// finite. Sets s.valueScale, the sample type, byte order and decoder, and adds a note.
Status applyValueScale(ImportSource& s, double slope, double intercept, const std::string& from);

}  // namespace vmdsm::volume
