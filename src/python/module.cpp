// The extension module vmdsm._vmdsm: the C++ half of `import vmdsm` (python/vmdsm/__init__.py is
// the other, and the one users read; docs/python.md). Each file here binds one part.
#include <pybind11/pybind11.h>

#include "python/dataset.h"
#include "python/errors.h"
#include "python/make.h"
#include "python/render.h"
#include "volume/procedural.h"

PYBIND11_MODULE(_vmdsm, m) {
    namespace py = pybind11;
    m.doc() = "vmdsm's C++ library: datasets, bricking, generating, rendering (docs/python.md)";
    m.attr("__version__") = VMDSM_VERSION_STRING;
    m.attr("MAX_TIMESTEP") = vmdsm::volume::kMaxTimestep;
    vmdsm::python::registerErrors(m);
    vmdsm::python::bindDataset(m);
    vmdsm::python::bindRender(m);
    vmdsm::python::bindMake(m);
}
