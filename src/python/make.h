// vmdsm.gen() and vmdsm.brick(): the bodies of `vmdsm gen` and `vmdsm brick` (app/cmd_gen.cpp,
// app/cmd_brick.cpp) with the flags as arguments, spelled as the flags are (brick_levels for
// --brick-levels). The Python layer (python/vmdsm/__init__.py) checks types and names the
// argument; the checks of values here name it too ("timestep: 300 is outside 0..270"), so a
// direct call of the extension is no less safe.
//
// gen writes the same bytes as `vmdsm gen` with the same flags (the provenance records the
// equivalent command, volume::genCommandLine). brick records "vmdsm.brick(...)" as the command.
//
// Threads: called with the GIL, released while the volume is generated or bricked (on the
// library's own worker threads). Neither can be interrupted part-way; a failure leaves no output
// (the writers write under a temporary name).
#pragma once

#include <pybind11/pybind11.h>

namespace vmdsm::python {

void bindMake(pybind11::module_& m);

}  // namespace vmdsm::python
