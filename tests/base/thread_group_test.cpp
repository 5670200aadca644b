#include "base/thread_group.h"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>

#include "base/parallel_for.h"

namespace vmdsm::base {
namespace {

TEST(ThreadGroup, RunsEachThreadOnceNamed) {
    std::atomic<int> mask{0};
    std::atomic<int> badNames{0};
    ThreadGroup g("slab");
    ASSERT_TRUE(g.start(3, [&](unsigned i) -> Status {
                     mask.fetch_or(1 << i);
                     if (currentThreadName() != "slab-" + std::to_string(i)) badNames.fetch_add(1);
                     return {};
                 }).ok());
    EXPECT_EQ(g.size(), 3u);
    EXPECT_TRUE(g.join().ok());
    EXPECT_EQ(mask.load(), 7);
    EXPECT_EQ(badNames.load(), 0);
    EXPECT_TRUE(g.join().ok());  // twice is fine
}

TEST(ThreadGroup, FailuresAndExceptionsReachJoin) {
    ThreadGroup a("a");
    ASSERT_TRUE(a.start(2, [](unsigned i) -> Status {
                     if (i == 1) return fail(ErrorCode::kIo, "disk full");
                     return {};
                 }).ok());
    Status st = a.join();
    EXPECT_EQ(st.message(), "disk full");
    EXPECT_EQ(st.code(), ErrorCode::kIo);

    ThreadGroup b("b");
    ASSERT_TRUE(b.start(1, [](unsigned) -> Status { throw std::runtime_error("boom"); }).ok());
    EXPECT_EQ(b.join().message(), "b thread 0: boom");
}

}  // namespace
}  // namespace vmdsm::base
