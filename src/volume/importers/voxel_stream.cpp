#include "volume/importers/voxel_stream.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "base/fd_io.h"
#include "volume/importers/text_fields.h"

namespace vmdsm::volume {

namespace {

constexpr uint64_t kMaxPread = uint64_t(64) << 20;   // one pread at most
constexpr uint64_t kInflateChunk = uint64_t(1) << 20;  // compressed input per refill
constexpr uint64_t kAsciiChunk = uint64_t(1) << 20;    // ASCII text per read

class Fd {
public:
    explicit Fd(int fd = -1) : fd_(fd) {}
    ~Fd() {
        if (fd_ >= 0) ::close(fd_);
    }
    Fd(const Fd&) = delete;
    Fd& operator=(const Fd&) = delete;
    int get() const { return fd_; }

private:
    int fd_;
};

Result<int> openRead(const std::string& path) {
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return fail(path, ": cannot open: ", std::strerror(errno));
    return fd;
}

// Uncompressed bytes [pos, end) of a file, read with large preads.
class FileSource final : public ByteSource {
public:
    FileSource(std::string path, int fd, uint64_t pos, uint64_t end)
        : path_(std::move(path)), fd_(fd), pos_(pos), end_(end), start_(pos) {
        ::posix_fadvise(fd, off_t(pos), 0, POSIX_FADV_SEQUENTIAL);
    }
    Result<uint64_t> readSome(void* dst, uint64_t n) override {
        n = std::min({n, end_ - pos_, kMaxPread});
        if (n == 0) return uint64_t(0);
        auto r = base::preadSome(fd_.get(), dst, n, pos_, path_);
        if (r.ok()) pos_ += *r;
        return r;
    }
    uint64_t inputBytes() const override { return pos_ - start_; }

private:
    std::string path_;
    Fd fd_;
    uint64_t pos_, end_, start_;
};

// A gzip or zlib stream starting at byte `pos` of a file.
class InflateSource final : public ByteSource {
public:
    InflateSource(std::string path, int fd, uint64_t pos)
        : path_(std::move(path)), fd_(fd), pos_(pos), start_(pos) {
        ::posix_fadvise(fd, off_t(pos), 0, POSIX_FADV_SEQUENTIAL);
        std::memset(&zs_, 0, sizeof zs_);
        // The input buffer by what the file holds after `pos`: a header of a few hundred bytes
        // read through gzip (a .nii.gz's) used to allocate and zero a whole chunk, most of the
        // cost of reading it. Uninitialised: pread fills what is used.
        struct stat st {};
        inSize_ = kInflateChunk;
        if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode)) {
            fileSize_ = uint64_t(st.st_size);
            inSize_ = fileSize_ > pos ? std::min<uint64_t>(kInflateChunk, fileSize_ - pos) : 1;
        }
        in_ = std::make_unique_for_overwrite<Bytef[]>(inSize_);
    }
    ~InflateSource() override {
        if (init_) ::inflateEnd(&zs_);
    }
    Status init() {
        if (::inflateInit2(&zs_, 15 + 32) != Z_OK)  // 15 + 32: zlib or gzip header, detected
            return fail(path_, ": cannot start the zlib decompressor");
        init_ = true;
        return {};
    }
    Result<uint64_t> readSome(void* dst, uint64_t n) override {
        if (ended_ || n == 0) return uint64_t(0);
        zs_.next_out = static_cast<Bytef*>(dst);
        zs_.avail_out = uInt(std::min<uint64_t>(n, UINT_MAX / 2));
        const uInt want = zs_.avail_out;
        while (zs_.avail_out > 0) {
            if (zs_.avail_in == 0 && !fileEof_) VMDSM_TRY(refill());
            if (zs_.avail_in == 0 && fileEof_ && !streamStarted_)
                return fail(path_, ": the compressed data is empty (file truncated?)");
            streamStarted_ = true;
            const int rc = ::inflate(&zs_, Z_NO_FLUSH);
            if (rc == Z_STREAM_END) {
                // gzip allows several members one after the other.
                if (zs_.avail_in == 0 && !fileEof_) VMDSM_TRY(refill());
                if (zs_.avail_in >= 2 && zs_.next_in[0] == 0x1f && zs_.next_in[1] == 0x8b) {
                    ::inflateReset(&zs_);
                    continue;
                }
                ended_ = true;
                trailing_ = zs_.avail_in + (fileSize_ > pos_ ? fileSize_ - pos_ : 0);
                break;
            }
            if (rc == Z_OK) continue;
            if (rc == Z_BUF_ERROR) {  // no progress possible: out of input
                if (zs_.avail_in == 0 && fileEof_)
                    return fail(path_, ": unexpected end of the compressed data after ",
                                produced_ + (want - zs_.avail_out),
                                " decompressed bytes (the file is truncated)");
                continue;
            }
            if (rc == Z_DATA_ERROR || rc == Z_NEED_DICT)
                return fail(path_, ": corrupt compressed data after ",
                            produced_ + (want - zs_.avail_out), " decompressed bytes (zlib: ",
                            zs_.msg ? zs_.msg : "invalid data", ")");
            if (rc == Z_MEM_ERROR) return fail(path_, ": out of memory while decompressing");
            if (rc != Z_OK) return fail(path_, ": zlib error ", rc, " while decompressing");
        }
        const uint64_t got = want - zs_.avail_out;
        produced_ += got;
        return got;
    }
    uint64_t inputBytes() const override { return pos_ - start_ - zs_.avail_in; }
    uint64_t trailingBytes() const override { return trailing_; }
    bool ended() const { return ended_; }

private:
    Status refill() {
        if (fileSize_ == 0) {
            struct stat st {};
            if (::fstat(fd_.get(), &st) == 0) fileSize_ = uint64_t(st.st_size);
        }
        auto r = base::preadSome(fd_.get(), in_.get(), inSize_, pos_, path_);
        if (!r) return r.error();
        if (*r == 0) fileEof_ = true;
        pos_ += *r;
        zs_.next_in = in_.get();
        zs_.avail_in = uInt(*r);
        return {};
    }

    std::string path_;
    Fd fd_;
    uint64_t pos_, start_;
    uint64_t fileSize_ = 0;
    uint64_t inSize_ = 0;
    std::unique_ptr<Bytef[]> in_;
    z_stream zs_;
    bool init_ = false, fileEof_ = false, ended_ = false, streamStarted_ = false;
    uint64_t produced_ = 0, trailing_ = 0;
};

// Whitespace-separated numbers from an underlying source, delivered as binary samples of `type`
// in native byte order.
class AsciiSource final : public ByteSource {
public:
    AsciiSource(std::string path, std::unique_ptr<ByteSource> in, SampleType type)
        : path_(std::move(path)),
          in_(std::move(in)),
          type_(type),
          buf_(std::make_unique_for_overwrite<uint8_t[]>(kAsciiChunk)) {}

    Result<uint64_t> readSome(void* dst, uint64_t n) override {
        const size_t sz = sampleSize(type_);
        uint8_t* out = static_cast<uint8_t*>(dst);
        uint64_t produced = 0;
        while (produced + sz <= n) {
            auto tok = nextToken();
            if (!tok) return tok.error();
            if (tok->empty()) break;  // end of input
            VMDSM_TRY(encode(*tok, out + produced));
            produced += sz;
            ++values_;
        }
        return produced;
    }
    uint64_t inputBytes() const override { return in_->inputBytes(); }
    // Whether any token remains (after the voxels).
    Result<bool> moreTokens() {
        auto tok = nextToken();
        if (!tok) return tok.error();
        return !tok->empty();
    }

private:
    // The next token, or "" at the end. A token may span buffer refills.
    Result<std::string> nextToken() {
        std::string tok;
        for (;;) {
            if (pos_ == len_) {
                auto r = in_->readSome(buf_.get(), kAsciiChunk);
                if (!r) return r.error();
                len_ = *r;
                pos_ = 0;
                if (len_ == 0) return tok;
            }
            const char c = char(buf_[pos_]);
            const bool blank = c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' ||
                               c == '\f' || c == ',';
            if (blank) {
                ++pos_;
                if (!tok.empty()) return tok;
                continue;
            }
            if (c == '\0') return fail(path_, ": NUL byte inside ASCII data (binary data?)");
            tok.push_back(c);
            ++pos_;
            if (tok.size() > 256) return fail(path_, ": ASCII value #", values_, " is too long");
        }
    }
    Status encode(const std::string& tok, uint8_t* out) {
        auto bad = [&](const std::string& why) {
            return fail(path_, ": ASCII value #", values_, " ('", tok, "') ", why);
        };
        if (isFloatSample(type_)) {
            auto v = text::parseDouble(tok, /*allowNonFinite=*/true);
            if (!v) return bad("is not a number");
            if (type_ == SampleType::kFloat32) {
                const float f = float(*v);
                std::memcpy(out, &f, 4);
            } else {
                std::memcpy(out, &*v, 8);
            }
            return {};
        }
        int64_t iv = 0;
        auto i = text::parseInt(tok);
        if (i) {
            iv = *i;
        } else {
            auto d = text::parseDouble(tok);
            if (!d || std::floor(*d) != *d || std::fabs(*d) > 9e18)
                return bad(std::string("is not an integer (type ") +
                           std::string(sampleTypeName(type_)) + ")");
            iv = int64_t(*d);
        }
        auto put = [&](auto tag) -> Status {
            using T = decltype(tag);
            if (iv < int64_t(std::numeric_limits<T>::min()) ||
                iv > int64_t(std::numeric_limits<T>::max()))
                return bad(std::string("is out of range for ") + std::string(sampleTypeName(type_)));
            const T t = T(iv);
            std::memcpy(out, &t, sizeof(T));
            return {};
        };
        switch (type_) {
            case SampleType::kUint8: return put(uint8_t{});
            case SampleType::kInt8: return put(int8_t{});
            case SampleType::kUint16: return put(uint16_t{});
            case SampleType::kInt16: return put(int16_t{});
            case SampleType::kUint32: return put(uint32_t{});
            case SampleType::kInt32: return put(int32_t{});
            default: break;
        }
        return bad("has an unexpected type");
    }

    std::string path_;
    std::unique_ptr<ByteSource> in_;
    SampleType type_;
    // Uninitialised (a small file fills a few bytes of it; zeroing it was most of the cost of
    // reading one).
    std::unique_ptr<uint8_t[]> buf_;
    uint64_t pos_ = 0, len_ = 0, values_ = 0;
};

Result<std::unique_ptr<ByteSource>> openBytes(const ImportSource& s, InflateSource** inflater) {
    auto fd = openRead(s.dataPath);
    if (!fd) return fd.error();
    struct stat st {};
    if (::fstat(*fd, &st) != 0) {
        ::close(*fd);
        return fail(s.dataPath, ": cannot stat: ", std::strerror(errno));
    }
    const uint64_t size = uint64_t(st.st_size);
    if (s.fileOffset > size) {
        ::close(*fd);
        return fail(s.dataPath, ": truncated: the data should start at byte ", s.fileOffset,
                    " but the file has ", size, " bytes");
    }
    if (s.compression == Compression::kGzip) {
        auto inf = std::make_unique<InflateSource>(s.dataPath, *fd, s.fileOffset);
        VMDSM_TRY(inf->init());
        *inflater = inf.get();
        return std::unique_ptr<ByteSource>(std::move(inf));
    }
    return std::unique_ptr<ByteSource>(
        std::make_unique<FileSource>(s.dataPath, *fd, s.fileOffset, size));
}

}  // namespace

Result<std::unique_ptr<VoxelStream>> VoxelStream::open(const ImportSource& s) {
    std::unique_ptr<VoxelStream> vs(new VoxelStream());
    vs->s_ = s;
    if (s.decoder) {
        auto d = s.decoder();
        if (!d) return d.error();
        vs->src_ = std::move(d.value());
        vs->order_ = s.byteOrder;
        return vs;
    }
    InflateSource* inflater = nullptr;
    auto bytes = openBytes(s, &inflater);
    if (!bytes) return bytes.error();
    std::unique_ptr<ByteSource> src = std::move(bytes.value());
    // Skip streamSkip decoded bytes (binary only: a skip counts bytes, not values).
    std::vector<uint8_t> scratch(std::min<uint64_t>(s.streamSkip, 1 << 20));
    for (uint64_t left = s.streamSkip; left > 0;) {
        auto r = src->readSome(scratch.data(), std::min<uint64_t>(left, scratch.size()));
        if (!r) return r.error();
        if (*r == 0)
            return fail(s.dataPath, ": truncated: the data should start ", s.streamSkip,
                        " bytes into the decompressed stream, which has only ",
                        s.streamSkip - left, " bytes");
        left -= *r;
    }
    if (s.encoding == Encoding::kAscii) {
        src = std::make_unique<AsciiSource>(s.dataPath, std::move(src), s.sampleType);
        vs->order_ = std::endian::native == std::endian::little ? ByteOrder::kLittle
                                                                : ByteOrder::kBig;
    } else {
        vs->order_ = s.byteOrder;
    }
    vs->src_ = std::move(src);
    return vs;
}

Status VoxelStream::read(void* dst, uint64_t n) {
    uint8_t* p = static_cast<uint8_t*>(dst);
    const uint64_t total = s_.dataBytes();
    while (n > 0) {
        auto r = src_->readSome(p, n);
        if (!r) return r.error();
        if (*r == 0) {
            const uint64_t voxel = done_ / sampleSize(s_.sampleType);
            const uint64_t x = voxel % s_.dims[0], y = voxel / s_.dims[0] % s_.dims[1],
                           z = voxel / s_.dims[0] / s_.dims[1];
            return fail(s_.dataPath, ": truncated: the data ends after ", done_, " of ", total,
                        " voxel bytes (", s_.dims[0], " x ", s_.dims[1], " x ", s_.dims[2], " ",
                        sampleTypeName(s_.sampleType), "), at voxel (", x, ", ", y, ", ", z, ")");
        }
        p += *r;
        n -= *r;
        done_ += *r;
    }
    return {};
}

Status VoxelStream::finish() {
    if (s_.decoder) {  // one more sample (8 bytes: any type) would be one too many
        uint8_t extra[8];
        auto r = src_->readSome(extra, sizeof extra);
        if (!r) return r.error();
        if (*r != 0)
            return fail(s_.headerPath, ": size mismatch: the data holds more than the ",
                        s_.dims[0], " x ", s_.dims[1], " x ", s_.dims[2], " ",
                        sampleTypeName(s_.sampleType), " voxels the header gives");
        return {};
    }
    if (s_.encoding == Encoding::kAscii) {
        auto* a = static_cast<AsciiSource*>(src_.get());
        auto more = a->moreTokens();
        if (!more) return more.error();
        if (*more && !s_.trailingAllowed)
            return fail(s_.dataPath, ": size mismatch: more ASCII values than ", s_.dims[0], " x ",
                        s_.dims[1], " x ", s_.dims[2], "; wrong dims?");
        return {};
    }
    if (s_.compression == Compression::kNone) return {};  // size checked up front
    // Read the rest of the stream: checks the gzip CRC and finds extra data.
    constexpr uint64_t kScratch = uint64_t(1) << 20;
    auto scratch = std::make_unique_for_overwrite<uint8_t[]>(kScratch);  // not zeroed: written
    uint64_t extra = 0;
    for (;;) {
        auto r = src_->readSome(scratch.get(), kScratch);
        if (!r) return r.error();
        if (*r == 0) break;
        extra += *r;
        if (s_.trailingAllowed && extra > (uint64_t(64) << 20)) break;  // enough: not ours
    }
    if (extra > 0 && !s_.trailingAllowed)
        return fail(s_.dataPath, ": size mismatch: the decompressed data has ", extra,
                    " bytes more than ", s_.dims[0], " x ", s_.dims[1], " x ", s_.dims[2], " ",
                    sampleTypeName(s_.sampleType), " needs (", s_.dataBytes(),
                    " bytes); wrong dims, type or offset?");
    // Bytes after the end of the last gzip member are not part of the data: gzip -t warns of
    // "trailing garbage"; a truncated copy, a wrong concatenation or a damaged file looks like
    // this, so it is refused rather than ignored.
    if (const uint64_t trailing = src_->trailingBytes(); trailing > 0 && !s_.trailingAllowed)
        return fail(s_.dataPath, ": ", trailing, " bytes after the end of the compressed ",
                    "stream (trailing garbage: the file is damaged or was not written as one ",
                    "gzip stream)");
    return {};
}

Result<std::unique_ptr<ByteSource>> openFileRange(const std::string& path, uint64_t begin,
                                                  uint64_t end) {
    auto fd = openRead(path);
    if (!fd) return fd.error();
    struct stat st {};
    if (::fstat(*fd, &st) != 0) {
        const int e = errno;
        ::close(*fd);
        return fail(path, ": cannot stat: ", std::strerror(e));
    }
    end = std::min<uint64_t>(end, uint64_t(st.st_size));
    if (begin > end) begin = end;
    return std::unique_ptr<ByteSource>(std::make_unique<FileSource>(path, *fd, begin, end));
}

std::unique_ptr<ByteSource> asciiSamples(const std::string& path, std::unique_ptr<ByteSource> in,
                                         SampleType type) {
    return std::make_unique<AsciiSource>(path, std::move(in), type);
}

bool looksGzip(const std::string& path) {
    auto head = text::readFilePrefix(path, 2);
    return head && head->size() == 2 && uint8_t((*head)[0]) == 0x1f && uint8_t((*head)[1]) == 0x8b;
}

Result<std::string> readDecodedPrefix(const std::string& path, uint64_t maxBytes,
                                      bool* compressed) {
    auto head = text::readFilePrefix(path, maxBytes);
    if (!head) return head.error();
    const bool gz = head->size() >= 2 && uint8_t((*head)[0]) == 0x1f && uint8_t((*head)[1]) == 0x8b;
    if (compressed) *compressed = gz;
    if (!gz) return head;
    auto fd = openRead(path);
    if (!fd) return fd.error();
    InflateSource inf(path, *fd, 0);
    VMDSM_TRY(inf.init());
    std::string out(maxBytes, '\0');
    uint64_t got = 0;
    while (got < maxBytes) {
        auto r = inf.readSome(out.data() + got, maxBytes - got);
        if (!r) return r.error();
        if (*r == 0) break;
        got += *r;
    }
    out.resize(got);
    return out;
}

}  // namespace vmdsm::volume
