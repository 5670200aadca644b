// Result<T>: a value or an error message, for every function that touches the kernel, a file
// or a socket (docs/design.md, "Errors"). The message names the file, peer or page and the reason.
//
// Thread safety: plain value type. No exceptions are thrown by this header.
#pragma once

#include <cassert>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>

namespace vmdsm {

struct Error {
    std::string message;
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

// Makes an Error from pieces: fail("reading ", path, ": ", strerror(e)).
template <typename... Parts>
Error fail(Parts&&... parts) {
    std::string s;
    ((s += toStringPart(std::forward<Parts>(parts))), ...);
    return Error{std::move(s)};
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

private:
    std::variant<T, Error> v_;
};

// Status: a Result with no value.
class [[nodiscard]] Status {
public:
    Status() = default;
    Status(Error error) : error_(std::move(error.message)), failed_(true) {}
    static Status Ok() { return {}; }

    bool ok() const { return !failed_; }
    explicit operator bool() const { return ok(); }
    const std::string& message() const { return error_; }
    Error error() const { return Error{error_}; }

private:
    std::string error_;
    bool failed_ = false;
};

}  // namespace vmdsm

// Propagates a failed Status/Result from the current function.
#define VMDSM_TRY(expr)                                   \
    do {                                                  \
        auto&& vmdsm_try_ = (expr);                       \
        if (!vmdsm_try_.ok()) return vmdsm_try_.error();  \
    } while (0)
