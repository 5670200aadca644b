// Byte counts for people: "512 B", "1.5 MiB", and back ("256M" -> 268435456). Binary units
// throughout (KiB = 1024 B), as the --memory and --cache-bytes flags and the logs use them.
//
// Thread safety: pure functions.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "base/result.h"

namespace vmdsm::base {

// The largest unit up to TiB that keeps the number at least 1, with `decimals` digits after the
// point; bytes themselves never get decimals: formatBytes(1536) == "1.5 KiB",
// formatBytes(1536, 2) == "1.50 KiB", formatBytes(100) == "100 B".
std::string formatBytes(double bytes, int decimals = 1);

// As formatBytes with two decimals, except that whole numbers of a unit print without any:
// "32 KiB", "256 MiB", "1.50 GiB". For echoing a configured size back as the user would write it.
std::string formatBytesExact(uint64_t bytes);

// Always in MiB: formatMiB(3 << 19) == "1.5 MiB". For columns that compare sizes.
std::string formatMiB(uint64_t bytes, int decimals = 1);

// "4096", "32k", "256M", "1.5GiB", "2 gb": a number, optional spaces, an optional unit letter
// (k, m, g, t; any case) and an optional "b"/"ib". Negative, non-finite or over 2^64 is an error
// with code kInvalidArgument; zero is allowed (callers that need a positive size check).
Result<uint64_t> parseBytes(std::string_view text);

}  // namespace vmdsm::base
