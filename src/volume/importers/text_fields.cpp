#include "volume/importers/text_fields.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "base/fd_io.h"

namespace vmdsm::volume::text {

namespace {
bool isBlank(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}
}  // namespace

std::string_view trim(std::string_view s) {
    while (!s.empty() && isBlank(s.front())) s.remove_prefix(1);
    while (!s.empty() && isBlank(s.back())) s.remove_suffix(1);
    return s;
}

std::string lower(std::string_view s) {
    std::string out(s);
    for (char& c : out)
        if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
    return out;
}

std::vector<std::string_view> splitWhitespace(std::string_view s) {
    std::vector<std::string_view> out;
    size_t i = 0;
    while (i < s.size()) {
        while (i < s.size() && isBlank(s[i])) ++i;
        size_t j = i;
        while (j < s.size() && !isBlank(s[j])) ++j;
        if (j > i) out.push_back(s.substr(i, j - i));
        i = j;
    }
    return out;
}

bool startsWith(std::string_view s, std::string_view prefix) {
    return s.size() >= prefix.size() && s.substr(0, prefix.size()) == prefix;
}

bool endsWith(std::string_view s, std::string_view suffix) {
    return s.size() >= suffix.size() && lower(s.substr(s.size() - suffix.size())) == lower(suffix);
}

Result<uint64_t> parseUint(std::string_view t) {
    t = trim(t);
    if (!t.empty() && t.front() == '+') t.remove_prefix(1);
    uint64_t v = 0;
    auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec == std::errc::result_out_of_range)
        return fail("'", t, "' is too large (overflows 64 bits)");
    if (t.empty() || ec != std::errc() || p != t.data() + t.size())
        return fail("'", t, "' is not an unsigned integer");
    return v;
}

Result<int64_t> parseInt(std::string_view t) {
    t = trim(t);
    if (!t.empty() && t.front() == '+') t.remove_prefix(1);
    int64_t v = 0;
    auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec == std::errc::result_out_of_range) return fail("'", t, "' overflows 64 bits");
    if (t.empty() || ec != std::errc() || p != t.data() + t.size())
        return fail("'", t, "' is not an integer");
    return v;
}

Result<double> parseDouble(std::string_view t, bool allowNonFinite) {
    t = trim(t);
    if (!t.empty() && t.front() == '+') t.remove_prefix(1);
    double v = 0;
    auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (t.empty() || (ec != std::errc() && ec != std::errc::result_out_of_range) ||
        p != t.data() + t.size())
        return fail("'", t, "' is not a number");
    if (ec == std::errc::result_out_of_range) {
        // from_chars leaves v alone: tell underflow (fine, ~0) from overflow (an error).
        const double s = std::strtod(std::string(t).c_str(), nullptr);
        if (std::isinf(s)) return fail("'", t, "' is out of range");
        v = s;
    }
    if (!allowNonFinite && !std::isfinite(v)) return fail("'", t, "' is not a finite number");
    return v;
}

std::optional<Line> lineAt(std::string_view buf, uint64_t pos) {
    if (pos >= buf.size()) return std::nullopt;
    Line l;
    l.begin = pos;
    const size_t nl = buf.find('\n', pos);
    if (nl == std::string_view::npos) {
        l.text = buf.substr(pos);
        l.next = buf.size();
    } else {
        l.text = buf.substr(pos, nl - pos);
        l.next = nl + 1;
        l.terminated = true;
    }
    if (!l.text.empty() && l.text.back() == '\r') l.text.remove_suffix(1);
    return l;
}

Result<std::string> readFilePrefix(const std::string& path, uint64_t maxBytes) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) return fail(path, ": no such file");
    if (std::filesystem::is_directory(path, ec)) return fail(path, ": is a directory, not a file");
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return fail(path, ": cannot open: ", std::strerror(errno));
    // No larger a buffer than the file: headers are read with limits of megabytes (NRRD 4 MiB)
    // but are mostly a few hundred bytes, and zeroing the limit cost more than the read.
    struct stat st {};
    if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode))
        maxBytes = std::min(maxBytes, uint64_t(st.st_size));
    std::string out(maxBytes, '\0');
    auto got = base::preadUpTo(fd, out.data(), maxBytes, 0, path);
    ::close(fd);
    if (!got) return got.error();
    out.resize(*got);
    return out;
}

std::string resolveBeside(const std::string& path, const std::string& rel) {
    std::filesystem::path r(rel);
    if (r.is_absolute()) return rel;
    std::filesystem::path p(path);
    return (p.has_parent_path() ? p.parent_path() / r : r).string();
}

}  // namespace vmdsm::volume::text
