// Images written by the `vmdsm` program, read back for exact comparison in the cluster tests
// (EXR: float RGB, so equal data means bit-identical frames).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <filesystem>
#include <vector>

#include "render/image_io.h"

namespace vmdsm::testing {

// The image at `p`; a failed read is a test failure naming the file, and gives an empty image.
inline render::Image readImageOrFail(const std::filesystem::path& p) {
    auto img = render::readImage(p.string());
    EXPECT_TRUE(img) << p << ": " << img.message();
    return img ? std::move(*img) : render::Image{};
}

// Every image in `dir`, in file-name order (frame_0000, frame_0001, ...).
inline std::vector<render::Image> readFrames(const std::filesystem::path& dir) {
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(dir)) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    std::vector<render::Image> out;
    for (const auto& f : files) {
        auto img = render::readImage(f.string());
        EXPECT_TRUE(img) << f << ": " << img.message();
        if (img) out.push_back(std::move(*img));
    }
    return out;
}

// Channel values above 0.2: a frame that shows a surface has many.
inline size_t litValues(const render::Image& img) {
    return size_t(std::count_if(img.data.begin(), img.data.end(), [](float v) { return v > 0.2f; }));
}

}  // namespace vmdsm::testing
