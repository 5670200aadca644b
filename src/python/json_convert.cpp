#include "python/json_convert.h"

#include "python/errors.h"

namespace vmdsm::python {

namespace py = pybind11;

namespace {

constexpr int kMaxDepth = 64;

nlohmann::json convert(py::handle v, const std::string& path, int depth) {
    if (depth > kMaxDepth)
        raiseValue(path + ": nested deeper than " + std::to_string(kMaxDepth) +
                   " levels (does it contain itself?)");
    if (v.is_none()) return nullptr;
    if (PyBool_Check(v.ptr())) return v.ptr() == Py_True;
    if (PyLong_Check(v.ptr())) {
        int overflow = 0;
        const long long x = PyLong_AsLongLongAndOverflow(v.ptr(), &overflow);
        if (overflow == 0) {
            if (x == -1 && PyErr_Occurred()) throw py::error_already_set();
            return int64_t(x);
        }
        if (overflow > 0) {
            const unsigned long long u = PyLong_AsUnsignedLongLong(v.ptr());
            if (!PyErr_Occurred()) return uint64_t(u);
            PyErr_Clear();
        }
        raiseValue(path + ": " + std::string(py::str(v)) + " does not fit in 64 bits");
    }
    if (PyFloat_Check(v.ptr())) return PyFloat_AsDouble(v.ptr());
    if (PyUnicode_Check(v.ptr())) return v.cast<std::string>();
    if (PyDict_Check(v.ptr())) {
        nlohmann::json o = nlohmann::json::object();
        for (auto item : py::reinterpret_borrow<py::dict>(v)) {
            if (!PyUnicode_Check(item.first.ptr()))
                raiseType(path + ": keys must be str, got " +
                          std::string(py::str(py::type::handle_of(item.first).attr("__name__"))) +
                          " " + std::string(py::repr(item.first)));
            const std::string key = item.first.cast<std::string>();
            o[key] = convert(item.second, path.empty() ? key : path + "." + key, depth + 1);
        }
        return o;
    }
    if (PyList_Check(v.ptr()) || PyTuple_Check(v.ptr())) {
        nlohmann::json a = nlohmann::json::array();
        size_t i = 0;
        for (py::handle item : v) {
            a.push_back(convert(item, path + "[" + std::to_string(i) + "]", depth + 1));
            ++i;
        }
        return a;
    }
    // NumPy arrays and scalars (np.float32(1.5), np.array([1, 2, 3])).
    if (py::hasattr(v, "tolist") && py::hasattr(v, "dtype"))
        return convert(v.attr("tolist")(), path, depth + 1);
    if (py::hasattr(v, "__index__")) return convert(py::reinterpret_steal<py::object>(
                                                        PyNumber_Index(v.ptr())),
                                                    path, depth + 1);
    if (py::hasattr(v, "__float__")) {
        const double d = PyFloat_AsDouble(v.ptr());
        if (d == -1.0 && PyErr_Occurred()) throw py::error_already_set();
        return d;
    }
    raiseType(path + ": expected a number, string, bool, None, list or dict, got " +
              std::string(py::str(py::type::handle_of(v).attr("__name__"))));
}

}  // namespace

nlohmann::json toJson(py::handle value, const std::string& path) {
    return convert(value, path, 0);
}

py::object fromJson(const nlohmann::json& j) {
    switch (j.type()) {
        case nlohmann::json::value_t::null: return py::none();
        case nlohmann::json::value_t::boolean: return py::bool_(j.get<bool>());
        case nlohmann::json::value_t::number_integer: return py::int_(j.get<int64_t>());
        case nlohmann::json::value_t::number_unsigned: return py::int_(j.get<uint64_t>());
        case nlohmann::json::value_t::number_float: return py::float_(j.get<double>());
        case nlohmann::json::value_t::string: return utf8(j.get_ref<const std::string&>());
        case nlohmann::json::value_t::array: {
            py::list l;
            for (const auto& e : j) l.append(fromJson(e));
            return l;
        }
        case nlohmann::json::value_t::object: {
            py::dict d;
            for (auto it = j.begin(); it != j.end(); ++it) d[utf8(it.key())] = fromJson(it.value());
            return d;
        }
        case nlohmann::json::value_t::binary:
        case nlohmann::json::value_t::discarded: break;
    }
    return py::none();
}

}  // namespace vmdsm::python
