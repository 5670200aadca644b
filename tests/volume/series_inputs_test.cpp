// The time-series command-line inputs (volume/series_inputs.h): timestep ranges, printf
// patterns, natural order.
#include <gtest/gtest.h>

#include "volume/series_inputs.h"

namespace vmdsm::volume {
namespace {

TEST(SeriesInputs, TimestepRangesIncludeTheirLastValue) {
    EXPECT_EQ(*parseTimesteps("0:270:10"), std::vector<int>({0, 10, 20, 30, 40, 50, 60, 70, 80,
                                                             90, 100, 110, 120, 130, 140, 150, 160,
                                                             170, 180, 190, 200, 210, 220, 230,
                                                             240, 250, 260, 270}));
    EXPECT_EQ(*parseTimesteps("3:5"), std::vector<int>({3, 4, 5}));
    EXPECT_EQ(*parseTimesteps("7"), std::vector<int>({7}));
    EXPECT_EQ(*parseTimesteps("0:9:4"), std::vector<int>({0, 4, 8}));
    for (const char* bad : {"", "a:3", "1:2:0", "5:1", "-1:3", "1:2:3:4", "1:", "0:1000000"})
        EXPECT_FALSE(parseTimesteps(bad).ok()) << bad;
}

TEST(SeriesInputs, PatternsTakeOneIntegerConversion) {
    EXPECT_EQ(*expandPattern("sim_%04d.nrrd", 30), "sim_0030.nrrd");
    EXPECT_EQ(*expandPattern("dir/%d.nii", 7), "dir/7.nii");
    EXPECT_EQ(*expandPattern("100%%_%3d.raw", 5), "100%_  5.raw");
    EXPECT_TRUE(isPattern("a%d"));
    EXPECT_FALSE(isPattern("100%%.raw"));
    EXPECT_FALSE(expandPattern("a%s.nrrd", 1).ok());
    EXPECT_FALSE(expandPattern("a%d_%d.nrrd", 1).ok());
    EXPECT_FALSE(expandPattern("plain.nrrd", 1).ok());
}

TEST(SeriesInputs, NaturalOrderComparesDigitRunsByValue) {
    EXPECT_TRUE(naturalLess("s2.nrrd", "s10.nrrd"));
    EXPECT_FALSE(naturalLess("s10.nrrd", "s2.nrrd"));
    EXPECT_TRUE(naturalLess("a.nrrd", "b.nrrd"));
    EXPECT_FALSE(naturalLess("a", "a"));
}

}  // namespace
}  // namespace vmdsm::volume
