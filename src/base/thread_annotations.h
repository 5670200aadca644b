// Clang thread-safety annotations (-Wthread-safety), and a Mutex that carries them.
//
// The macros state what guards a member and which locks a function needs, so the compiler checks
// it where clang builds the tree; under gcc they expand to nothing. The analysis only
// understands lock types that are themselves annotated, and std::mutex is not (in libstdc++), so
// annotated code locks a base::Mutex through base::MutexLock:
//
//     mutable base::Mutex mu_;
//     std::deque<Job> queue_ GUARDED_BY(mu_);
//     void pushLocked(Job j) REQUIRES(mu_);
//     ...
//     base::MutexLock lock(mu_);
//     cv_.wait(lock, [&]() REQUIRES(mu_) { return !queue_.empty(); });
//
// The macro set and names follow LevelDB's port/thread_annotations.h and Abseil's
// base/thread_annotations.h; see clang's ThreadSafetyAnalysis documentation for their meaning.
//
// Thread safety: Mutex and CondVar are as safe as std::mutex and std::condition_variable.
// MutexLock is used by the one thread that made it.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>

#if defined(__clang__) && !defined(SWIG)
#define VMDSM_THREAD_ANNOTATION(x) __attribute__((x))
#else
#define VMDSM_THREAD_ANNOTATION(x)  // no-op outside clang
#endif

#ifndef CAPABILITY
#define CAPABILITY(x) VMDSM_THREAD_ANNOTATION(capability(x))
#endif
#ifndef SCOPED_CAPABILITY
#define SCOPED_CAPABILITY VMDSM_THREAD_ANNOTATION(scoped_lockable)
#endif
#ifndef GUARDED_BY
#define GUARDED_BY(x) VMDSM_THREAD_ANNOTATION(guarded_by(x))
#endif
#ifndef PT_GUARDED_BY
#define PT_GUARDED_BY(x) VMDSM_THREAD_ANNOTATION(pt_guarded_by(x))
#endif
#ifndef ACQUIRED_BEFORE
#define ACQUIRED_BEFORE(...) VMDSM_THREAD_ANNOTATION(acquired_before(__VA_ARGS__))
#endif
#ifndef ACQUIRED_AFTER
#define ACQUIRED_AFTER(...) VMDSM_THREAD_ANNOTATION(acquired_after(__VA_ARGS__))
#endif
#ifndef REQUIRES
#define REQUIRES(...) VMDSM_THREAD_ANNOTATION(requires_capability(__VA_ARGS__))
#endif
#ifndef REQUIRES_SHARED
#define REQUIRES_SHARED(...) VMDSM_THREAD_ANNOTATION(requires_shared_capability(__VA_ARGS__))
#endif
#ifndef ACQUIRE
#define ACQUIRE(...) VMDSM_THREAD_ANNOTATION(acquire_capability(__VA_ARGS__))
#endif
#ifndef ACQUIRE_SHARED
#define ACQUIRE_SHARED(...) VMDSM_THREAD_ANNOTATION(acquire_shared_capability(__VA_ARGS__))
#endif
#ifndef RELEASE
#define RELEASE(...) VMDSM_THREAD_ANNOTATION(release_capability(__VA_ARGS__))
#endif
#ifndef RELEASE_SHARED
#define RELEASE_SHARED(...) VMDSM_THREAD_ANNOTATION(release_shared_capability(__VA_ARGS__))
#endif
#ifndef TRY_ACQUIRE
#define TRY_ACQUIRE(...) VMDSM_THREAD_ANNOTATION(try_acquire_capability(__VA_ARGS__))
#endif
#ifndef EXCLUDES
#define EXCLUDES(...) VMDSM_THREAD_ANNOTATION(locks_excluded(__VA_ARGS__))
#endif
#ifndef ASSERT_CAPABILITY
#define ASSERT_CAPABILITY(x) VMDSM_THREAD_ANNOTATION(assert_capability(x))
#endif
#ifndef RETURN_CAPABILITY
#define RETURN_CAPABILITY(x) VMDSM_THREAD_ANNOTATION(lock_returned(x))
#endif
#ifndef NO_THREAD_SAFETY_ANALYSIS
#define NO_THREAD_SAFETY_ANALYSIS VMDSM_THREAD_ANNOTATION(no_thread_safety_analysis)
#endif

namespace vmdsm::base {

class CondVar;

// std::mutex with the capability attribute, so GUARDED_BY(mu_) members are checked.
class CAPABILITY("mutex") Mutex {
public:
    Mutex() = default;
    Mutex(const Mutex&) = delete;
    Mutex& operator=(const Mutex&) = delete;

    void lock() ACQUIRE() { mu_.lock(); }
    void unlock() RELEASE() { mu_.unlock(); }
    bool try_lock() TRY_ACQUIRE(true) { return mu_.try_lock(); }
    // Tells the analysis the caller holds the lock where it cannot see it (a callback).
    void assertHeld() const ASSERT_CAPABILITY(this) {}

private:
    friend class CondVar;
    std::mutex mu_;
};

// Holds a Mutex for its scope (std::lock_guard with annotations); unlock()/lock() in the middle
// of the scope are allowed, as with std::unique_lock.
class SCOPED_CAPABILITY MutexLock {
public:
    explicit MutexLock(Mutex& mu) ACQUIRE(mu) : mu_(mu) { mu_.lock(); }
    ~MutexLock() RELEASE() {
        if (held_) mu_.unlock();
    }
    MutexLock(const MutexLock&) = delete;
    MutexLock& operator=(const MutexLock&) = delete;

    void unlock() RELEASE() {
        mu_.unlock();
        held_ = false;
    }
    void lock() ACQUIRE() {
        mu_.lock();
        held_ = true;
    }

private:
    friend class CondVar;
    Mutex& mu_;
    bool held_ = true;
};

// std::condition_variable over a base::Mutex. wait() releases and retakes the lock inside, which
// the analysis treats as holding it throughout, as it should for the caller.
class CondVar {
public:
    void notify_one() noexcept { cv_.notify_one(); }
    void notify_all() noexcept { cv_.notify_all(); }

    void wait(MutexLock& lock) {
        std::unique_lock<std::mutex> lk(lock.mu_.mu_, std::adopt_lock);
        cv_.wait(lk);
        lk.release();
    }
    template <typename Pred>
    void wait(MutexLock& lock, Pred pred) {
        std::unique_lock<std::mutex> lk(lock.mu_.mu_, std::adopt_lock);
        cv_.wait(lk, pred);
        lk.release();
    }
    // Without a predicate: whether `timeout` passed; with one: the predicate's value at the end.
    template <typename Rep, typename Period>
    std::cv_status wait_for(MutexLock& lock, const std::chrono::duration<Rep, Period>& timeout) {
        std::unique_lock<std::mutex> lk(lock.mu_.mu_, std::adopt_lock);
        const std::cv_status s = cv_.wait_for(lk, timeout);
        lk.release();
        return s;
    }
    template <typename Rep, typename Period, typename Pred>
    bool wait_for(MutexLock& lock, const std::chrono::duration<Rep, Period>& timeout, Pred pred) {
        std::unique_lock<std::mutex> lk(lock.mu_.mu_, std::adopt_lock);
        const bool r = cv_.wait_for(lk, timeout, pred);
        lk.release();
        return r;
    }
    template <typename Clock, typename Duration, typename Pred>
    bool wait_until(MutexLock& lock, const std::chrono::time_point<Clock, Duration>& deadline,
                    Pred pred) {
        std::unique_lock<std::mutex> lk(lock.mu_.mu_, std::adopt_lock);
        const bool r = cv_.wait_until(lk, deadline, pred);
        lk.release();
        return r;
    }

private:
    std::condition_variable cv_;
};

}  // namespace vmdsm::base
