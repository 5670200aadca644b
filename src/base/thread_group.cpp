#include "base/thread_group.h"

#include <pthread.h>

#include <exception>
#include <system_error>

#include "base/parallel_for.h"

namespace vmdsm::base {

Status ThreadGroup::start(unsigned count, std::function<Status(unsigned)> fn) {
    fn_ = std::move(fn);
    auto record = [this](Error e) {
        std::lock_guard<std::mutex> lock(mu_);
        if (!error_) error_ = std::move(e);
    };
    for (unsigned i = 0; i < count; ++i) {
        try {
            threads_.emplace_back([this, i, record] {
                ::pthread_setname_np(::pthread_self(), workerThreadName(name_, i).c_str());
                try {
                    Status st = fn_(i);
                    if (!st.ok()) record(st.error());
                } catch (const std::exception& e) {
                    record(fail(name_, " thread ", i, ": ", e.what()));
                } catch (...) {
                    record(fail(name_, " thread ", i, ": unknown exception"));
                }
            });
        } catch (const std::system_error& e) {
            return fail(ErrorCode::kUnavailable, "cannot start ", name_, " thread ", i, ": ",
                        e.what());
        }
    }
    return {};
}

Status ThreadGroup::join() {
    for (std::thread& t : threads_)
        if (t.joinable()) t.join();
    std::lock_guard<std::mutex> lock(mu_);
    if (error_) return *error_;
    return {};
}

}  // namespace vmdsm::base
