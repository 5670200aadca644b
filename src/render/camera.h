// Camera: turns a pixel position into a primary ray. Pinhole (look-at, vertical field of view)
// and orthographic (look-at, vertical extent of the view).
//
// Pixel (px, py) is measured from the top-left corner of the image, x to the right and y down,
// in pixels; the centre of pixel (i, j) is (i + 0.5, j + 0.5). The image plane's up is the
// component of `up` orthogonal to the view direction. Pinhole rays start at the eye; orthographic
// rays start on the plane through the eye orthogonal to the view direction. Directions are unit
// vectors, so t is the distance from the eye (pinhole) or from that plane (orthographic).
//
// create() rejects what has no view: non-finite numbers, eye == target, up parallel to the view
// direction, fov outside (0, 180) degrees, orthographic height ≤ 0, an empty image. The error
// names the field ("camera.fov: ...").
//
// Immutable after construction; safe to share between threads.
#pragma once

#include <cmath>
#include <string>

#include "render/ray.h"
#include "volume/result.h"

namespace vmdsm::render {

enum class Projection { kPerspective, kOrthographic };

// An affine map p ↦ A·p + b (rows of m: A | b). The renderer uses one to take what a frame gives
// in world coordinates into the volume's grid space (frame_spec.h, VolumeView::indexToWorld).
struct AffineMap {
    double m[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
    Vec3 vector(const Vec3& v) const {
        return {m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
                m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
                m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
    }
    Vec3 point(const Vec3& p) const { return vector(p) + Vec3(m[0][3], m[1][3], m[2][3]); }
    // Aᵀ·v: how a normal of the target space goes back when A is the map's linear part.
    Vec3 transposedVector(const Vec3& v) const {
        return {m[0][0] * v.x + m[1][0] * v.y + m[2][0] * v.z,
                m[0][1] * v.x + m[1][1] * v.y + m[2][1] * v.z,
                m[0][2] * v.x + m[1][2] * v.y + m[2][2] * v.z};
    }
};

struct CameraSpec {
    Projection projection = Projection::kPerspective;
    Vec3 eye{0.0, 0.0, -1.0};
    Vec3 target{0.0};
    Vec3 up{0.0, 1.0, 0.0};
    double fovDeg = 40.0;  // vertical field of view, perspective only
    double height = 1.0;   // vertical extent of the view in world units, orthographic only
};

std::string projectionName(Projection p);

class Camera {
public:
    Camera() = default;
    static Result<Camera> create(const CameraSpec& spec, int width, int height);

    Ray ray(double px, double py) const {
        const double x = (2.0 * px / width_ - 1.0) * halfW_;
        const double y = (1.0 - 2.0 * py / height_) * halfH_;
        if (spec_.projection == Projection::kPerspective) {
            Vec3 d = forward_ + right_ * x + up_ * y;
            return Ray{spec_.eye, d / std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z)};
        }
        return Ray{spec_.eye + right_ * x + up_ * y, forward_};
    }

    // The same rays in the space `g` maps to: the eye (and the orthographic image plane) mapped
    // as points, the image-plane basis as vectors, so ray(px, py) is the world ray through the
    // pixel, mapped. A map with a reflection (a flipped volume) therefore does not mirror the
    // image. Directions stay unit vectors; t is a distance in the target space.
    Camera mapped(const AffineMap& g) const;

    const CameraSpec& spec() const { return spec_; }
    const Vec3& forward() const { return forward_; }
    const Vec3& right() const { return right_; }
    const Vec3& up() const { return up_; }
    int width() const { return width_; }
    int height() const { return height_; }

private:
    CameraSpec spec_{};
    Vec3 forward_{0.0, 0.0, 1.0}, right_{1.0, 0.0, 0.0}, up_{0.0, 1.0, 0.0};
    double halfW_ = 1, halfH_ = 1;  // half extent of the image plane at distance 1 (or absolute)
    int width_ = 1, height_ = 1;
};

}  // namespace vmdsm::render
