// Dataset: a bricked dataset opened from Python (vmdsm.open), the mapped BrickedVolume and what
// is derived from it once (the Otsu isovalue `vmdsm render` and the viewer start from).
//
// Ownership: the volume is held by a shared_ptr that every render on it copies before it lets go
// of the GIL, so close() (or the last reference going) while another Python thread renders on
// it is safe: the mapping is unmapped when the last of them is done.
//
// Threads: every method is called with the GIL held (pybind11's dispatcher); the GIL serialises
// them. The volume itself is only read, from any thread.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "volume/bricked_volume.h"

namespace vmdsm::python {

class Dataset {
public:
    // Raises vmdsm.Error naming the path (a file that is not a bricked dataset gets the hint
    // "run vmdsm brick first"). Releases the GIL while the file is opened.
    static Dataset open(const std::string& path);

    const std::string& path() const { return path_; }
    bool closed() const { return !vol_; }
    // Raises vmdsm.Error when closed.
    std::shared_ptr<const volume::BrickedVolume> volume() const;
    // The info of docs/python.md ("Dataset"): dims, voxel_type, spacing, value_range, bricks,
    // macrocells, timesteps, provenance, header, ...
    pybind11::dict info() const;
    // Otsu's threshold of the value histogram (computed on first use, GIL released).
    double defaultIsovalue();
    // The value of voxel (x, y, z); ValueError outside the dims.
    double voxel(int64_t x, int64_t y, int64_t z) const;
    // The voxels of the box [x0, x1) x [y0, y1) x [z0, z1) as a NumPy array of the voxel type,
    // indexed [z, y, x] (the file order of a raw volume), copied out of the bricks with the GIL
    // released. ValueError for a box outside the dims or empty; vmdsm.InvalidArgument for one
    // larger than half this machine's memory.
    pybind11::array read(int64_t x0, int64_t x1, int64_t y0, int64_t y1, int64_t z0,
                         int64_t z1) const;
    void close() { vol_.reset(); }

private:
    std::string path_;
    std::shared_ptr<const volume::BrickedVolume> vol_;
    std::optional<double> otsu_;
};

void bindDataset(pybind11::module_& m);

}  // namespace vmdsm::python
