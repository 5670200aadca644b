#include "net/net_log.h"

#include <unistd.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>

namespace vmdsm::net {

namespace {

// Default sink: one write(2) per line, formatted in a fixed buffer.
void writeStderr(int rank, std::string_view line) {
    char buf[768];
    int n = std::snprintf(buf, sizeof buf, "vmdsm net[%d]: %.*s\n", rank, int(line.size()),
                          line.data());
    if (n > 0) {
        ssize_t ignored = ::write(2, buf, size_t(std::min(n, int(sizeof buf) - 1)));
        (void)ignored;
    }
}

}  // namespace

void NetLog::operator()(const char* fmt, ...) const {
    char buf[640];
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (sink_)
        sink_(buf);
    else
        writeStderr(rank_, buf);
}

}  // namespace vmdsm::net
