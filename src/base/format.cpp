#include "base/format.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace vmdsm::base {

namespace {

constexpr const char* kUnits[] = {"B", "KiB", "MiB", "GiB", "TiB"};
constexpr int kLastUnit = 4;

// Divides by 1024 until the value is below 1024 or the unit is TiB.
int scale(double& v) {
    int u = 0;
    while (v >= 1024 && u < kLastUnit) {
        v /= 1024;
        ++u;
    }
    return u;
}

}  // namespace

std::string formatBytes(double bytes, int decimals) {
    int u = scale(bytes);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f %s", u == 0 ? 0 : decimals, bytes, kUnits[u]);
    return buf;
}

std::string formatBytesExact(uint64_t bytes) {
    double v = double(bytes);
    const int u = scale(v);
    const bool whole = u == 0 || std::fabs(v - std::round(v)) < 1e-9;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f %s", whole ? 0 : 2, v, kUnits[u]);
    return buf;
}

std::string formatMiB(uint64_t bytes, int decimals) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f MiB", decimals, double(bytes) / double(1 << 20));
    return buf;
}

Result<uint64_t> parseBytes(std::string_view text) {
    std::string s;
    for (char c : text) s += char(std::tolower(static_cast<unsigned char>(c)));
    auto trim = [&] {
        while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
        size_t i = 0;
        while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
        s.erase(0, i);
    };
    trim();
    const std::string shown(text);
    auto bad = [&] {
        return fail(ErrorCode::kInvalidArgument, "'", shown,
                    "' is not a byte size (e.g. 4096, 32k, 256M, 1G)");
    };
    if (s.empty()) return fail(ErrorCode::kInvalidArgument, "empty byte size");
    if (s.size() > 2 && s.ends_with("ib"))
        s.resize(s.size() - 2);
    else if (s.size() > 1 && s.back() == 'b')
        s.pop_back();
    uint64_t mult = 1;
    switch (s.back()) {
        case 'k': mult = uint64_t(1) << 10; break;
        case 'm': mult = uint64_t(1) << 20; break;
        case 'g': mult = uint64_t(1) << 30; break;
        case 't': mult = uint64_t(1) << 40; break;
        default: break;
    }
    if (mult != 1) {
        s.pop_back();
        trim();
    } else if (shown.find_first_of("iI") != std::string::npos) {
        return bad();  // "5ib": a suffix with no unit
    }
    if (s.empty()) return bad();
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0' || !(v >= 0) || !std::isfinite(v)) return bad();
    const double bytes = v * double(mult);
    if (bytes > 1.8e19) return fail(ErrorCode::kInvalidArgument, "'", shown, "' is too large");
    return uint64_t(std::llround(bytes));
}

}  // namespace vmdsm::base
