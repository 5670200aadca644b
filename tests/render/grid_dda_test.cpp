// GridDDA on its own (grid_dda.h): the boxes a ray passes, in order, each exit bitwise the next
// entry; a ray through an edge or a vertex steps diagonally; the walk ends at tEnd or where it
// leaves the range, and never runs away on NaN input.
#include "render/grid_dda.h"

#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

namespace vmdsm::render {
namespace {

DdaRay makeRay(double ox, double oy, double oz, double dx, double dy, double dz, int64_t n) {
    DdaRay r;
    const double o[3] = {ox, oy, oz}, d[3] = {dx, dy, dz};
    for (int a = 0; a < 3; ++a) {
        r.o[a] = o[a];
        r.d[a] = d[a];
        r.inv[a] = d[a] != 0 ? 1.0 / d[a] : 0.0;
        r.nCells[a] = n;
    }
    return r;
}

std::vector<DdaStep> walk(const DdaRay& r, int64_t cs, int64_t boxes, double tEnd) {
    const int64_t lo[3] = {0, 0, 0}, hi[3] = {boxes - 1, boxes - 1, boxes - 1};
    GridDDA dda(r, cs, lo, hi, 0.0, r.o, tEnd);
    std::vector<DdaStep> out;
    while (std::optional<DdaStep> s = dda.next()) out.push_back(*s);
    return out;
}

TEST(GridDDA, AxisRayVisitsEveryCellInOrderAndEachExitIsTheNextEntry) {
    const DdaRay r = makeRay(0.0, 0.5, 0.5, 1.0, 0.0, 0.0, 8);
    const std::vector<DdaStep> steps = walk(r, 1, 8, 8.0);
    ASSERT_EQ(steps.size(), 8u);
    for (size_t i = 0; i < steps.size(); ++i) {
        EXPECT_EQ(steps[i].cell[0], int64_t(i));
        EXPECT_EQ(steps[i].cell[1], 0);
        EXPECT_EQ(steps[i].cell[2], 0);
        EXPECT_EQ(steps[i].t0, double(i));
        EXPECT_EQ(steps[i].t1, double(i + 1));
        EXPECT_EQ(steps[i].p1[0], double(i + 1));  // snapped onto the plane
        if (i > 0) {
            for (int a = 0; a < 3; ++a) EXPECT_EQ(steps[i].p0[a], steps[i - 1].p1[a]);
        }
    }
}

TEST(GridDDA, RayThroughVerticesStepsDiagonally) {
    const DdaRay r = makeRay(0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 4);
    const std::vector<DdaStep> steps = walk(r, 1, 4, 4.0);
    ASSERT_EQ(steps.size(), 4u);  // never into a face neighbour
    for (size_t i = 0; i < steps.size(); ++i)
        for (int a = 0; a < 3; ++a) {
            EXPECT_EQ(steps[i].cell[a], int64_t(i));
            EXPECT_EQ(steps[i].p1[a], double(i + 1));
        }
}

TEST(GridDDA, BoxesOfSeveralCellsAndAPartialLastBox) {
    // 10 cells in boxes of 4: boxes [0,4), [4,8), [8,10); a ray going down from the far end.
    const DdaRay r = makeRay(10.0, 1.0, 1.0, -1.0, 0.0, 0.0, 10);
    const std::vector<DdaStep> steps = walk(r, 4, 3, 10.0);
    ASSERT_EQ(steps.size(), 3u);
    EXPECT_EQ(steps[0].cell[0], 2);
    EXPECT_EQ(steps[0].t1, 2.0);
    EXPECT_EQ(steps[1].cell[0], 1);
    EXPECT_EQ(steps[1].t1, 6.0);
    EXPECT_EQ(steps[2].cell[0], 0);
    EXPECT_EQ(steps[2].t1, 10.0);
}

TEST(GridDDA, EndsAtTEndInsideABox) {
    const DdaRay r = makeRay(0.0, 0.5, 0.5, 1.0, 0.0, 0.0, 8);
    const std::vector<DdaStep> steps = walk(r, 1, 8, 2.5);
    ASSERT_EQ(steps.size(), 3u);
    EXPECT_EQ(steps.back().cell[0], 2);
    EXPECT_EQ(steps.back().t1, 2.5);
    EXPECT_EQ(steps.back().p1[0], 2.5);
}

TEST(GridDDA, NanInputEndsTheWalk) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const DdaRay r = makeRay(0.5, 0.5, 0.5, nan, 1.0, 1.0, 8);
    const std::vector<DdaStep> steps = walk(r, 1, 8, 8.0);
    EXPECT_LE(steps.size(), size_t(4 + 3 * 8));  // bounded by the boxes in range
}

}  // namespace
}  // namespace vmdsm::render
