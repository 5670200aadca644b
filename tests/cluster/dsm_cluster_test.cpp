// Multi-process DSM tests on loopback: 4 processes started with the built-in
// launcher before any DSM exists (never fork after registering a userfaultfd range).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "net/event_loop.h"
#include "net/local_launcher.h"
#include "vmdsm/userfaultfd.h"

namespace {

int launch(int nodes, std::vector<std::string> args, int timeoutMs = 60000) {
    vmdsm::net::LaunchOptions o;
    o.nodes = nodes;
    o.program = VMDSM_DSM_NODE_PATH;
    o.args = std::move(args);
    o.timeout = std::chrono::milliseconds(timeoutMs);
    auto r = vmdsm::net::runLocalCluster(o);
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.message());
    return r.ok() ? *r : -1;
}

#define SKIP_WITHOUT_UFFD()                                                   \
    do {                                                                      \
        std::string why = vmdsm::dsm::uffd::unavailableReason();              \
        if (!why.empty()) GTEST_SKIP() << "userfaultfd unavailable: " << why; \
    } while (0)

// Every node runs the message layer's io_uring loop.
#define SKIP_WITHOUT_IO_URING()                                            \
    do {                                                                   \
        std::string why = vmdsm::net::ioUringUnavailableReason();          \
        if (!why.empty()) GTEST_SKIP() << "io_uring unavailable: " << why; \
    } while (0)

TEST(DsmCluster, PageDsm32kEveryVoxelEqualsTheSourceOnFourNodes) {
    SKIP_WITHOUT_IO_URING();
    SKIP_WITHOUT_UFFD();
    EXPECT_EQ(launch(4, {"--dsm", "page", "--page", "32k", "--scenario", "verify"}), 0);
}

TEST(DsmCluster, PageDsm4kUnderAFewBrickBudgetOnThreeNodes) {
    SKIP_WITHOUT_IO_URING();
    SKIP_WITHOUT_UFFD();
    EXPECT_EQ(launch(3, {"--dsm", "page", "--page", "4k", "--cache-bytes", "96k", "--scenario",
                         "verify", "--passes", "1"}),
              0);
}

TEST(DsmCluster, PageDsmContinuePathOnThreeNodes) {
    SKIP_WITHOUT_IO_URING();
    SKIP_WITHOUT_UFFD();
    EXPECT_EQ(launch(3, {"--dsm", "page", "--page-resolve", "continue", "--cache-bytes", "128k",
                         "--scenario", "verify", "--passes", "1"}),
              0);
}

TEST(DsmCluster, ObjectDsmEveryVoxelEqualsTheSourceOnFourNodes) {
    SKIP_WITHOUT_IO_URING();
    EXPECT_EQ(launch(4, {"--dsm", "object", "--assoc", "4", "--cache-bytes", "256k", "--access",
                         "many", "--scenario", "verify"}),
              0);
}

TEST(DsmCluster, ObjectDsmDirectMappedAccess8OnThreeNodes) {
    SKIP_WITHOUT_IO_URING();
    EXPECT_EQ(launch(3, {"--dsm", "object", "--assoc", "1", "--cache-bytes", "64k", "--access", "8",
                         "--scenario", "verify", "--passes", "1"}),
              0);
}

TEST(DsmCluster, KillingAnOwnerMidReadGivesTheErrorInBoundedTimePage) {
    SKIP_WITHOUT_IO_URING();
    SKIP_WITHOUT_UFFD();
    EXPECT_EQ(launch(4, {"--dsm", "page", "--no-fallback", "--fetch-timeout-ms", "2000",
                         "--scenario", "kill-owner", "--victim", "2", "--bound-ms", "8000"},
                     30000),
              0);
}

TEST(DsmCluster, KillingAnOwnerMidReadGivesTheErrorInBoundedTimeObject) {
    SKIP_WITHOUT_IO_URING();
    EXPECT_EQ(launch(4, {"--dsm", "object", "--no-fallback", "--fetch-timeout-ms", "2000",
                         "--scenario", "kill-owner", "--victim", "2", "--bound-ms", "8000"},
                     30000),
              0);
}

TEST(DsmCluster, AnOwnerThatStopsAnsweringTimesOutWithTheErrorPage) {
    SKIP_WITHOUT_IO_URING();
    SKIP_WITHOUT_UFFD();
    EXPECT_EQ(launch(3, {"--dsm", "page", "--no-fallback", "--fetch-timeout-ms", "1000",
                         "--scenario", "hang-owner", "--victim", "2", "--bound-ms", "5000"},
                     30000),
              0);
}

}  // namespace
