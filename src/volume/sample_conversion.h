// Sample conversion for the bricker (bricker.h): one input sample read in either byte order,
// converted to the stored type with the checks bricker.h documents (NaN/Inf refused or mapped,
// int32/uint32 exact in float32, float64 within float32's range), and the dispatch from the
// input's sample type to its (source, stored) type pair. Header-only and stateless: called on
// the bricker's worker threads in the innermost loop, so everything here inlines.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <type_traits>

#include "volume/importers/import_source.h"

namespace vmdsm::volume {

template <typename T, bool kSwap>
T load(const uint8_t* p) {
    T v;
    if constexpr (sizeof(T) == 1 || !kSwap) {
        std::memcpy(&v, p, sizeof(T));
    } else {
        using U = std::conditional_t<sizeof(T) == 2, uint16_t,
                                     std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>>;
        U u;
        std::memcpy(&u, p, sizeof(U));
        if constexpr (sizeof(T) == 2) u = __builtin_bswap16(u);
        else if constexpr (sizeof(T) == 4) u = __builtin_bswap32(u);
        else u = __builtin_bswap64(u);
        std::memcpy(&v, &u, sizeof(U));
    }
    return v;
}

enum class BadValue { kNone, kNonFinite, kInexact, kRange };

// Source sample → stored value. Returns kNone, or why the value cannot be stored.
template <typename Src, typename Dst>
inline BadValue convert(Src v, Dst& out, const std::optional<float>& nanTo, uint64_t& mapped) {
    if constexpr (std::is_same_v<Src, float> || std::is_same_v<Src, double>) {
        if (!std::isfinite(v)) {
            if (!nanTo) return BadValue::kNonFinite;
            out = *nanTo;
            ++mapped;
            return BadValue::kNone;
        }
        if constexpr (std::is_same_v<Src, double>) {
            if (std::fabs(v) > double(std::numeric_limits<float>::max())) return BadValue::kRange;
        }
        out = Dst(v);
        return BadValue::kNone;
    } else if constexpr (std::is_same_v<Dst, float>) {  // int32 / uint32
        const float f = float(v);
        if (double(f) != double(v)) return BadValue::kInexact;
        out = f;
        return BadValue::kNone;
    } else {
        out = Dst(v);  // same type, or int8 → int16
        return BadValue::kNone;
    }
}

// Calls f(Src{}, Dst{}) for the input's sample type: Src as read, Dst as stored (int8 widens to
// int16, 32-bit integers and float64 narrow to float32).
template <typename F>
decltype(auto) dispatchSample(SampleType t, F&& f) {
    switch (t) {
        case SampleType::kUint8: return f(uint8_t{}, uint8_t{});
        case SampleType::kInt8: return f(int8_t{}, int16_t{});
        case SampleType::kUint16: return f(uint16_t{}, uint16_t{});
        case SampleType::kInt16: return f(int16_t{}, int16_t{});
        case SampleType::kUint32: return f(uint32_t{}, float{});
        case SampleType::kInt32: return f(int32_t{}, float{});
        case SampleType::kFloat32: return f(float{}, float{});
        case SampleType::kFloat64: break;
    }
    return f(double{}, float{});
}

}  // namespace vmdsm::volume
