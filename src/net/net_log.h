// NetLog: the message layer's log lines ("vmdsm net[rank]: …" on stderr unless the options name
// a sink). Formatting uses a fixed buffer, so a hostile peer cannot make logging allocate.
//
// THREADS. Any thread may log; the sink must be thread-safe (communicator.h, LogSink). setRank()
// only before other threads log (join() sets it before it starts any).
#pragma once

#include <functional>
#include <string_view>

namespace vmdsm::net {

class NetLog {
public:
    using Sink = std::function<void(std::string_view line)>;
    explicit NetLog(const Sink& sink) : sink_(sink) {}

    void setRank(int rank) { rank_ = rank; }
    // printf-style; the line is cut at 639 bytes.
    void operator()(const char* fmt, ...) const __attribute__((format(printf, 2, 3)));

private:
    const Sink& sink_;  // the Communicator's options outlive this
    int rank_ = 0;
};

}  // namespace vmdsm::net
