#include "python/errors.h"

#include <string_view>

namespace vmdsm::python {

namespace py = pybind11;

void registerErrors(py::module_& m) {
    // Leaked on purpose: the classes live as long as the interpreter, and a static py::object
    // would be destroyed after it at exit.
    static PyObject* error = nullptr;
    static PyObject* invalid = nullptr;
    error = PyErr_NewExceptionWithDoc(
        "vmdsm.Error",
        "An error of the vmdsm library (a file that cannot be read or written, a damaged "
        "dataset, a cluster that failed), with the library's message. `code` names the kind: "
        "'not found', 'corrupt', 'I/O error', ...",
        PyExc_RuntimeError, nullptr);
    if (!error) throw py::error_already_set();
    py::object bases = py::make_tuple(py::handle(error), py::handle(PyExc_ValueError));
    invalid = PyErr_NewExceptionWithDoc(
        "vmdsm.InvalidArgument",
        "The library refused a value the caller gave (a scene field, an isovalue outside the "
        "data range): both a vmdsm.Error and a ValueError.",
        bases.ptr(), nullptr);
    if (!invalid) throw py::error_already_set();
    m.add_object("Error", py::handle(error));
    m.add_object("InvalidArgument", py::handle(invalid));

    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const LibraryError& e) {
            PyObject* cls = e.invalidArgument() ? invalid : error;
            py::object exc = py::reinterpret_steal<py::object>(
                PyObject_CallOneArg(cls, utf8(e.what()).ptr()));
            if (!exc) return;  // the call set its own exception (MemoryError)
            const std::string_view code = errorCodeName(e.code());
            if (PyObject_SetAttrString(exc.ptr(), "code",
                                       py::str(code.data(), code.size()).ptr()) != 0)
                return;
            PyErr_SetObject(cls, exc.ptr());
        }
    });
}

}  // namespace vmdsm::python
