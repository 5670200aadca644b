#include "render/camera.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

namespace vmdsm::render {

namespace {

// Numbers in messages as people write them (17, 0.5, 1e+06), not std::to_string's 17.000000.
std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

bool finite3(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
double norm(const Vec3& v) { return std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }
Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

}  // namespace

std::string projectionName(Projection p) {
    return p == Projection::kPerspective ? "perspective" : "orthographic";
}

Result<Camera> Camera::create(const CameraSpec& spec, int width, int height) {
    if (width < 1 || height < 1)
        return fail("image: ", width, "x", height, " has no pixels");
    if (!finite3(spec.eye)) return fail("camera.eye: not a finite point");
    if (!finite3(spec.target)) return fail("camera.target: not a finite point");
    if (!finite3(spec.up)) return fail("camera.up: not a finite vector");
    const Vec3 view = spec.target - spec.eye;
    const double dist = norm(view);
    const double scale = std::max({1.0, norm(spec.eye), norm(spec.target)});
    if (!(dist > 1e-12 * scale))
        return fail("camera.target: equals camera.eye (", num(spec.eye.x), ", ", num(spec.eye.y), ", ",
                    num(spec.eye.z), "): no view direction");
    const double upLen = norm(spec.up);
    if (!(upLen > 0)) return fail("camera.up: zero vector");
    const Vec3 f = view / dist;
    const Vec3 r = cross(f, spec.up / upLen);
    const double rl = norm(r);
    if (!(rl > 1e-6))
        return fail("camera.up: parallel to the view direction (eye to target); pick an up "
                    "vector across the view");
    Camera c;
    c.spec_ = spec;
    c.width_ = width;
    c.height_ = height;
    c.forward_ = f;
    c.right_ = r / rl;
    c.up_ = cross(c.right_, f);
    const double aspect = double(width) / double(height);
    if (spec.projection == Projection::kPerspective) {
        if (!(spec.fovDeg > 0 && spec.fovDeg < 180))
            return fail("camera.fov: ", num(spec.fovDeg), " must be in (0, 180) degrees");
        c.halfH_ = std::tan(spec.fovDeg * std::numbers::pi / 360.0);
    } else {
        if (!(spec.height > 0) || !std::isfinite(spec.height))
            return fail("camera.height: ", num(spec.height),
                        " must be a positive extent for an orthographic camera");
        c.halfH_ = spec.height / 2;
    }
    c.halfW_ = c.halfH_ * aspect;
    return c;
}

Camera Camera::mapped(const AffineMap& g) const {
    Camera c = *this;
    c.spec_.eye = g.point(spec_.eye);
    c.spec_.target = g.point(spec_.target);
    c.spec_.up = g.vector(spec_.up);
    c.right_ = g.vector(right_);
    c.up_ = g.vector(up_);
    c.forward_ = g.vector(forward_);
    // Perspective rays normalise forward + x·right + y·up themselves; orthographic ones use
    // forward as the direction.
    if (spec_.projection == Projection::kOrthographic) c.forward_ /= norm(c.forward_);
    return c;
}

}  // namespace vmdsm::render
