// How the library's errors reach Python (docs/python.md, "Errors"):
//   vmdsm.Error (RuntimeError)               a Result/Status error of the library (a file that
//                                            cannot be read, a full disk, ...), the same message;
//                                            its `code` attribute is the ErrorCode's name
//   vmdsm.InvalidArgument (Error, ValueError) an error about the caller's input: a scene field,
//                                            an isovalue outside the data, ErrorCode
//                                            kInvalidArgument
//   TypeError / ValueError                   an argument of the wrong type or value, checked here
//                                            before the library sees it; the message names it
// Every binding throws these as C++ exceptions (pybind11 turns them into the Python ones), so
// nothing returns to the interpreter half done, and nothing aborts it.
//
// Threads: the throw helpers need no GIL (they only build the exception); the translation
// happens in pybind11's dispatcher, which holds it.
#pragma once

#include <stdexcept>
#include <string>

#include <pybind11/pybind11.h>

#include "base/result.h"

namespace vmdsm::python {

// An Error to raise as vmdsm.Error (or vmdsm.InvalidArgument when `invalidArgument`).
class LibraryError : public std::runtime_error {
public:
    LibraryError(const Error& e, bool invalidArgument)
        : std::runtime_error(e.message), code_(e.code), invalid_(invalidArgument) {}
    ErrorCode code() const { return code_; }
    bool invalidArgument() const { return invalid_ || code_ == ErrorCode::kInvalidArgument; }

private:
    ErrorCode code_;
    bool invalid_;
};

// Creates vmdsm.Error and vmdsm.InvalidArgument in `m` and the translator for LibraryError.
void registerErrors(pybind11::module_& m);

[[noreturn]] inline void raise(const Error& e) { throw LibraryError(e, false); }
// The caller's input was wrong (a scene field): vmdsm.InvalidArgument, also a ValueError.
[[noreturn]] inline void raiseInvalid(const Error& e) { throw LibraryError(e, true); }
[[noreturn]] inline void raiseType(const std::string& m) { throw pybind11::type_error(m); }
[[noreturn]] inline void raiseValue(const std::string& m) { throw pybind11::value_error(m); }

// A Python str of C++ text that need not be UTF-8 (paths, provenance): invalid bytes become U+FFFD
// rather than an exception.
inline pybind11::str utf8(const std::string& s) {
    PyObject* o = PyUnicode_DecodeUTF8(s.data(), Py_ssize_t(s.size()), "replace");
    if (!o) throw pybind11::error_already_set();
    return pybind11::reinterpret_steal<pybind11::str>(o);
}

template <class T>
T unwrap(Result<T>&& r) {
    if (!r) raise(r.error());
    return std::move(r).value();
}
inline void check(const Status& s) {
    if (!s) raise(s.error());
}

}  // namespace vmdsm::python
