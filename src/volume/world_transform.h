// WorldTransform: a dataset's index-to-world transform, the affine that places voxel (i, j, k) in
// the world: world = M·(i, j, k, 1), M a 3×4 matrix whose columns are the world vectors of one
// step along i, j and k (their lengths are the spacing) and whose last column is the world
// position of voxel (0, 0, 0).
//
// World space. `space` names what the world axes mean. "LPS" (DICOM's patient coordinates, also
// NRRD's "left-posterior-superior" and ITK's/MetaImage's convention): +x towards the patient's
// left, +y posterior, +z superior, in millimetres. Importers convert anatomical spaces to LPS
// (NIfTI's RAS by negating x and y); a space that is not anatomical ("scanner-xyz",
// "3D-right-handed", MetaImage without AnatomicalOrientation) is kept as given and named.
//
// ValueScale: the linear map applied to the file's values before they were stored (NIfTI
// scl_slope/scl_inter, DICOM RescaleSlope/RescaleIntercept): stored = slope · file + intercept.
//
// Plain value types; pure functions, safe from any thread.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "volume/result.h"

namespace vmdsm::volume {

struct WorldTransform {
    // Rows: world x, y, z; columns: i, j, k, translation.
    std::array<std::array<double, 4>, 3> m{{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}}};
    std::string space = "LPS";

    // The transform every dataset had before orientation existed: diag(spacing), no offset.
    static WorldTransform fromSpacing(const std::array<double, 3>& spacing,
                                      std::string space = "LPS");
    // From a 3×3 matrix whose columns are the steps along i, j, k, and the origin.
    static WorldTransform fromColumns(const std::array<std::array<double, 3>, 3>& columns,
                                      const std::array<double, 3>& origin,
                                      std::string space = "LPS");

    std::array<double, 3> apply(double i, double j, double k) const;
    std::array<double, 3> column(int axis) const { return {m[0][axis], m[1][axis], m[2][axis]}; }
    std::array<double, 3> origin() const { return {m[0][3], m[1][3], m[2][3]}; }
    // The lengths of the i, j, k columns: the voxel spacing along each index axis.
    std::array<double, 3> spacing() const;
    double determinant() const;
    // The axis-aligned world box of the voxel centres (0 .. dims − 1 on each axis: the 8 corners
    // mapped). For the spacing-only transform exactly [0, (dims − 1)·spacing].
    void worldBox(const std::array<uint64_t, 3>& dims, std::array<double, 3>& lo,
                  std::array<double, 3>& hi) const;  // of the 3×3 part; < 0: a left-handed (flipped) transform
    // Exactly diag(spacing) with zero translation: the spacing-only transform.
    bool isSpacingOnly(const std::array<double, 3>& spacing) const;
    // The same directions and origin with the columns rescaled to `spacing` (--spacing).
    WorldTransform withSpacing(const std::array<double, 3>& spacing) const;

    // {"matrix": 4 rows of 4 (the last 0 0 0 1), "space": "LPS"}.
    nlohmann::json toJson() const;
    // Checks the shape and then check(); errors start with `what` ("FILE: header field ...").
    static Result<WorldTransform> fromJson(const nlohmann::json& j, const std::string& what);

    // Every entry finite, every column non-zero, and the matrix not singular (|det| at least
    // 10⁻⁶ of the product of the column lengths: axes not (nearly) parallel). Errors start with
    // `what`, e.g. "head.nii: NIfTI sform (srow_x/y/z)".
    Status check(const std::string& what) const;

    bool operator==(const WorldTransform&) const = default;
};

struct ValueScale {
    double slope = 1, intercept = 0;
    std::string from;  // "NIfTI scl_slope/scl_inter", "DICOM RescaleSlope/RescaleIntercept"
    bool perSlice = false;  // DICOM: the slices' rescales differ (slope/intercept: the first's)

    nlohmann::json toJson() const;
    static Result<ValueScale> fromJson(const nlohmann::json& j, const std::string& what);
    bool operator==(const ValueScale&) const = default;
};

// "1 0 0 12.5" style text of one row, for `vmdsm info` and notes.
std::string formatTransformRow(const WorldTransform& t, int row);

}  // namespace vmdsm::volume
