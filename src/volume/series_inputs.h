// The inputs of a time series on `vmdsm brick`'s command line (docs/formats.md, "Time series"):
//   a list         vmdsm brick a.nrrd b.nrrd c.nrrd -o sim.vmdsm        timesteps 0, 1, 2
//   a glob         vmdsm brick 'sim_*.nrrd' -o sim.vmdsm                matches in natural order
//                  (digit runs by value: sim_2 before sim_10), timesteps 0, 1, ...
//   a pattern      vmdsm brick sim_%04d.nrrd --timesteps 0:270:10 -o sim.vmdsm
//                  one printf conversion %d / %0Nd / %Nd ("%%" is a literal %); the range is
//                  FIRST:LAST[:STEP] with LAST included, and names the timesteps
// A list or glob with --timesteps takes its timesteps from the range (as many as inputs).
// Every error names the argument and the reason: a pattern file or listed file that does not
// exist (with its timestep), a glob that matches nothing, a range that is malformed or does not
// match the number of inputs. Nothing here opens a file's contents.
//
// Pure functions of the file system; any thread.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "volume/result.h"

namespace vmdsm::volume {

struct SeriesInput {
    std::string path;
    int timestep = 0;
};

// "FIRST:LAST[:STEP]" or "T": the timesteps, LAST included; non-negative, STEP ≥ 1, at most
// 100000 of them.
Result<std::vector<int>> parseTimesteps(std::string_view spec);

// The printf pattern `pattern` with `t` substituted; fails when it holds no conversion, more
// than one, or one other than d.
Result<std::string> expandPattern(const std::string& pattern, int t);
bool isPattern(const std::string& arg);  // holds a '%' conversion other than "%%"

// The series the arguments describe, in argument (or glob) order; an empty vector when they are
// one ordinary input, not a pattern or glob (a 4-D file may still be a series: the caller's
// business, --timesteps included).
Result<std::vector<SeriesInput>> expandSeriesInputs(const std::vector<std::string>& args,
                                                    const std::string& timesteps);

// Natural order of names: digit runs compare by value, else byte order.
bool naturalLess(const std::string& a, const std::string& b);

}  // namespace vmdsm::volume
