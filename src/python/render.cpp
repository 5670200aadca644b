#include "python/render.h"

#include <unistd.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <thread>
#include <vector>

#include <pybind11/numpy.h>

#include "base/format.h"
#include "cluster/render_instances.h"
#include "python/dataset.h"
#include "python/errors.h"
#include "python/json_convert.h"
#include "render/image_io.h"
#include "render/scene.h"
#include "render/view_json.h"

namespace vmdsm::python {

namespace py = pybind11;

namespace {

// The bytes one pixel costs here: the framebuffer's Pixel and the arrays handed back (rgb,
// rgb_float, depth, normals, mask, surface, value).
constexpr uint64_t kBytesPerPixel = sizeof(render::Pixel) + 3 + 12 + 4 + 12 + 1 + 4 + 4;

uint64_t physicalMemory() {
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
    return pages > 0 && page > 0 ? uint64_t(pages) * uint64_t(page) : 0;
}

// The scene as rendered: the caller's fields with the camera, surfaces, image and effects
// replaced by what the frame used (the camera filled in from the data, the Otsu isovalue), so
// that passing it back renders the same frame.
py::dict resolvedScene(const nlohmann::json& given, const render::Scene& scene,
                       const render::FrameSpec& f) {
    nlohmann::json j = given;
    j["dataset"] = scene.dataset;
    j["mode"] = f.mode == render::Mode::kMip ? "mip" : f.mode == render::Mode::kDvr ? "dvr" : "isosurface";
    j.erase("isovalue");
    j.erase("surfaces");
    if (f.mode == render::Mode::kIsosurface) {
        nlohmann::json s = nlohmann::json::array();
        for (const render::Surface& sf : f.surfaces)
            s.push_back({{"isovalue", sf.isovalue},
                         {"color", {sf.color.x, sf.color.y, sf.color.z}},
                         {"opacity", sf.opacity}});
        j["surfaces"] = s;
    }
    j["camera"] = render::cameraToJson(f.camera);
    j["image"] = {{"width", f.width}, {"height", f.height}, {"tile", f.tileSize}};
    j["effects"] = render::effectsToJson(f.effects);
    return fromJson(j);
}

py::dict countersDict(const render::RenderCounters& c) {
    py::dict d;
    d["primary_rays"] = c.primaryRays;
    d["shadow_rays"] = c.shadowRays;
    d["hits"] = c.hits;
    d["macrocells_visited"] = c.macrocellsVisited;
    d["macrocells_skipped"] = c.macrocellsSkipped;
    d["cells_visited"] = c.cellsVisited;
    d["voxel_reads"] = c.voxelReads;
    d["load_cell_calls"] = c.loadCellCalls;
    d["load_cells_calls"] = c.loadCellsCalls;
    d["root_iterations"] = c.rootIterations;
    d["degenerate_normals"] = c.degenerateNormals;
    d["samples"] = c.samples;
    d["surface_crossings"] = c.surfaceCrossings;
    return d;
}

py::dict renderScene(const py::dict& sceneDict, Dataset* dataset, int threadsArg) {
    if (threadsArg < 0 || threadsArg > 256)
        raiseValue("threads: " + std::to_string(threadsArg) + " is outside 1..256");
    nlohmann::json j = toJson(sceneDict, "");
    // As `vmdsm render` (app/cmd_render.cpp): a scene that gives no isovalue gets a stand-in
    // here, which the data's Otsu threshold replaces once the dataset is open.
    const bool isoMissing = !j.contains("isovalue") && !j.contains("surfaces");
    if (isoMissing) j["isovalue"] = 0.0;
    auto parsed = render::parseScene(j, "");
    if (!parsed) raiseInvalid(parsed.error());
    render::Scene scene = std::move(*parsed);
    if (isoMissing) j.erase("isovalue");

    std::optional<Dataset> own;
    if (!dataset) {
        if (scene.dataset.empty())
            raiseValue("dataset: missing (pass dataset=, or give \"dataset\" in the scene)");
        own = Dataset::open(scene.dataset);
        dataset = &*own;
    }
    scene.dataset = dataset->path();
    std::shared_ptr<const volume::BrickedVolume> vol = dataset->volume();
    if (isoMissing && scene.frame.mode == render::Mode::kIsosurface) {
        scene.frame.surfaces[0].isovalue = dataset->defaultIsovalue();
        scene.isoFields = {"isovalue (Otsu threshold of the data)"};
    }
    if (Status st = render::bindScene(scene, vol->header()); !st) raiseInvalid(st.error());

    render::VolumeView view;
    view.grid = &vol->macrocells();
    view.spacing = vol->header().spacing;
    view.indexToWorld = vol->header().indexToWorld;
    view.brickEdge = vol->layout().brickEdge();
    view.valueMin = vol->header().valueMin;
    view.valueMax = vol->header().valueMax;
    auto ctx = render::FrameContext::create(scene.frame, view);
    if (!ctx) raiseInvalid(scene.error(ctx.message()));
    const render::FrameSpec& f = ctx->spec();

    const uint64_t pixels = uint64_t(f.width) * uint64_t(f.height);
    const uint64_t memory = physicalMemory();
    if (memory > 0 && pixels * kBytesPerPixel > memory / 2)
        raiseInvalid(scene.error("image: " + std::to_string(f.width) + " x " +
                                 std::to_string(f.height) + " pixels need " +
                                 base::formatBytes(double(pixels * kBytesPerPixel)) +
                                 ", more than half of this machine's " +
                                 base::formatBytes(double(memory))));
    const unsigned threads =
        threadsArg > 0 ? unsigned(threadsArg)
                       : std::max(1u, std::min(8u, std::thread::hardware_concurrency()));

    const py::ssize_t h = f.height, w = f.width;
    py::array_t<uint8_t> rgb({h, w, py::ssize_t(3)});
    py::array_t<float> rgbFloat({h, w, py::ssize_t(3)});
    py::array_t<float> depth({h, w});
    py::array_t<float> normals({h, w, py::ssize_t(3)});
    py::array_t<bool> mask({h, w});
    py::array_t<int32_t> surface({h, w});
    py::array_t<float> value({h, w});
    uint8_t* rgbOut = rgb.mutable_data();
    float* rgbFloatOut = rgbFloat.mutable_data();
    float* depthOut = depth.mutable_data();
    float* normalOut = normals.mutable_data();
    bool* maskOut = mask.mutable_data();
    int32_t* surfaceOut = surface.mutable_data();
    float* valueOut = value.mutable_data();

    Result<render::FrameStats> stats = fail("not rendered");
    bool converted = true;
    {
        py::gil_scoped_release unlocked;
        render::RenderThreadPool pool("py-render");
        if (Status st = pool.start(threads); !st) {
            stats = st.error();
        } else {
            render::Framebuffer fb(f.width, f.height);
            stats = volume::dispatchVoxel(vol->layout().voxelType(), [&](auto tag) {
                using T = decltype(tag);
                return render::renderFrame<volume::PointerAccess<T>>(
                    pool, *ctx,
                    [&](unsigned) { return volume::PointerAccess<T>(vol->layout(), vol->data()); },
                    fb);
            });
            pool.stop();
            if (stats) {
                // The colour goes through OpenImageIO's float -> uint8 conversion, the one
                // writeImage's PNG goes through (render/image_io.cpp), non-finite values as 0.
                // Row by row, so the count stays an int whatever the image size.
                std::vector<float> staged(size_t(f.width) * 3);
                size_t i = 0;
                for (int y = 0; y < f.height && converted; ++y) {
                    for (int x = 0; x < f.width; ++x, ++i) {
                        const render::Pixel& p = fb.at(x, y);
                        for (int c = 0; c < 3; ++c) {
                            const float v = std::isfinite(p.rgb[c]) ? p.rgb[c] : 0.0f;
                            staged[size_t(x) * 3 + size_t(c)] = v;
                            rgbFloatOut[i * 3 + size_t(c)] = v;
                        }
                        const bool hit = p.hit();
                        depthOut[i] = hit ? float(p.depth) : 0.0f;
                        for (int c = 0; c < 3; ++c)
                            normalOut[i * 3 + size_t(c)] = hit ? p.normal[c] : 0.0f;
                        maskOut[i] = hit;
                        surfaceOut[i] = p.surface;
                        valueOut[i] = p.value;
                    }
                    converted = OIIO::convert_pixel_values(
                        OIIO::TypeDesc::FLOAT, staged.data(), OIIO::TypeDesc::UINT8,
                        rgbOut + size_t(y) * size_t(f.width) * 3, f.width * 3);
                }
            }
        }
    }
    if (!stats) raise(stats.error());
    if (!converted) raise(fail("rgb: the colour conversion failed: ", OIIO::geterror()));

    py::dict out;
    out["rgb"] = rgb;
    out["rgb_float"] = rgbFloat;
    out["depth"] = depth;
    out["normals"] = normals;
    out["mask"] = mask;
    out["surface"] = surface;
    out["value"] = value;
    out["seconds"] = stats->seconds;
    out["cpu_seconds"] = stats->cpuSeconds;
    out["threads"] = threads;
    out["tiles"] = stats->tiles;
    out["counters"] = countersDict(stats->counters);
    out["scene"] = resolvedScene(j, scene, f);
    return out;
}

// Frame.save(): the frame's arrays back into a Framebuffer and through writeImage, so the file
// is the one `vmdsm render` writes (PNG, EXR, and with `aux` EXR's Z, N and mask channels).
void writeFrame(const std::string& path,
                const py::array_t<float, py::array::c_style | py::array::forcecast>& rgb,
                const py::array_t<float, py::array::c_style | py::array::forcecast>& depth,
                const py::array_t<float, py::array::c_style | py::array::forcecast>& normals,
                const py::array_t<int32_t, py::array::c_style | py::array::forcecast>& surface,
                bool aux) {
    if (rgb.ndim() != 3 || rgb.shape(2) != 3)
        raiseValue("rgb_float: expected shape (height, width, 3)");
    const py::ssize_t h = rgb.shape(0), w = rgb.shape(1);
    if (h < 1 || w < 1 || h > 65536 || w > 65536) raiseValue("rgb_float: an empty or huge image");
    if (depth.ndim() != 2 || depth.shape(0) != h || depth.shape(1) != w)
        raiseValue("depth: expected shape (height, width) as rgb_float's");
    if (normals.ndim() != 3 || normals.shape(0) != h || normals.shape(1) != w ||
        normals.shape(2) != 3)
        raiseValue("normals: expected shape (height, width, 3) as rgb_float's");
    if (surface.ndim() != 2 || surface.shape(0) != h || surface.shape(1) != w)
        raiseValue("surface: expected shape (height, width) as rgb_float's");
    const float *c = rgb.data(), *d = depth.data(), *n = normals.data();
    const int32_t* s = surface.data();
    Status st;
    {
        py::gil_scoped_release unlocked;
        render::Framebuffer fb(static_cast<int>(w), static_cast<int>(h));
        size_t i = 0;
        for (render::Pixel& p : fb.pixels()) {
            for (int k = 0; k < 3; ++k) {
                p.rgb[k] = c[i * 3 + size_t(k)];
                p.normal[k] = n[i * 3 + size_t(k)];
            }
            p.depth = d[i];
            p.surface = s[i];
            ++i;
        }
        st = render::writeImage(fb, path, {.aux = aux});
    }
    check(st);
}

// An image file (PNG, EXR, ...) through OpenImageIO as {channel name: (H, W) float32}.
py::dict readFrame(const std::string& path) {
    Result<render::Image> img = fail("not read");
    {
        py::gil_scoped_release unlocked;
        img = render::readImage(path);
    }
    if (!img) raise(img.error());
    py::dict out;
    const py::ssize_t h = img->height, w = img->width;
    for (int c = 0; c < img->channels; ++c) {
        py::array_t<float> a({h, w});
        float* dst = a.mutable_data();
        for (py::ssize_t i = 0; i < h * w; ++i)
            dst[i] = img->data[size_t(i) * size_t(img->channels) + size_t(c)];
        const std::string name = c < int(img->channelNames.size()) ? img->channelNames[size_t(c)]
                                                                   : "channel" + std::to_string(c);
        out[utf8(name)] = a;
    }
    return out;
}

}  // namespace

void bindRender(py::module_& m) {
    m.def("read_image", &readFrame, py::arg("path"),
          "An image file's channels as {name: (H, W) float32 array} (OpenImageIO)");
    m.def("write_frame", &writeFrame, py::arg("path"), py::arg("rgb_float"), py::arg("depth"),
          py::arg("normals"), py::arg("surface"), py::arg("aux"),
          "Writes a frame's arrays as `vmdsm render` writes its image (PNG or EXR)");
    m.def("render", &renderScene, py::arg("scene"), py::arg("dataset").none(true),
          py::arg("threads") = 0,
          "Renders one frame of `scene` (a dict of scene-file fields) over `dataset` (else the "
          "scene's \"dataset\"); returns a dict of NumPy arrays and statistics. The GIL is "
          "released while it renders.");
}

}  // namespace vmdsm::python
