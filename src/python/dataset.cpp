#include "python/dataset.h"

#include <unistd.h>

#include "app/dataset_input.h"
#include "python/errors.h"
#include "python/json_convert.h"
#include "viewer/frame_source.h"
#include "volume/procedural.h"

namespace vmdsm::python {

namespace py = pybind11;

namespace {

py::tuple dims3(const volume::Dims3& d) { return py::make_tuple(d[0], d[1], d[2]); }

}  // namespace

Dataset Dataset::open(const std::string& path) {
    Result<volume::BrickedVolume> opened = fail("not opened");
    {
        py::gil_scoped_release unlocked;
        if (Status st = app::checkBrickedDataset(path); !st) {
            opened = st.error();
        } else {
            opened = volume::BrickedVolume::open(path);
        }
    }
    Dataset d;
    d.path_ = path;
    d.vol_ = std::make_shared<const volume::BrickedVolume>(unwrap(std::move(opened)));
    return d;
}

std::shared_ptr<const volume::BrickedVolume> Dataset::volume() const {
    if (!vol_) raise(fail(path_, ": the dataset is closed"));
    return vol_;
}

py::dict Dataset::info() const {
    auto v = volume();
    const volume::VolumeHeader& h = v->header();
    const volume::BrickLayout& l = v->layout();
    py::dict d;
    d["path"] = utf8(path_);
    d["dims"] = dims3(h.dims);
    d["voxel_type"] = std::string(volume::voxelTypeName(h.voxelType));
    d["spacing"] = py::make_tuple(h.spacing[0], h.spacing[1], h.spacing[2]);
    d["value_range"] = py::make_tuple(h.valueMin, h.valueMax);
    d["brick_levels"] = py::make_tuple(h.shape.n, h.shape.m, h.shape.o);
    d["brick_edge"] = l.brickEdge();
    d["bricks"] = dims3(l.bricksPerAxis());
    d["num_bricks"] = l.numBricks();
    d["bytes_per_brick"] = l.bytesPerBrick();
    d["padded_dims"] = dims3(l.paddedDims());
    d["data_bytes"] = h.dataBytes;
    d["file_bytes"] = h.fileBytes;
    py::list levels;
    for (const volume::Dims3& lv : h.macrocellLevels) levels.append(dims3(lv));
    d["macrocells"] = py::dict(py::arg("cells_per_macrocell") = h.macrocell.cellsPerMacrocell,
                               py::arg("group") = h.macrocell.group,
                               py::arg("levels") = levels);
    // A dataset file holds one timestep; a procedural one records which it was generated at
    // (sessions over --gen rm switch between 0 and kMaxTimestep).
    d["timesteps"] = 1;
    py::object timestep = py::none();
    if (h.provenance.is_object() && h.provenance.contains("kind") && h.provenance["kind"] == "rm" &&
        h.provenance.contains("timestep") && h.provenance["timestep"].is_number_integer())
        timestep = py::int_(h.provenance["timestep"].get<int64_t>());
    d["timestep"] = timestep;
    d["provenance"] = fromJson(h.provenance);
    d["header"] = fromJson(h.toJson());
    return d;
}

double Dataset::defaultIsovalue() {
    if (otsu_) return *otsu_;
    auto v = volume();
    double iso = 0;
    {
        py::gil_scoped_release unlocked;
        iso = viewer::otsuThreshold(viewer::computeHistogram(*v));
    }
    otsu_ = iso;  // with the GIL again: two threads may both compute it, never write at once
    return iso;
}

double Dataset::voxel(int64_t x, int64_t y, int64_t z) const {
    auto v = volume();
    const volume::Dims3& d = v->header().dims;
    const int64_t c[3] = {x, y, z};
    const char* names[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a)
        if (c[a] < 0 || uint64_t(c[a]) >= d[size_t(a)])
            raiseValue(std::string(names[a]) + ": " + std::to_string(c[a]) + " is outside 0.." +
                       std::to_string(d[size_t(a)] - 1));
    return v->voxel(uint64_t(x), uint64_t(y), uint64_t(z));
}

py::array Dataset::read(int64_t x0, int64_t x1, int64_t y0, int64_t y1, int64_t z0,
                        int64_t z1) const {
    auto v = volume();
    const volume::Dims3& d = v->header().dims;
    const int64_t lo[3] = {x0, y0, z0}, hi[3] = {x1, y1, z1};
    const char* names[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a)
        if (lo[a] < 0 || hi[a] > int64_t(d[size_t(a)]) || lo[a] >= hi[a])
            raiseValue(std::string(names[a]) + ": [" + std::to_string(lo[a]) + ", " +
                       std::to_string(hi[a]) + ") is not a non-empty range within 0.." +
                       std::to_string(d[size_t(a)]));
    const volume::BrickLayout& l = v->layout();
    const uint64_t nx = uint64_t(x1 - x0), ny = uint64_t(y1 - y0), nz = uint64_t(z1 - z0);
    const uint64_t bytes = nx * ny * nz * l.voxelBytes();
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
    const uint64_t memory = pages > 0 && page > 0 ? uint64_t(pages) * uint64_t(page) : 0;
    if (memory > 0 && bytes > memory / 2)
        raiseInvalid(fail("read: ", nx, " x ", ny, " x ", nz, " voxels are ", bytes,
                          " bytes, more than half of this machine's memory"));
    const std::string dtype(volume::voxelTypeName(l.voxelType()));
    py::array out(py::dtype(dtype), {py::ssize_t(nz), py::ssize_t(ny), py::ssize_t(nx)});
    auto* dst = static_cast<uint8_t*>(out.mutable_data());
    {
        py::gil_scoped_release unlocked;
        volume::dispatchVoxel(l.voxelType(), [&](auto tag) {
            using T = decltype(tag);
            const T* src = reinterpret_cast<const T*>(v->data());
            T* o = reinterpret_cast<T*>(dst);
            const uint64_t *tx = l.tableX(), *ty = l.tableY(), *tz = l.tableZ();
            for (uint64_t z = uint64_t(z0); z < uint64_t(z1); ++z)
                for (uint64_t y = uint64_t(y0); y < uint64_t(y1); ++y) {
                    const uint64_t base = ty[y] + tz[z];
                    for (uint64_t x = uint64_t(x0); x < uint64_t(x1); ++x) *o++ = src[base + tx[x]];
                }
            return 0;
        });
    }
    return out;
}

void bindDataset(py::module_& m) {
    py::class_<Dataset>(m, "Dataset",
                        "A bricked dataset opened read-only (vmdsm.open). Its file stays mapped "
                        "until close() or until the last reference (and the last render on it) "
                        "is gone.")
        .def_static("open", &Dataset::open, py::arg("path"))
        .def_property_readonly("path", &Dataset::path)
        .def_property_readonly("closed", &Dataset::closed)
        .def("info", &Dataset::info,
             "Everything the header says, as a dict (the same as vmdsm info; 'header' is the "
             "raw JSON header of vmdsm info --json)")
        .def("default_isovalue", &Dataset::defaultIsovalue,
             "Otsu's threshold of the value histogram: the isovalue vmdsm render and the viewer "
             "start from")
        .def("voxel", &Dataset::voxel, py::arg("x"), py::arg("y"), py::arg("z"),
             "The value of one voxel")
        .def("read", &Dataset::read, py::arg("x0"), py::arg("x1"), py::arg("y0"), py::arg("y1"),
             py::arg("z0"), py::arg("z1"), "The voxels of a box as an array indexed [z, y, x]")
        .def("close", &Dataset::close);
}

}  // namespace vmdsm::python
