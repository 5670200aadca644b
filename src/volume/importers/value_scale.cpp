#include "volume/importers/value_scale.h"

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "volume/importers/voxel_stream.h"
#include "volume/sample_conversion.h"

namespace vmdsm::volume {

namespace {

constexpr uint64_t kChunkSamples = uint64_t(1) << 17;  // 1 MiB of float64 out

std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

// The range of a sample type's values.
void typeRange(SampleType t, double& lo, double& hi) {
    dispatchSample(t, [&](auto src, auto) {
        using S = decltype(src);
        lo = double(std::numeric_limits<S>::lowest());
        hi = double(std::numeric_limits<S>::max());
        return 0;
    });
}

template <typename Out>
void put(uint8_t* p, Out v) {
    std::memcpy(p, &v, sizeof v);
}

class ScaledSource final : public ByteSource {
public:
    ScaledSource(const ImportSource& raw, std::unique_ptr<VoxelStream> in, SampleType out,
                 double slope, double intercept)
        : raw_(raw), in_(std::move(in)), out_(out), slope_(slope), intercept_(intercept),
          left_(raw.voxelCount()) {}

    Result<uint64_t> readSome(void* dst, uint64_t n) override {
        const uint64_t outSize = sampleSize(out_);
        if (pos_ == buf_.size()) {
            if (left_ == 0) {
                if (!finished_) {
                    finished_ = true;
                    VMDSM_TRY(in_->finish());
                }
                return uint64_t(0);
            }
            const uint64_t k = std::min(left_, kChunkSamples);
            const uint64_t inSize = sampleSize(raw_.sampleType);
            in_buf_.resize(k * inSize);
            VMDSM_TRY(in_->read(in_buf_.data(), in_buf_.size()));
            buf_.resize(k * outSize);
            const bool swap = (in_->byteOrder() == ByteOrder::kLittle) !=
                              (std::endian::native == std::endian::little);
            dispatchSample(raw_.sampleType, [&](auto src, auto) {
                using S = decltype(src);
                for (uint64_t i = 0; i < k; ++i) {
                    const uint8_t* p = in_buf_.data() + i * inSize;
                    const double v = double(swap ? load<S, true>(p) : load<S, false>(p));
                    const double y = v * slope_ + intercept_;
                    uint8_t* o = buf_.data() + i * outSize;
                    switch (out_) {
                        case SampleType::kUint8: put(o, uint8_t(y)); break;
                        case SampleType::kUint16: put(o, uint16_t(y)); break;
                        case SampleType::kInt16: put(o, int16_t(y)); break;
                        case SampleType::kInt32: put(o, int32_t(y)); break;
                        default: put(o, y); break;
                    }
                }
                return 0;
            });
            left_ -= k;
            pos_ = 0;
        }
        const uint64_t k = std::min<uint64_t>(n, buf_.size() - pos_);
        std::memcpy(dst, buf_.data() + pos_, k);
        pos_ += k;
        return k;
    }
    uint64_t inputBytes() const override { return in_->inputBytes(); }

private:
    ImportSource raw_;
    std::unique_ptr<VoxelStream> in_;
    SampleType out_;
    double slope_, intercept_;
    uint64_t left_;  // input voxels not yet read
    std::vector<uint8_t> in_buf_, buf_;
    uint64_t pos_ = 0;
    bool finished_ = false;
};

}  // namespace

Status applyValueScale(ImportSource& s, double slope, double intercept, const std::string& from) {
    const std::string& who = s.headerPath.empty() ? s.dataPath : s.headerPath;
    if (s.decoder) return fail(who, ": internal: value scaling over a decoder");
    if (!std::isfinite(slope) || slope == 0 || !std::isfinite(intercept))
        return fail(who, ": ", from, ": slope ", num(slope), ", intercept ", num(intercept),
                    " is not a usable scale");
    SampleType out = SampleType::kFloat64;
    std::string why = "not integral, so float64 computed in double and stored as float32";
    const bool integral = slope == std::floor(slope) && intercept == std::floor(intercept) &&
                          std::fabs(slope) <= 1e6 && std::fabs(intercept) <= 1e9;
    if (!isFloatSample(s.sampleType) && integral) {
        double lo, hi;
        typeRange(s.sampleType, lo, hi);
        const double a = lo * slope + intercept, b = hi * slope + intercept;
        const double mn = std::min(a, b), mx = std::max(a, b);
        if (mn >= 0 && mx <= 255) out = SampleType::kUint8;
        else if (mn >= 0 && mx <= 65535) out = SampleType::kUint16;
        else if (mn >= -32768 && mx <= 32767) out = SampleType::kInt16;
        else if (mn >= -2147483648.0 && mx <= 2147483647.0) out = SampleType::kInt32;
        if (out != SampleType::kFloat64)
            why = "integral, values in [" + num(mn) + ", " + num(mx) + "]: " +
                  std::string(sampleTypeName(out));
        else
            why = "integral but beyond int32, so float64 stored as float32";
    }
    const ImportSource raw = s;
    s.sampleType = out;
    s.byteOrder = std::endian::native == std::endian::little ? ByteOrder::kLittle : ByteOrder::kBig;
    s.decoderBytes = 2 * kChunkSamples * 8 + (uint64_t(2) << 20);  // the chunks and the stream
    s.codec = "scaled " + raw.describe();
    s.decoder = [raw, out, slope, intercept]() -> Result<std::unique_ptr<ByteSource>> {
        auto in = VoxelStream::open(raw);
        if (!in) return in.error();
        return std::unique_ptr<ByteSource>(
            std::make_unique<ScaledSource>(raw, std::move(in.value()), out, slope, intercept));
    };
    s.valueScale = ValueScale{slope, intercept, from, false};
    s.notes.push_back(from + " applied: stored = " + num(slope) + " · value + " + num(intercept) +
                      " (" + why + ")");
    return {};
}

}  // namespace vmdsm::volume
