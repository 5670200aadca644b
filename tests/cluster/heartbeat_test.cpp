// Heartbeat (cluster/heartbeat.h): it beats from its own thread while the owner's thread is busy,
// and stop() ends it at once, not after a period.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "cluster/heartbeat.h"

namespace {

TEST(Heartbeat, BeatsWhileTheOwnersThreadIsBusyAndStopsAtOnce) {
    std::atomic<int> beats{0};
    std::atomic<bool> otherThread{false};
    const auto owner = std::this_thread::get_id();
    vmdsm::cluster::Heartbeat hb(std::chrono::milliseconds(20), [&] {
        if (std::this_thread::get_id() != owner) otherThread = true;
        ++beats;
    });
    hb.start();
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the owner, busy
    EXPECT_GE(beats.load(), 5);
    EXPECT_TRUE(otherThread.load());
    const auto t0 = std::chrono::steady_clock::now();
    vmdsm::cluster::Heartbeat slow(std::chrono::seconds(30), [&] { ++beats; });
    slow.start();
    slow.stop();  // woken, not waited out
    hb.stop();
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
    const int after = beats.load();
    std::this_thread::sleep_for(std::chrono::milliseconds(60));
    EXPECT_EQ(beats.load(), after) << "it beat after stop()";
    hb.stop();  // idempotent
}

}  // namespace
