// Python values <-> JSON, so that a scene is given from Python as a dict with the names of the
// scene file (render/scene.h, docs/renderer.md) and read by the same parser: one vocabulary.
//
//   None -> null, bool, int (64-bit), float, str, dict with str keys -> object, list/tuple ->
//   array; a NumPy array or scalar goes through its tolist(), anything with __index__ or
//   __float__ as a number.
// Anything else is a TypeError naming the value's path ("scene.camera.eye[1]: expected a number,
// string, list or dict, got set"); an int beyond 64 bits or nesting deeper than 64 (a list that
// contains itself) is a ValueError.
//
// Threads: both need the GIL.
#pragma once

#include <string>

#include <nlohmann/json.hpp>
#include <pybind11/pybind11.h>

namespace vmdsm::python {

nlohmann::json toJson(pybind11::handle value, const std::string& path);
pybind11::object fromJson(const nlohmann::json& j);

}  // namespace vmdsm::python
