// JsonReader: checked, typed reading of one JSON object (scene files, session files, viewer
// messages, dataset headers) whose errors name the field by its path: "camera.fov: expected a
// number, got string", "lights[1].type: missing", "camera: unknown field \"fvo\" (known: eye,
// target, up, fov)".
//
// A reader is a view: it refers to a json value owned by the caller, which must outlive it, and
// to a path string it owns. It never throws (nlohmann's own accessors are only called after the
// type has been checked).
//
// Supported value types for get/optional/read: bool, every arithmetic type (numbers must be
// finite; integer types take whole numbers, 3.0 too, within the type's range), std::string,
// std::array<arithmetic, N> (an array of exactly N such values).
//
// Thread safety: const methods only; safe wherever reading the underlying json is.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <type_traits>

#include "base/result.h"

namespace vmdsm::base {

// "camera" + "fov" -> "camera.fov"; "" + "fov" -> "fov".
std::string jsonPath(std::string_view parent, std::string_view key);
// "lights" + 2 -> "lights[2]".
std::string jsonPath(std::string_view parent, size_t index);

// `text` parsed, or "<name>: not valid JSON: <parser message>" (code kInvalidArgument).
Result<nlohmann::json> parseJson(std::string_view text, std::string_view name);

// "<path>: expected <what>, got <type>" with code kInvalidArgument (path "" reads "value").
Error jsonTypeError(std::string_view path, std::string_view what, const nlohmann::json& got);

namespace json_detail {
template <typename T>
struct IsStdArray : std::false_type {};
template <typename U, size_t N>
struct IsStdArray<std::array<U, N>> : std::true_type {};
}  // namespace json_detail

// One value as T, naming `path` on failure (the value-level check JsonReader uses).
template <typename T>
Result<T> readJson(const nlohmann::json& v, std::string_view path) {
    if constexpr (std::is_same_v<T, bool>) {
        if (!v.is_boolean()) return jsonTypeError(path, "true or false", v);
        return v.get<bool>();
    } else if constexpr (std::is_floating_point_v<T>) {
        if (!v.is_number()) return jsonTypeError(path, "a number", v);
        const double d = v.get<double>();
        if (!std::isfinite(d) || std::fabs(d) > double(std::numeric_limits<T>::max()))
            return fail(ErrorCode::kInvalidArgument, path.empty() ? "value" : path,
                        ": not a finite number");
        return T(d);
    } else if constexpr (std::is_integral_v<T>) {
        using L = std::numeric_limits<T>;
        auto range = [&](auto x) -> Error {
            return fail(ErrorCode::kInvalidArgument, path.empty() ? "value" : path, ": ", x,
                        " is outside [", L::min(), ", ", L::max(), "]");
        };
        if (v.is_number_unsigned()) {
            const uint64_t u = v.get<uint64_t>();
            if (u > uint64_t(L::max())) return range(u);
            return T(u);
        }
        if (v.is_number_integer()) {
            const int64_t s = v.get<int64_t>();
            if ((std::is_unsigned_v<T> && s < 0) ||
                (std::is_signed_v<T> && (s < int64_t(L::min()) || s > int64_t(L::max()))))
                return range(s);
            return T(s);
        }
        if (v.is_number_float()) {
            // 3.0 from JavaScript is an integer; 3.5 is not.
            const double d = v.get<double>();
            if (!std::isfinite(d) || d != std::floor(d)) return jsonTypeError(path, "an integer", v);
            if (d < double(L::min()) || d > double(L::max())) return range(d);
            return T(d);
        }
        return jsonTypeError(path, "an integer", v);
    } else if constexpr (std::is_same_v<T, std::string>) {
        if (!v.is_string()) return jsonTypeError(path, "a string", v);
        return v.get<std::string>();
    } else if constexpr (json_detail::IsStdArray<T>::value) {
        constexpr size_t N = std::tuple_size_v<T>;
        if (!v.is_array() || v.size() != N)
            return jsonTypeError(path, "an array of " + std::to_string(N) + " values", v);
        T out{};
        for (size_t i = 0; i < N; ++i) {
            auto e = readJson<typename T::value_type>(v[i], jsonPath(path, i));
            if (!e) return e.error();
            out[i] = *e;
        }
        return out;
    } else {
        static_assert(sizeof(T) == 0, "readJson: unsupported type");
    }
}

class JsonReader {
public:
    // `v` must be an object: "<path>: expected an object, got array" otherwise. `path` "" is the
    // document root.
    static Result<JsonReader> object(const nlohmann::json& v, std::string path = "");
    // A temporary would be gone before the reader is used.
    static Result<JsonReader> object(nlohmann::json&& v, std::string path = "") = delete;

    const std::string& path() const { return path_; }
    const nlohmann::json& json() const { return *j_; }
    std::string pathOf(std::string_view key) const { return jsonPath(path_, key); }

    bool has(std::string_view key) const { return find(key) != nullptr; }
    // The member, or nullptr if absent.
    const nlohmann::json* find(std::string_view key) const;

    // Every key must be in `known`: `<path>: unknown field "k" (known: a, b)`. Catches typos
    // that would otherwise silently keep a default.
    Status onlyKeys(std::initializer_list<std::string_view> known) const;

    // A required member: "<path>.<key>: missing" if absent.
    template <typename T>
    Result<T> get(std::string_view key) const {
        const nlohmann::json* v = find(key);
        if (!v) return missing(key);
        return readJson<T>(*v, pathOf(key));
    }

    // An optional member into `out`: absent leaves `out` as it was (the default); present but
    // of the wrong type is an error.
    template <typename T>
    Status optional(std::string_view key, T& out) const {
        const nlohmann::json* v = find(key);
        if (!v) return {};
        auto r = readJson<T>(*v, pathOf(key));
        if (!r) return r.error();
        out = std::move(*r);
        return {};
    }

    // A required member that is itself an object.
    Result<JsonReader> child(std::string_view key) const;
    // A required member that is an array (its elements are then read with readJson or
    // JsonReader::object, with jsonPath(pathOf(key), i) as their path).
    Result<const nlohmann::json*> array(std::string_view key) const;

    Error missing(std::string_view key) const;

private:
    JsonReader(const nlohmann::json& j, std::string path) : j_(&j), path_(std::move(path)) {}

    const nlohmann::json* j_;
    std::string path_;
};

}  // namespace vmdsm::base
