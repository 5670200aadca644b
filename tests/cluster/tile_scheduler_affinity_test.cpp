// The affinity schedule (cluster/tile_scheduler.h): first frames hand out contiguous bands, later
// frames give every worker the tasks it completed last time, an idle worker steals from the end
// of the longest list, and a lost worker's tasks (held or not yet handed out) are re-issued.
#include <gtest/gtest.h>

#include <deque>
#include <map>
#include <set>

#include "cluster/protocol.h"
#include "cluster/tile_scheduler.h"

namespace vmdsm::cluster {
namespace {

// Drives one frame to the end. `speed[w]`: how many results worker w returns per round (a slow
// worker returns fewer). Returns who completed each task.
std::vector<int> runFrame(TileScheduler& s, const std::map<int, int>& speed,
                          std::vector<Assignment> first, std::set<uint32_t>* seen = nullptr) {
    std::map<int, std::deque<uint32_t>> held;
    for (const Assignment& a : first) held[a.worker].push_back(a.task);
    for (int guard = 0; !s.frameDone() && guard < 10000; ++guard) {
        for (auto& [w, q] : held)
            for (int k = 0; k < speed.at(w) && !q.empty(); ++k) {
                const uint32_t t = q.front();
                q.pop_front();
                EXPECT_TRUE(s.complete(w, t));
                for (const Assignment& a : s.next()) {  // at once: a fast worker goes on
                    if (seen) {
                        EXPECT_TRUE(seen->insert(a.task).second) << "task " << a.task << " twice";
                    }
                    held[a.worker].push_back(a.task);
                }
            }
    }
    EXPECT_TRUE(s.frameDone());
    return s.doneBy();
}

TEST(TileSchedulerAffinity, FirstFrameGivesContiguousBandsWithinTheBacklog) {
    TileScheduler s(Schedule::kAffinity, 96, 4, 2, {1, 2, 3});  // 24 tasks, 8 per band
    auto first = s.startFrame();
    ASSERT_EQ(first.size(), 6u);
    std::map<int, std::vector<uint32_t>> got;
    for (const Assignment& a : first) got[a.worker].push_back(a.task);
    EXPECT_EQ(got[1], (std::vector<uint32_t>{0, 1}));
    EXPECT_EQ(got[2], (std::vector<uint32_t>{8, 9}));
    EXPECT_EQ(got[3], (std::vector<uint32_t>{16, 17}));
    std::set<uint32_t> seen;
    for (const Assignment& a : first) seen.insert(a.task);
    const auto by = runFrame(s, {{1, 1}, {2, 1}, {3, 1}}, first, &seen);
    EXPECT_EQ(seen.size(), 24u);
    // Equal speeds: every worker rendered its own band.
    for (uint32_t t = 0; t < 24; ++t) EXPECT_EQ(by[t], 1 + int(t / 8)) << "task " << t;
}

TEST(TileSchedulerAffinity, ASlowWorkerIsHelpedAndTheNextFrameKeepsWhoDidWhat) {
    TileScheduler s(Schedule::kAffinity, 120, 4, 1, {1, 2});  // 30 tasks, bands of 15
    const auto by = runFrame(s, {{1, 1}, {2, 3}}, s.startFrame());
    int stolen = 0;
    for (uint32_t t = 0; t < 15; ++t) stolen += by[t] == 2;
    EXPECT_GT(stolen, 0) << "the fast worker took none of the slow worker's band";
    EXPECT_GT(by[0], 0);
    EXPECT_EQ(by[0], 1);  // stolen from the far end: the slow worker keeps the band's start
    // The next frame starts each worker on what it completed.
    TileScheduler s2(Schedule::kAffinity, 120, 4, 1, {1, 2});
    s2.setAffinity(by);
    const auto first2 = s2.startFrame();
    for (const Assignment& a : first2) EXPECT_EQ(by[a.task], a.worker);
    const auto by2 = runFrame(s2, {{1, 1}, {2, 3}}, first2);
    int same = 0;
    for (uint32_t t = 0; t < 30; ++t) same += by2[t] == by[t];
    EXPECT_GE(same, 26) << "the assignment did not carry over from frame to frame";
}

TEST(TileSchedulerAffinity, StaleAffinityFallsBackToBands) {
    TileScheduler s(Schedule::kAffinity, 64, 4, 1, {1, 3});  // 16 tasks
    s.setAffinity(std::vector<int>(16, 2));  // rank 2 is no longer a worker
    auto first = s.startFrame();
    ASSERT_EQ(first.size(), 2u);
    EXPECT_EQ(first[0].task, 0u);
    EXPECT_EQ(first[1].task, 8u);
    TileScheduler s2(Schedule::kAffinity, 64, 4, 1, {1, 3});
    s2.setAffinity(std::vector<int>(15, 1));  // another frame size
    EXPECT_EQ(s2.startFrame()[1].task, 8u);
}

TEST(TileSchedulerAffinity, LostWorkerHomeAndHeldTasksAreReissued) {
    TileScheduler s(Schedule::kAffinity, 64, 4, 2, {1, 2});  // 16 tasks
    auto first = s.startFrame();
    EXPECT_EQ(s.workerLost(2), 2u);  // the two it held; its 6 unassigned home tasks move too
    std::set<uint32_t> done;
    std::vector<Assignment> next = s.next();
    for (const Assignment& a : first)
        if (a.worker == 1) next.push_back(a);
    for (int guard = 0; !s.frameDone() && guard < 1000; ++guard) {
        std::vector<Assignment> more;
        for (const Assignment& a : next) {
            EXPECT_EQ(a.worker, 1);
            EXPECT_TRUE(s.complete(1, a.task));
            done.insert(a.task);
            for (const Assignment& b : s.next()) more.push_back(b);
        }
        next = more;
    }
    EXPECT_TRUE(s.frameDone());
    EXPECT_EQ(done.size(), 16u);
    EXPECT_EQ(s.reissued(), 2u);
}

TEST(TileSchedulerAffinity, NameAndWireValue) {
    EXPECT_EQ(parseSchedule("affinity").value(), Schedule::kAffinity);
    EXPECT_EQ(scheduleName(Schedule::kAffinity), "affinity");
    EXPECT_NE(parseSchedule("nope").message().find("affinity"), std::string::npos);
    FrameParams p;
    p.schedule = uint8_t(Schedule::kAffinity);
    auto back = decodeFrame(encodeFrame(p));
    ASSERT_TRUE(back) << back.message();
    EXPECT_EQ(back->schedule, uint8_t(Schedule::kAffinity));
    p.schedule = kLastSchedule + 1;
    EXPECT_FALSE(decodeFrame(encodeFrame(p)));
}

}  // namespace
}  // namespace vmdsm::cluster
