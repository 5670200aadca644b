#include "base/thread_annotations.h"

#include <gtest/gtest.h>

#include <chrono>
#include <deque>
#include <thread>

namespace vmdsm::base {
namespace {

// The shape annotated classes take: a queue whose members say what guards them.
class Queue {
public:
    void push(int v) EXCLUDES(mu_) {
        MutexLock lock(mu_);
        items_.push_back(v);
        cv_.notify_one();
    }
    int pop() EXCLUDES(mu_) {
        MutexLock lock(mu_);
        cv_.wait(lock, [&]() REQUIRES(mu_) { return !items_.empty(); });
        return popLocked();
    }
    bool popFor(std::chrono::milliseconds t, int& out) EXCLUDES(mu_) {
        MutexLock lock(mu_);
        if (!cv_.wait_for(lock, t, [&]() REQUIRES(mu_) { return !items_.empty(); })) return false;
        out = popLocked();
        return true;
    }

private:
    int popLocked() REQUIRES(mu_) {
        const int v = items_.front();
        items_.pop_front();
        return v;
    }

    Mutex mu_;
    CondVar cv_;
    std::deque<int> items_ GUARDED_BY(mu_);
};

TEST(ThreadAnnotations, MutexAndCondVarWork) {
    Queue q;
    std::thread producer([&] {
        for (int i = 0; i < 100; ++i) q.push(i);
    });
    long sum = 0;
    for (int i = 0; i < 100; ++i) sum += q.pop();
    producer.join();
    EXPECT_EQ(sum, 99 * 100 / 2);
    int v = -1;
    EXPECT_FALSE(q.popFor(std::chrono::milliseconds(5), v));
    q.push(42);
    EXPECT_TRUE(q.popFor(std::chrono::milliseconds(5), v));
    EXPECT_EQ(v, 42);
}

// Whether another thread can take `mu` now (asking from the holding thread is undefined).
bool freeForOthers(Mutex& mu) {
    bool free = false;
    std::thread t([&]() NO_THREAD_SAFETY_ANALYSIS {
        free = mu.try_lock();
        if (free) mu.unlock();
    });
    t.join();
    return free;
}

TEST(ThreadAnnotations, MutexLockUnlockInScope) {
    Mutex mu;
    {
        MutexLock lock(mu);
        EXPECT_FALSE(freeForOthers(mu));
        lock.unlock();
        EXPECT_TRUE(freeForOthers(mu));  // really released
        lock.lock();
        EXPECT_FALSE(freeForOthers(mu));  // really held again
    }
    EXPECT_TRUE(freeForOthers(mu));  // the destructor released it
}

}  // namespace
}  // namespace vmdsm::base
