#include "base/parallel_for.h"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <chrono>
#include <vector>

namespace vmdsm::base {
namespace {

TEST(ParallelFor, EveryIndexOnce) {
    for (unsigned threads : {1u, 2u, 4u}) {
        std::vector<std::atomic<int>> hits(1000);
        ParallelForOptions o;
        o.threads = threads;
        Status st = parallelFor(hits.size(), o, [&](unsigned w, uint64_t i) {
            EXPECT_LT(w, threads);
            hits[i].fetch_add(1);
        });
        ASSERT_TRUE(st.ok()) << st.message();
        for (auto& h : hits) EXPECT_EQ(h.load(), 1);
    }
}

TEST(ParallelFor, WorkerCount) {
    EXPECT_EQ(parallelWorkers(10, 4), 4u);
    EXPECT_EQ(parallelWorkers(3, 8), 3u);
    EXPECT_EQ(parallelWorkers(0, 8), 1u);
    EXPECT_GE(parallelWorkers(100, 0), 1u);
}

TEST(ParallelFor, EmptyRange) {
    bool called = false;
    Status st = parallelFor(0, {}, [&](unsigned, uint64_t) { called = true; });
    EXPECT_TRUE(st.ok());
    EXPECT_FALSE(called);
}

TEST(ParallelFor, NamedThreads) {
    std::mutex mu;
    std::set<std::string> names;
    ParallelForOptions o;
    o.threads = 3;
    o.name = "mcgrid";
    const std::string callerName = currentThreadName();
    ASSERT_TRUE(parallelFor(300, o, [&](unsigned w, uint64_t) {
                    {
                        std::lock_guard<std::mutex> lock(mu);
                        names.insert(w == 0 ? "caller" : currentThreadName());
                    }
                    std::this_thread::sleep_for(std::chrono::microseconds(200));
                }).ok());
    EXPECT_TRUE(names.count("mcgrid-1") || names.count("mcgrid-2"));
    for (const std::string& n : names)
        if (n != "caller") {
            EXPECT_TRUE(n == "mcgrid-1" || n == "mcgrid-2") << n;
        }
    EXPECT_EQ(currentThreadName(), callerName);  // the caller keeps its name
}

TEST(ParallelFor, ThreadNamesFitTheKernel) {
    EXPECT_EQ(workerThreadName("brick", 3), "brick-3");
    EXPECT_EQ(workerThreadName("a-very-long-thread-name", 1), "a-very-long-t-1");
    EXPECT_EQ(workerThreadName("abcdefghijklmnopq", 12), "abcdefghijkl-12");
}

TEST(ParallelFor, FirstErrorStopsAndIsReturned) {
    std::atomic<uint64_t> ran{0};
    ParallelForOptions o;
    o.threads = 2;
    Status st = parallelFor(100000, o, [&](unsigned, uint64_t i) -> Status {
        ran.fetch_add(1);
        if (i == 10) return fail(ErrorCode::kIo, "brick ", i, " failed");
        return {};
    });
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(st.message(), "brick 10 failed");
    EXPECT_EQ(st.code(), ErrorCode::kIo);
    EXPECT_LT(ran.load(), 100000u);  // stopped handing out indices
}

TEST(ParallelFor, ExceptionsBecomeStatus) {
    ParallelForOptions o;
    o.threads = 2;
    o.name = "gen";
    Status st = parallelFor(50, o, [&](unsigned w, uint64_t i) {
        if (i == 7) throw std::runtime_error("boom on " + std::to_string(w));
    });
    ASSERT_FALSE(st.ok());
    EXPECT_NE(st.message().find("gen worker "), std::string::npos) << st.message();
    EXPECT_NE(st.message().find("boom on"), std::string::npos) << st.message();
}

TEST(ParallelFor, ProgressFromTheCaller) {
    std::vector<std::pair<uint64_t, uint64_t>> reports;
    std::atomic<uint64_t> sum{0};
    ParallelForOptions o;
    o.threads = 2;
    o.progress = [&](uint64_t done, uint64_t total) { reports.emplace_back(done, total); };
    ASSERT_TRUE(parallelFor(64, o, [&](unsigned w, uint64_t i) {
                    EXPECT_LT(w, 2u);
                    sum.fetch_add(i);
                }).ok());
    EXPECT_EQ(sum.load(), 64u * 63u / 2u);
    ASSERT_FALSE(reports.empty());
    EXPECT_EQ(reports.back(), std::make_pair(uint64_t(64), uint64_t(64)));
    for (auto& r : reports) EXPECT_LE(r.first, r.second);
}

TEST(ParallelFor, NoFinalProgressAfterAnError) {
    std::vector<uint64_t> done;
    ParallelForOptions o;
    o.threads = 1;
    o.progress = [&](uint64_t d, uint64_t) { done.push_back(d); };
    Status st = parallelFor(5, o, [&](unsigned, uint64_t i) -> Status {
        if (i == 2) return fail("stop");
        return {};
    });
    EXPECT_FALSE(st.ok());
    for (uint64_t d : done) EXPECT_LT(d, 5u);
}

}  // namespace
}  // namespace vmdsm::base
