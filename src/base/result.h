// Result<T>: a value or an error, for every function that touches the kernel, a file or a socket
// (docs/design.md, "Errors"). An Error carries a message that names the file, peer or page and the
// reason, and a coarse ErrorCode a caller can branch on (retry on kTimeout, tell the user the
// secret is wrong on kAuth) instead of parsing the message or asking for a side channel.
//
// Thread safety: plain value types. No exceptions are thrown by this header.
#pragma once

#include <cassert>
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>

namespace vmdsm {

// What kind of failure an Error is. Small on purpose: a code exists when some caller acts on it
// differently; everything else is kUnknown and the message says what happened.
enum class ErrorCode : uint8_t {
    kUnknown,          // no caller needs to tell this failure apart
    kInvalidArgument,  // the caller's input (a flag, a field, a size) is wrong
    kNotFound,         // a file, key, peer or brick that does not exist
    kTimeout,          // a deadline passed before the other side answered
    kRefused,          // the other side is there but said no (connection refused, EACCES)
    kAuth,             // authentication failed: a wrong or missing shared secret
    kCorrupt,          // data that is there but malformed (bad header, checksum, truncated)
    kIo,               // the kernel failed a read or write
    kCancelled,        // stopped on purpose (Ctrl-C, shutdown, a peer left)
    kUnavailable,      // missing kernel feature or resource (no userfaultfd, out of memory)
};

// "timeout", "not found", ...: for logs and test messages.
constexpr std::string_view errorCodeName(ErrorCode c) {
    switch (c) {
        case ErrorCode::kUnknown: return "unknown";
        case ErrorCode::kInvalidArgument: return "invalid argument";
        case ErrorCode::kNotFound: return "not found";
        case ErrorCode::kTimeout: return "timeout";
        case ErrorCode::kRefused: return "refused";
        case ErrorCode::kAuth: return "authentication failed";
        case ErrorCode::kCorrupt: return "corrupt";
        case ErrorCode::kIo: return "I/O error";
        case ErrorCode::kCancelled: return "cancelled";
        case ErrorCode::kUnavailable: return "unavailable";
    }
    return "unknown";
}

// The message comes first so that Error{message} keeps working.
struct Error {
    std::string message;
    ErrorCode code = ErrorCode::kUnknown;
};

inline std::string toStringPart(const std::string& s) { return s; }
inline std::string toStringPart(std::string_view s) { return std::string(s); }
inline std::string toStringPart(const char* s) { return s; }
inline std::string toStringPart(char c) { return std::string(1, c); }
template <typename T>
    requires std::is_arithmetic_v<T>
std::string toStringPart(T v) {
    return std::to_string(v);
}

// Makes an Error from pieces: fail("reading ", path, ": ", errnoText(e)). The code is kUnknown.
template <typename... Parts>
Error fail(Parts&&... parts) {
    std::string s;
    ((s += toStringPart(std::forward<Parts>(parts))), ...);
    return Error{std::move(s)};
}

// The same with a code: fail(ErrorCode::kTimeout, "peer ", rank, ": no answer in ", ms, " ms").
template <typename... Parts>
Error fail(ErrorCode code, Parts&&... parts) {
    Error e = fail(std::forward<Parts>(parts)...);
    e.code = code;
    return e;
}

// `cause` with context in front, keeping its code: prefixed(st.error(), path, ": ").
template <typename... Parts>
Error prefixed(const Error& cause, Parts&&... parts) {
    Error e = fail(std::forward<Parts>(parts)...);
    e.message += cause.message;
    e.code = cause.code;
    return e;
}

template <typename T>
class [[nodiscard]] Result {
public:
    Result(T value) : v_(std::move(value)) {}
    Result(Error error) : v_(std::move(error)) {}

    bool ok() const { return v_.index() == 0; }
    explicit operator bool() const { return ok(); }

    T& value() & {
        assert(ok());
        return std::get<0>(v_);
    }
    const T& value() const& {
        assert(ok());
        return std::get<0>(v_);
    }
    T&& value() && {
        assert(ok());
        return std::get<0>(std::move(v_));
    }
    T* operator->() { return &value(); }
    const T* operator->() const { return &value(); }
    T& operator*() & { return value(); }
    const T& operator*() const& { return value(); }

    const Error& error() const {
        assert(!ok());
        return std::get<1>(v_);
    }
    const std::string& message() const { return error().message; }
    // kUnknown for a value as well as for an uncoded error; test ok() first.
    ErrorCode code() const { return ok() ? ErrorCode::kUnknown : error().code; }

private:
    std::variant<T, Error> v_;
};

// Status: a Result with no value.
class [[nodiscard]] Status {
public:
    Status() = default;
    Status(Error error) : error_(std::move(error)), failed_(true) {}
    static Status Ok() { return {}; }

    bool ok() const { return !failed_; }
    explicit operator bool() const { return ok(); }
    const std::string& message() const { return error_.message; }
    ErrorCode code() const { return error_.code; }  // kUnknown when ok()
    const Error& error() const { return error_; }

private:
    Error error_;
    bool failed_ = false;
};

}  // namespace vmdsm

// Propagates a failed Status/Result from the current function.
#define VMDSM_TRY(expr)                                   \
    do {                                                  \
        auto&& vmdsm_try_ = (expr);                       \
        if (!vmdsm_try_.ok()) return vmdsm_try_.error();  \
    } while (0)
