#include "volume/world_transform.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace vmdsm::volume {

using nlohmann::json;

namespace {

std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

double norm3(const std::array<double, 3>& v) {
    return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

}  // namespace

WorldTransform WorldTransform::fromSpacing(const std::array<double, 3>& spacing,
                                           std::string space) {
    WorldTransform t;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) t.m[r][c] = r == c ? spacing[r] : 0.0;
    t.space = std::move(space);
    return t;
}

WorldTransform WorldTransform::fromColumns(const std::array<std::array<double, 3>, 3>& columns,
                                           const std::array<double, 3>& origin,
                                           std::string space) {
    WorldTransform t;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) t.m[r][c] = columns[c][r];
        t.m[r][3] = origin[r];
    }
    t.space = std::move(space);
    return t;
}

std::array<double, 3> WorldTransform::apply(double i, double j, double k) const {
    std::array<double, 3> w{};
    for (int r = 0; r < 3; ++r) w[r] = m[r][0] * i + m[r][1] * j + m[r][2] * k + m[r][3];
    return w;
}

std::array<double, 3> WorldTransform::spacing() const {
    return {norm3(column(0)), norm3(column(1)), norm3(column(2))};
}

double WorldTransform::determinant() const {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

void WorldTransform::worldBox(const std::array<uint64_t, 3>& dims, std::array<double, 3>& lo,
                              std::array<double, 3>& hi) const {
    for (int corner = 0; corner < 8; ++corner) {
        const double i = corner & 1 ? double(dims[0] - 1) : 0.0;
        const double j = corner & 2 ? double(dims[1] - 1) : 0.0;
        const double k = corner & 4 ? double(dims[2] - 1) : 0.0;
        const std::array<double, 3> w = apply(i, j, k);
        for (int a = 0; a < 3; ++a) {
            lo[a] = corner == 0 ? w[a] : std::min(lo[a], w[a]);
            hi[a] = corner == 0 ? w[a] : std::max(hi[a], w[a]);
        }
    }
}

bool WorldTransform::isSpacingOnly(const std::array<double, 3>& s) const {
    return *this == fromSpacing(s, space);
}

WorldTransform WorldTransform::withSpacing(const std::array<double, 3>& s) const {
    WorldTransform t = *this;
    const std::array<double, 3> old = spacing();
    for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) t.m[r][c] = m[r][c] / old[c] * s[c];
    return t;
}

json WorldTransform::toJson() const {
    json rows = json::array();
    for (int r = 0; r < 3; ++r) rows.push_back({m[r][0], m[r][1], m[r][2], m[r][3]});
    rows.push_back({0.0, 0.0, 0.0, 1.0});
    return json{{"matrix", rows}, {"space", space}};
}

Result<WorldTransform> WorldTransform::fromJson(const json& j, const std::string& what) {
    if (!j.is_object() || !j.contains("matrix") || !j.contains("space") ||
        !j["space"].is_string())
        return fail(what, " needs \"matrix\" (4 rows of 4 numbers) and \"space\" (a string)");
    const json& rows = j["matrix"];
    if (!rows.is_array() || rows.size() != 4)
        return fail(what, ": \"matrix\" must be 4 rows of 4 numbers");
    WorldTransform t;
    t.space = j["space"].get<std::string>();
    for (int r = 0; r < 4; ++r) {
        if (!rows[r].is_array() || rows[r].size() != 4)
            return fail(what, ": \"matrix\" row ", r, " is not 4 numbers");
        for (int c = 0; c < 4; ++c) {
            if (!rows[r][c].is_number())
                return fail(what, ": \"matrix\"[", r, "][", c, "] is not a number");
            const double v = rows[r][c].get<double>();
            if (r < 3) {
                t.m[r][c] = v;
            } else if (v != (c == 3 ? 1.0 : 0.0)) {
                return fail(what, ": \"matrix\" row 3 must be 0 0 0 1 (an affine transform)");
            }
        }
    }
    VMDSM_TRY(t.check(what));
    return t;
}

Status WorldTransform::check(const std::string& what) const {
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c)
            if (!std::isfinite(m[r][c]))
                return fail(what, ": entry [", r, "][", c, "] = ", num(m[r][c]),
                            " is not finite");
    static const char* kAxis[3] = {"i (x)", "j (y)", "k (z)"};
    const std::array<double, 3> s = spacing();
    for (int c = 0; c < 3; ++c)
        if (!(s[c] > 0))
            return fail(what, ": the step along ", kAxis[c],
                        " is the zero vector (spacing 0); the transform is singular");
    const double det = determinant();
    if (!(std::fabs(det) >= 1e-6 * s[0] * s[1] * s[2]))
        return fail(what, ": singular transform (determinant ", num(det),
                    "): the voxel axes are (nearly) parallel");
    return {};
}

json ValueScale::toJson() const {
    json j{{"slope", slope}, {"intercept", intercept}, {"from", from}};
    if (perSlice) j["per_slice"] = true;
    return j;
}

Result<ValueScale> ValueScale::fromJson(const json& j, const std::string& what) {
    if (!j.is_object() || !j.contains("slope") || !j["slope"].is_number() ||
        !j.contains("intercept") || !j["intercept"].is_number() || !j.contains("from") ||
        !j["from"].is_string())
        return fail(what, " needs \"slope\", \"intercept\" (numbers) and \"from\" (a string)");
    ValueScale v;
    v.slope = j["slope"].get<double>();
    v.intercept = j["intercept"].get<double>();
    v.from = j["from"].get<std::string>();
    if (j.contains("per_slice")) {
        if (!j["per_slice"].is_boolean()) return fail(what, ": \"per_slice\" is not a boolean");
        v.perSlice = j["per_slice"].get<bool>();
    }
    if (!std::isfinite(v.slope) || v.slope == 0 || !std::isfinite(v.intercept))
        return fail(what, ": slope ", num(v.slope), ", intercept ", num(v.intercept),
                    " is not a usable scale (finite, slope non-zero)");
    return v;
}

std::string formatTransformRow(const WorldTransform& t, int row) {
    std::string s;
    for (int c = 0; c < 4; ++c) {
        char buf[32];
        const double v = row < 3 ? t.m[row][c] : double(c == 3);
        std::snprintf(buf, sizeof buf, "%s%.6g", c ? " " : "", v + 0.0);  // no -0
        s += buf;
    }
    return s;
}

}  // namespace vmdsm::volume
