#include "volume/series_inputs.h"

#include <glob.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdio>
#include <filesystem>
#include <optional>

namespace vmdsm::volume {

namespace fs = std::filesystem;

namespace {

constexpr size_t kMaxTimesteps = 100000;

bool exists(const std::string& p) {
    std::error_code ec;
    return fs::exists(p, ec);
}

bool hasGlobChars(const std::string& s) { return s.find_first_of("*?[") != std::string::npos; }

Result<int> parseInt(std::string_view s, std::string_view spec) {
    int v = 0;
    auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (s.empty() || ec != std::errc() || end != s.data() + s.size())
        return fail("--timesteps '", spec, "': '", s, "' is not an integer (FIRST:LAST[:STEP])");
    return v;
}

// The position and length of the one %d conversion, or an error.
struct Conversion {
    size_t pos = 0, len = 0;
};
Result<Conversion> findConversion(const std::string& p) {
    std::optional<Conversion> found;
    for (size_t i = 0; i < p.size(); ++i) {
        if (p[i] != '%') continue;
        if (i + 1 < p.size() && p[i + 1] == '%') {
            ++i;
            continue;
        }
        size_t j = i + 1;
        while (j < p.size() && std::isdigit(uint8_t(p[j]))) ++j;
        if (j >= p.size() || p[j] != 'd')
            return fail(p, ": a pattern takes one %d conversion (or %0Nd); found '",
                        p.substr(i, std::min<size_t>(j + 1, p.size()) - i), "'");
        if (found) return fail(p, ": a pattern takes one %d conversion, this one has several");
        found = Conversion{i, j + 1 - i};
        i = j;
    }
    if (!found) return fail(p, ": no %d conversion in the pattern");
    return *found;
}

}  // namespace

bool naturalLess(const std::string& a, const std::string& b) {
    size_t i = 0, j = 0;
    while (i < a.size() && j < b.size()) {
        if (std::isdigit(uint8_t(a[i])) && std::isdigit(uint8_t(b[j]))) {
            size_t i2 = i, j2 = j;
            while (i2 < a.size() && a[i2] == '0') ++i2;
            while (j2 < b.size() && b[j2] == '0') ++j2;
            size_t ie = i2, je = j2;
            while (ie < a.size() && std::isdigit(uint8_t(a[ie]))) ++ie;
            while (je < b.size() && std::isdigit(uint8_t(b[je]))) ++je;
            if (ie - i2 != je - j2) return ie - i2 < je - j2;
            const int c = a.compare(i2, ie - i2, b, j2, je - j2);
            if (c != 0) return c < 0;
            i = ie;
            j = je;
        } else {
            if (a[i] != b[j]) return uint8_t(a[i]) < uint8_t(b[j]);
            ++i;
            ++j;
        }
    }
    return a.size() - i < b.size() - j || (a.size() - i == b.size() - j && a < b);
}

Result<std::vector<int>> parseTimesteps(std::string_view spec) {
    std::vector<std::string_view> parts;
    size_t start = 0;
    for (size_t i = 0; i <= spec.size(); ++i)
        if (i == spec.size() || spec[i] == ':') {
            parts.push_back(spec.substr(start, i - start));
            start = i + 1;
        }
    if (parts.size() > 3) return fail("--timesteps '", spec, "': expected FIRST:LAST[:STEP]");
    std::vector<int> v;
    for (auto p : parts) {
        auto n = parseInt(p, spec);
        if (!n) return n.error();
        v.push_back(*n);
    }
    const int first = v[0], last = v.size() > 1 ? v[1] : v[0], step = v.size() > 2 ? v[2] : 1;
    if (first < 0) return fail("--timesteps '", spec, "': timesteps are not negative");
    if (step < 1) return fail("--timesteps '", spec, "': STEP must be at least 1");
    if (last < first) return fail("--timesteps '", spec, "': LAST is before FIRST");
    if (uint64_t(last - first) / uint64_t(step) + 1 > kMaxTimesteps)
        return fail("--timesteps '", spec, "': more than ", kMaxTimesteps, " timesteps");
    std::vector<int> out;
    for (int64_t t = first; t <= last; t += step) out.push_back(int(t));
    return out;
}

bool isPattern(const std::string& arg) {
    for (size_t i = 0; i < arg.size(); ++i)
        if (arg[i] == '%') {
            if (i + 1 < arg.size() && arg[i + 1] == '%') {
                ++i;
                continue;
            }
            return true;
        }
    return false;
}

Result<std::string> expandPattern(const std::string& pattern, int t) {
    auto c = findConversion(pattern);
    if (!c) return c.error();
    const std::string spec = pattern.substr(c->pos, c->len);
    char num[64];
    std::snprintf(num, sizeof num, spec.c_str(), t);
    std::string out;
    for (size_t i = 0; i < pattern.size(); ++i) {
        if (i == c->pos) {
            out += num;
            i += c->len - 1;
        } else if (pattern[i] == '%' && i + 1 < pattern.size() && pattern[i + 1] == '%') {
            out += '%';
            ++i;
        } else {
            out += pattern[i];
        }
    }
    return out;
}

Result<std::vector<SeriesInput>> expandSeriesInputs(const std::vector<std::string>& args,
                                                    const std::string& timesteps) {
    if (args.empty()) return fail("no input");
    std::vector<int> ts;
    if (!timesteps.empty()) {
        auto r = parseTimesteps(timesteps);
        if (!r) return r.error();
        ts = std::move(*r);
    }
    std::vector<SeriesInput> out;
    // A pattern: one argument with a %d conversion that is not itself a file.
    if (args.size() == 1 && isPattern(args[0]) && !exists(args[0])) {
        if (ts.empty())
            return fail(args[0], ": a printf pattern needs --timesteps FIRST:LAST[:STEP]");
        std::vector<std::string> missing;
        for (int t : ts) {
            auto p = expandPattern(args[0], t);
            if (!p) return p.error();
            if (!exists(*p)) missing.push_back(*p + " (timestep " + std::to_string(t) + ")");
            out.push_back({*p, t});
        }
        if (!missing.empty()) {
            std::string list;
            for (size_t i = 0; i < missing.size() && i < 5; ++i)
                list += (i ? ", " : "") + missing[i];
            if (missing.size() > 5) list += ", ...";
            return fail(args[0], " --timesteps ", timesteps, ": ", missing.size(), " of ",
                        ts.size(), " files do not exist: ", list);
        }
        return out;
    }
    // A list, in which each argument that is not a file but has glob characters is a glob.
    std::vector<std::string> paths;
    bool globbed = false;
    for (const std::string& a : args) {
        if (exists(a) || !hasGlobChars(a)) {
            paths.push_back(a);
            continue;
        }
        globbed = true;
        glob_t g{};
        const int rc = ::glob(a.c_str(), GLOB_ERR, nullptr, &g);
        std::vector<std::string> matches;
        if (rc == 0)
            for (size_t i = 0; i < g.gl_pathc; ++i) matches.emplace_back(g.gl_pathv[i]);
        ::globfree(&g);
        if (rc == GLOB_NOMATCH || (rc == 0 && matches.empty()))
            return fail("'", a, "' matches no file");
        if (rc != 0) return fail("'", a, "': cannot read the directories it names");
        std::sort(matches.begin(), matches.end(), naturalLess);
        paths.insert(paths.end(), matches.begin(), matches.end());
    }
    // One ordinary input (perhaps a 4-D file; the caller applies --timesteps to its volumes).
    if (paths.size() == 1 && !globbed) return out;
    if (!ts.empty() && ts.size() != paths.size())
        return fail("--timesteps ", timesteps, " gives ", ts.size(), " timesteps for ",
                    paths.size(), " inputs");
    for (size_t i = 0; i < paths.size(); ++i) {
        if (!exists(paths[i]))
            return fail(paths[i], ": no such file (input ", i + 1, " of ", paths.size(), ")");
        out.push_back({paths[i], ts.empty() ? int(i) : ts[i]});
    }
    return out;
}

}  // namespace vmdsm::volume
