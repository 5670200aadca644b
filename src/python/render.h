// vmdsm.render(): one frame of a scene given as a dict — the scene file's fields (render/scene.h,
// docs/renderer.md), parsed by the same parser, so a dict that works here works as a scene file
// and the other way round — rendered on this machine over the mapped dataset, exactly as
// `vmdsm render` does (the same defaults: the camera framing the data, a key and a fill light, Otsu's
// isovalue when the scene gives none), into NumPy arrays:
//   rgb      (H, W, 3) uint8    the PNG `vmdsm render` writes, byte for byte
//   rgb_float (H, W, 3) float32 the colour before that 8-bit conversion
//   depth    (H, W) float32     hit distance along the unit ray, world units; 0 on a miss
//   normals  (H, W, 3) float32  outward unit normal of the surface hit; 0 on a miss
//   mask     (H, W) bool        a surface was hit (MIP: the ray met the volume)
//   surface  (H, W) int32       index of the surface hit, -1 on a miss
//   value    (H, W) float32     isovalue of the surface hit, or the MIP maximum
// Row 0 is the top of the image.
//
// Errors: a scene field that is wrong (unknown, wrong type, an isovalue outside the data range,
// a degenerate camera) raises vmdsm.InvalidArgument (a ValueError) with the parser's message,
// "scene: camera.fovy: must be a number"; the file raises vmdsm.Error. An image larger than half
// this machine's memory is refused before anything is allocated.
//
// write_frame (Frame.save) puts the arrays back into a Framebuffer for render::writeImage, so the
// PNG or EXR is the program's; read_image reads any image file back as channel arrays.
//
// Threads: called with the GIL; it lets go of it while the frame renders on `threads` render
// threads of its own (started and stopped by the call), so other Python threads run meanwhile.
#pragma once

#include <pybind11/pybind11.h>

namespace vmdsm::python {

void bindRender(pybind11::module_& m);

}  // namespace vmdsm::python
