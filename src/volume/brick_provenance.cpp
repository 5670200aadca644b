#include "volume/brick_provenance.h"

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <string>

#include "volume/bricker.h"

namespace vmdsm::volume {

namespace {

// JSON strings must be UTF-8: bytes that are not become '?'.
std::string utf8(const std::string& s) {
    std::string out;
    out.reserve(s.size());
    for (size_t i = 0; i < s.size();) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        size_t n = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
        bool ok = n > 0 && i + n <= s.size();
        for (size_t k = 1; ok && k < n; ++k) ok = (static_cast<unsigned char>(s[i + k]) >> 6) == 2;
        if (ok && c >= 0x20) {
            out.append(s, i, n);
            i += n;
        } else if (ok && (c == '\t' || c == '\n')) {
            out.push_back(' ');
            ++i;
        } else {
            out.push_back('?');
            ++i;
        }
    }
    return out;
}

nlohmann::json sanitizeImpl(const nlohmann::json& j) {
    if (j.is_string()) return utf8(j.get<std::string>());
    if (j.is_array()) {
        nlohmann::json a = nlohmann::json::array();
        for (const auto& e : j) a.push_back(sanitizeImpl(e));
        return a;
    }
    if (j.is_object()) {
        nlohmann::json o = nlohmann::json::object();
        for (auto it = j.begin(); it != j.end(); ++it) o[utf8(it.key())] = sanitizeImpl(it.value());
        return o;
    }
    return j;
}

std::string isoTimeNow() {
    std::time_t t = std::time(nullptr);
    std::tm tm{};
    ::gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return buf;
}

}  // namespace

nlohmann::json sanitizeUtf8(const nlohmann::json& j) { return sanitizeImpl(j); }

nlohmann::json brickProvenance(const ImportSource& src, const BrickerOptions& opt,
                               const MemoryPlan& plan, unsigned threads) {
    nlohmann::json prov = nlohmann::json::object();
    auto absolute = [](const std::string& p) {
        std::error_code ec;
        auto a = std::filesystem::absolute(p, ec);
        return ec ? p : a.lexically_normal().string();
    };
    prov["source"] = absolute(src.headerPath);
    if (src.dataPath != src.headerPath) prov["data_file"] = absolute(src.dataPath);
    prov["format"] = src.format;
    prov["created"] = isoTimeNow();
    prov["input"] = src.toJson();
    prov["bricker"] = {{"threads", threads},
                       {"memory_bound", opt.memoryBytes},
                       {"memory_planned", plan.totalBytes()},
                       {"program_bytes", std::max(opt.programBytes, kProgramAllowance)},
                       {"slab_buffers", plan.slabBuffers},
                       {"slab_bytes", plan.slabBytes}};
    if (opt.nanTo) prov["non_finite_mapped_to"] = double(*opt.nanTo);
    for (auto it = opt.provenance.begin(); it != opt.provenance.end(); ++it)
        prov[it.key()] = it.value();
    return sanitizeUtf8(prov);
}

}  // namespace vmdsm::volume
