#include "volume/bricker.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <ctime>
#include <deque>
#include <exception>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <thread>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "base/format.h"
#include "base/thread_group.h"
#include "volume/dataset_writer.h"
#include "volume/importers/voxel_stream.h"
#include "volume/macrocell_grid.h"

namespace vmdsm::volume {

namespace {

constexpr uint64_t kReadChunk = uint64_t(16) << 20;  // one read into a slab buffer
constexpr uint64_t kReadAheadSlabs = 2;               // map mode: page-cache readahead depth
constexpr uint64_t kStreamAllowance = uint64_t(4) << 20;  // zlib, ASCII and skip buffers
constexpr float kInf = std::numeric_limits<float>::infinity();

using base::formatMiB;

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

nlohmann::json sanitize(const nlohmann::json& j) {
    if (j.is_string()) return utf8(j.get<std::string>());
    if (j.is_array()) {
        nlohmann::json a = nlohmann::json::array();
        for (const auto& e : j) a.push_back(sanitize(e));
        return a;
    }
    if (j.is_object()) {
        nlohmann::json o = nlohmann::json::object();
        for (auto it = j.begin(); it != j.end(); ++it) o[utf8(it.key())] = sanitize(it.value());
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

uint64_t tableBytes(const BrickLayout& l) {
    const Dims3& p = l.paddedDims();
    return 2 * (p[0] + p[1] + p[2]) * sizeof(uint64_t);
}

uint64_t macrocellBytes(const Dims3& dims, const MacrocellParams& mp) {
    uint64_t n = 0;
    for (const Dims3& d : MacrocellGrid::levelDims(dims, mp)) n += d[0] * d[1] * d[2];
    return n * sizeof(MinMax);
}

// A task bricks a *run* of bricks side by side along x (same by, same slab), so that it reads
// whole stretches of input rows (X·sizeof(Src) bytes apart: too far for the hardware
// prefetcher if each brick were cut out on its own) and writes into a set of brick buffers that
// stays in L2.
constexpr uint64_t kRunBytes = uint64_t(1) << 20;

uint64_t runLength(const BrickLayout& l) {
    return std::clamp<uint64_t>(kRunBytes / l.bytesPerBrick(), 1, l.bricksPerAxis()[0]);
}

// Per-thread scratch: a run of bricks, one converted run row, the macrocell partial reductions.
uint64_t scratchBytes(const BrickLayout& l, const MacrocellParams& mp) {
    const uint64_t e = l.brickEdge(), g = runLength(l);
    const uint64_t c = std::max<uint64_t>(1, mp.cellsPerMacrocell);
    const uint64_t xRanges = g * e / c + 2, yRanges = e / c + 2;
    return g * l.bytesPerBrick() + (l.shape().n + 2 * yRanges) * l.shape().n * g * e * sizeof(float) +
           xRanges * yRanges * e * sizeof(MinMax) +
           (uint64_t(256) << 10);  // thread bookkeeping
}

// Macrocells of level 0 that include voxels [g0, g0 + n) of an axis of `dim` voxels; macrocell i
// covers voxels [i·c, min(i·c + c, dim - 1)] (macrocell_grid.h). lo/hi are local and inclusive.
struct MacroRange {
    uint64_t index;
    uint32_t lo, hi;
};
void macroRanges(uint64_t g0, uint64_t n, uint64_t dim, uint64_t c, uint64_t levelDim,
                 std::vector<MacroRange>& out) {
    out.clear();
    const uint64_t iLo = g0 >= c ? (g0 - 1) / c : 0;
    const uint64_t iHi = std::min((g0 + n - 1) / c, levelDim - 1);
    for (uint64_t i = iLo; i <= iHi; ++i) {
        const uint64_t lo = std::max(i * c, g0);
        const uint64_t hi = std::min({i * c + c, dim - 1, g0 + n - 1});
        if (lo > hi) continue;
        out.push_back(MacroRange{i, uint32_t(lo - g0), uint32_t(hi - g0)});
    }
}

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

#if defined(__SSE2__)
// Bytes [x, x + 16) of 16 rows, transposed: column x + i (one byte of each row, row 0 first) is
// stored at dst + tx[i]. A 16 × 16 byte transpose in four rounds of unpacks.
inline void transposeStore16(const uint8_t* const* rows, uint64_t x, uint8_t* dst,
                             const uint64_t* tx) {
    __m128i a[16], b[16];
    for (int i = 0; i < 16; ++i)
        a[i] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rows[i] + x));
    for (int i = 0; i < 8; ++i) {  // pairs of rows: 2-byte column pieces
        b[i] = _mm_unpacklo_epi8(a[2 * i], a[2 * i + 1]);      // columns 0..7
        b[i + 8] = _mm_unpackhi_epi8(a[2 * i], a[2 * i + 1]);  // columns 8..15
    }
    for (int h = 0; h < 2; ++h)  // quads of rows: 4-byte pieces
        for (int i = 0; i < 4; ++i) {
            a[h * 8 + i] = _mm_unpacklo_epi16(b[h * 8 + 2 * i], b[h * 8 + 2 * i + 1]);
            a[h * 8 + i + 4] = _mm_unpackhi_epi16(b[h * 8 + 2 * i], b[h * 8 + 2 * i + 1]);
        }
    // a[h*8 + i]: columns h*8 + 0..3 of rows 4i..4i+3; a[h*8 + 4 + i]: columns h*8 + 4..7.
    for (int c = 0; c < 4; ++c)  // octets of rows: 8-byte pieces
        for (int i = 0; i < 2; ++i) {
            b[c * 4 + i] = _mm_unpacklo_epi32(a[c * 4 + 2 * i], a[c * 4 + 2 * i + 1]);
            b[c * 4 + i + 2] = _mm_unpackhi_epi32(a[c * 4 + 2 * i], a[c * 4 + 2 * i + 1]);
        }
    // b[c*4 + i]: columns 4c + 0..1 of rows 8i..8i+7; b[c*4 + 2 + i]: columns 4c + 2..3.
    for (int c = 0; c < 4; ++c)
        for (int j = 0; j < 2; ++j) {
            const __m128i lo = b[c * 4 + 2 * j], hi = b[c * 4 + 2 * j + 1];
            _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + tx[4 * c + 2 * j]),
                             _mm_unpacklo_epi64(lo, hi));
            _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + tx[4 * c + 2 * j + 1]),
                             _mm_unpackhi_epi64(lo, hi));
        }
}
#endif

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

class Bricker {
public:
    Bricker(const ImportSource& src, const BrickLayout& layout, DatasetWriter& writer,
            const BrickerOptions& opt, const MemoryPlan& plan, unsigned threads)
        : src_(src), layout_(layout), writer_(writer), opt_(opt), plan_(plan), threads_(threads) {
        const auto levels = MacrocellGrid::levelDims(src.dims, opt.macrocell);
        l0_ = levels[0];
        acc_.assign(l0_[0] * l0_[1] * l0_[2], MinMax{kInf, -kInf});
        const uint64_t e = layout.brickEdge();
        numSlabs_ = (src.dims[2] + e - 1) / e;
        run_ = runLength(layout);
        runsPerRow_ = (layout.bricksPerAxis()[0] + run_ - 1) / run_;
        tasksPerSlab_ = runsPerRow_ * layout.bricksPerAxis()[1];
    }

    ~Bricker() {
        for (Slab& sl : slabs_) sl.unmap();
        if (mapFd_ >= 0) ::close(mapFd_);
    }
    Result<MacrocellGrid> run(VoxelStream& stream, uint64_t& mapped);

private:
    struct Slab {
        std::unique_ptr<uint8_t[]> buffer;  // read mode: the slab, read into it
        void* map = nullptr;                // map mode: the input file's pages, mapped
        size_t mapBytes = 0;
        const uint8_t* data = nullptr;      // the slab's first voxel, either way
        uint64_t index = 0;
        uint64_t nextTask = 0, doneTasks = 0;
        bool busy = false;  // being read or bricked
        void unmap() {
            if (map) ::munmap(map, mapBytes);
            map = nullptr;
        }
    };
    struct Scratch {
        std::vector<uint8_t> bricks;  // runLength() bricks
        std::vector<uint8_t> row;     // one input row of the run, converted and padded
        std::vector<MinMax> b;        // per (x-range, y-range, plane) partial min/max
        std::vector<MinMax> c;        // per (z-range, y-range, x-range), reduced over z
        std::vector<uint8_t> colMin, colMax;  // per (plane of group, y-range) running rows
        std::vector<MacroRange> xr, yr, zr;
    };

    void worker() noexcept;
    Status mapSlab(Slab& slab, uint64_t k, uint64_t bytes);
    // Waits until pred() holds (under mu_), reporting progress every 100 ms meanwhile.
    template <typename Pred>
    void waitReporting(Pred pred);
    void report();
    void recordError(uint64_t key, uint64_t slab, Error e);
    Status brick(const Slab& s, uint64_t task, Scratch& sc);
    template <typename Src, typename Dst, bool kSwap>
    Status brickRun(const Slab& s, uint64_t bx0, uint64_t bx1, uint64_t by, Scratch& sc);
    Error valueError(BadValue bad, double v, uint64_t x, uint64_t y, uint64_t z, uint64_t slab);

    const ImportSource& src_;
    const BrickLayout& layout_;
    DatasetWriter& writer_;
    const BrickerOptions& opt_;
    const MemoryPlan& plan_;
    const unsigned threads_;
    bool swap_ = false;
    uint64_t numSlabs_ = 0, tasksPerSlab_ = 0, run_ = 1, runsPerRow_ = 1;
    Dims3 l0_{};

    // Guarded by mu_: the slabs' task counters and states, the ready queue, shutdown_ and the
    // error fields.
    std::mutex mu_;
    std::condition_variable workCv_, freeCv_;
    std::vector<Slab> slabs_;
    std::deque<Slab*> ready_;
    bool shutdown_ = false;
    uint64_t errorKey_ = std::numeric_limits<uint64_t>::max();
    uint64_t stopSlab_ = std::numeric_limits<uint64_t>::max();
    std::optional<Error> error_;
    std::atomic<uint64_t> mapped_{0};
    std::atomic<uint64_t> brickedBytes_{0};  // input bytes of the bricks finished so far
    int mapFd_ = -1;                          // map mode (uncompressed binary input)

    // Level-0 min/max while streaming, z slowest and x fastest: a task's macrocells then lie in
    // a few runs of consecutive entries (the stored order, x slowest, would scatter them over
    // the whole array). Transposed once at the end.
    std::mutex mcMu_;  // guards acc_
    std::vector<MinMax> acc_;
};

void Bricker::recordError(uint64_t key, uint64_t slab, Error e) {
    std::lock_guard lk(mu_);
    if (!error_ || key < errorKey_) {
        error_ = std::move(e);
        errorKey_ = key;
    }
    stopSlab_ = std::min(stopSlab_, slab);
    freeCv_.notify_all();
}

void Bricker::report() {
    if (opt_.progress)
        opt_.progress(BrickProgress{BrickProgress::Phase::kBricking, brickedBytes_.load(),
                                    src_.dataBytes()});
}

template <typename Pred>
void Bricker::waitReporting(Pred pred) {
    for (;;) {
        {
            std::unique_lock lk(mu_);
            if (freeCv_.wait_for(lk, std::chrono::milliseconds(100), pred)) return;
        }
        report();
    }
}

// Map mode: the slab is read straight from the page cache, with no copy into a buffer (for raw
// binary data a copy is most of the CPU time), while the workers are still on the previous slab. The file's size is checked before each
// slab; a file truncated by someone else between that check and the access would end the process
// with SIGBUS (its temporary output, which has no magic, is then refused by every reader).
Status Bricker::mapSlab(Slab& slab, uint64_t k, uint64_t bytes) {
    const uint64_t page = uint64_t(::sysconf(_SC_PAGESIZE));
    const uint64_t off = src_.fileOffset + k * layout_.brickEdge() * src_.dims[0] * src_.dims[1] *
                                               sampleSize(src_.sampleType);
    struct stat st {};
    if (::fstat(mapFd_, &st) != 0 || uint64_t(st.st_size) < off + bytes)
        return fail(src_.dataPath, ": truncated while being read: the file now has ",
                    uint64_t(st.st_size), " bytes, the data needs ", off + bytes);
    const uint64_t start = off / page * page;
    slab.unmap();
    // MAP_POPULATE: the page tables are filled here, in the reading thread, in one go (cheaper
    // than a fault per 64 KiB in the workers); the workers meanwhile brick the other slab.
    void* m = ::mmap(nullptr, off + bytes - start, PROT_READ, MAP_SHARED | MAP_POPULATE, mapFd_,
                     off_t(start));
    if (m == MAP_FAILED) return fail(src_.dataPath, ": cannot map: ", std::strerror(errno));
    slab.map = m;
    slab.mapBytes = off + bytes - start;
    ::madvise(m, slab.mapBytes, MADV_SEQUENTIAL);
    // Keep the disk busy further ahead: the next kReadAheadSlabs slabs go into the page cache
    // (not mapped, so not counted against the bound: the kernel may drop them at will).
    const uint64_t stride = layout_.brickEdge() * src_.dims[0] * src_.dims[1] * sampleSize(src_.sampleType);
    const uint64_t end = src_.fileOffset + src_.dataBytes();
    if (off + bytes < end)
        ::posix_fadvise(mapFd_, off_t(off + bytes),
                        off_t(std::min(end - (off + bytes), kReadAheadSlabs * stride)),
                        POSIX_FADV_WILLNEED);
    slab.data = static_cast<const uint8_t*>(m) + (off - start);
    return {};
}

Result<MacrocellGrid> Bricker::run(VoxelStream& stream, uint64_t& mapped) {
    swap_ = sampleSize(src_.sampleType) > 1 &&
            (stream.byteOrder() == ByteOrder::kLittle) != (std::endian::native == std::endian::little);
    slabs_.resize(plan_.slabBuffers);
    bool mapMode = opt_.mapInput && !src_.decoder && src_.compression == Compression::kNone &&
                   src_.encoding == Encoding::kBinary;
    if (mapMode) {
        mapFd_ = ::open(src_.dataPath.c_str(), O_RDONLY | O_CLOEXEC);
        if (mapFd_ < 0) mapMode = false;
    }
    auto allocate = [&]() -> Status {
        for (Slab& sl : slabs_) {
            sl.buffer.reset(new (std::nothrow) uint8_t[plan_.slabBytes]);
            if (!sl.buffer) return fail("cannot allocate ", plan_.slabBytes, " bytes for a slab");
            sl.data = sl.buffer.get();
        }
        return {};
    };
    if (!mapMode) VMDSM_TRY(allocate());
    base::ThreadGroup pool("brick");
    Status started = pool.start(threads_, [this](unsigned) -> Status {
        worker();
        return {};
    });
    if (!started) {
        {
            std::lock_guard lk(mu_);
            shutdown_ = true;
        }
        workCv_.notify_all();
        (void)pool.join();
        return started.error();
    }

    const uint64_t planeBytes = src_.dims[0] * src_.dims[1] * sampleSize(src_.sampleType);
    const uint64_t total = src_.dataBytes();
    auto lastReport = std::chrono::steady_clock::now();
    for (uint64_t k = 0; k < numSlabs_; ++k) {
        Slab* slab = nullptr;
        auto freeOrStopped = [&] {
            if (stopSlab_ < k) return true;
            for (Slab& sl : slabs_)
                if (!sl.busy) return true;
            return false;
        };
        waitReporting(freeOrStopped);
        {
            std::lock_guard lk(mu_);
            if (stopSlab_ < k) break;
            for (Slab& sl : slabs_)
                if (!sl.busy) {
                    slab = &sl;
                    break;
                }
            slab->busy = true;
        }
        const uint64_t planes = std::min(layout_.brickEdge(), src_.dims[2] - k * layout_.brickEdge());
        const uint64_t bytes = planes * planeBytes;
        Status st;
        if (mapMode) {
            st = mapSlab(*slab, k, bytes);
            if (!st.ok() && k == 0) {  // a file system that cannot map: read instead
                mapMode = false;
                st = allocate();
            }
        }
        if (!mapMode) {
            for (uint64_t off = 0; off < bytes && st.ok(); off += kReadChunk) {
                st = stream.read(slab->buffer.get() + off, std::min(kReadChunk, bytes - off));
                const auto now = std::chrono::steady_clock::now();
                if (now - lastReport > std::chrono::milliseconds(100)) {
                    report();
                    lastReport = now;
                }
            }
        }
        if (!st.ok()) {
            recordError(k * layout_.brickEdge() * src_.dims[0] * src_.dims[1], k, st.error());
            std::lock_guard lk(mu_);
            slab->busy = false;
            break;
        }
        {
            std::lock_guard lk(mu_);
            slab->index = k;
            slab->nextTask = 0;
            slab->doneTasks = 0;
            ready_.push_back(slab);
        }
        workCv_.notify_all();
    }
    waitReporting([&] { return ready_.empty(); });
    {
        std::lock_guard lk(mu_);
        shutdown_ = true;
    }
    workCv_.notify_all();
    (void)pool.join();  // worker() records its own errors in error_
    for (Slab& sl : slabs_) sl.unmap();
    slabs_.clear();  // free the slabs before the commit allocates
    if (error_) return *error_;
    VMDSM_TRY(stream.finish());
    if (opt_.progress) opt_.progress(BrickProgress{BrickProgress::Phase::kBricking, total, total});
    mapped = mapped_.load();
    // acc_ (z slowest) → level 0 in the stored order (x slowest), in tiles.
    const uint64_t L0 = l0_[0], L1 = l0_[1], L2 = l0_[2];
    std::vector<MinMax> level0;
    try {
        level0.resize(acc_.size());
    } catch (const std::bad_alloc&) {
        return fail("cannot allocate ", acc_.size() * sizeof(MinMax), " bytes for macrocells");
    }
    constexpr uint64_t kTile = 64;
    for (uint64_t j = 0; j < L1; ++j)
        for (uint64_t k0 = 0; k0 < L2; k0 += kTile)
            for (uint64_t i0 = 0; i0 < L0; i0 += kTile)
                for (uint64_t k = k0; k < std::min(L2, k0 + kTile); ++k)
                    for (uint64_t i = i0; i < std::min(L0, i0 + kTile); ++i)
                        level0[(i * L1 + j) * L2 + k] = acc_[(k * L1 + j) * L0 + i];
    std::vector<MinMax>().swap(acc_);
    return MacrocellGrid::fromFinestLevel(src_.dims, opt_.macrocell, std::move(level0));
}

void Bricker::worker() noexcept {
    Scratch sc;
    try {
        sc.bricks.resize(run_ * layout_.bytesPerBrick());
        const uint64_t rowBytes = run_ * layout_.brickEdge() * sizeof(float);
        sc.row.resize(layout_.shape().n * layout_.shape().n * rowBytes);
        const uint64_t yRanges = layout_.brickEdge() / opt_.macrocell.cellsPerMacrocell + 2;
        sc.colMin.resize(layout_.shape().n * yRanges * rowBytes);
        sc.colMax.resize(layout_.shape().n * yRanges * rowBytes);
    } catch (const std::exception& e) {
        recordError(0, 0, fail("cannot allocate a brick buffer: ", e.what()));
    }
    for (;;) {
        Slab* s = nullptr;
        uint64_t task = 0;
        bool skip = false;
        {
            std::unique_lock lk(mu_);
            workCv_.wait(lk, [&] {
                if (shutdown_) return true;
                for (Slab* r : ready_)
                    if (r->nextTask < tasksPerSlab_) return true;
                return false;
            });
            for (Slab* r : ready_)
                if (r->nextTask < tasksPerSlab_) {
                    s = r;
                    break;
                }
            if (!s) return;  // shutdown and nothing left
            task = s->nextTask++;
            skip = s->index > stopSlab_ || sc.bricks.empty();
        }
        if (!skip) {
            try {
                (void)brick(*s, task, sc);  // records its own errors, keyed by voxel or brick
            } catch (const std::exception& e) {
                recordError(s->index * layout_.brickEdge() * src_.dims[0] * src_.dims[1],
                            s->index, fail("bricking failed: ", e.what()));
            }
        }
        {
            std::lock_guard lk(mu_);
            if (++s->doneTasks == tasksPerSlab_) {
                ready_.erase(std::find(ready_.begin(), ready_.end(), s));
                s->busy = false;
                freeCv_.notify_all();
            }
        }
    }
}

Error Bricker::valueError(BadValue bad, double v, uint64_t x, uint64_t y, uint64_t z,
                         uint64_t slab) {
    const char* why = bad == BadValue::kNonFinite
                          ? (std::isnan(v) ? " is NaN" : " is infinite")
                          : bad == BadValue::kInexact
                                ? " cannot be stored exactly as float32 (beyond 2^24)"
                                : " is beyond float32's range";
    Error e = fail(src_.dataPath, ": voxel (", x, ", ", y, ", ", z, ") = ", v, why);
    if (bad == BadValue::kNonFinite)
        e.message += "; NaN and Inf are refused unless mapped to a value (--nan-to VALUE)";
    recordError(x + src_.dims[0] * (y + src_.dims[1] * z), slab, e);
    return e;
}

Status Bricker::brick(const Slab& s, uint64_t task, Scratch& sc) {
    const uint64_t bx0 = task % runsPerRow_ * run_;
    const uint64_t bx1 = std::min(bx0 + run_, layout_.bricksPerAxis()[0]);
    const uint64_t by = task / runsPerRow_;
    return dispatchSample(src_.sampleType, [&](auto src, auto dst) {
        using S = decltype(src);
        using D = decltype(dst);
        return swap_ ? brickRun<S, D, true>(s, bx0, bx1, by, sc)
                     : brickRun<S, D, false>(s, bx0, bx1, by, sc);
    });
}

template <typename Src, typename Dst, bool kSwap>
Status Bricker::brickRun(const Slab& s, uint64_t bx0, uint64_t bx1, uint64_t by, Scratch& sc) {
    const uint64_t E = layout_.brickEdge(), vpb = layout_.voxelsPerBrick();
    const uint64_t X = src_.dims[0], Y = src_.dims[1], Z = src_.dims[2];
    const uint64_t G = bx1 - bx0;
    const uint64_t xa = bx0 * E, y0 = by * E, z0 = s.index * E;
    const uint64_t nx = std::min(G * E, X - xa);  // real voxels of the run along x
    const uint64_t ny = std::min(E, Y - y0), nz = std::min(E, Z - z0);
    const uint64_t* tx = layout_.tableX();  // brick (0,0,0)'s entries are local offsets
    const uint64_t* ty = layout_.tableY();
    const uint64_t* tz = layout_.tableZ();
    Dst* bricks = reinterpret_cast<Dst*>(sc.bricks.data());
    Dst* row = reinterpret_cast<Dst*>(sc.row.data());
    const uint64_t c = opt_.macrocell.cellsPerMacrocell;
    macroRanges(xa, nx, X, c, l0_[0], sc.xr);
    macroRanges(y0, ny, Y, c, l0_[1], sc.yr);
    macroRanges(z0, nz, Z, c, l0_[2], sc.zr);
    const uint64_t nr = sc.xr.size(), nq = sc.yr.size(), np = sc.zr.size();
    sc.b.assign(nr * nq * nz, MinMax{kInf, -kInf});
    sc.c.resize(nr * nq * np);
    // Plain copies need no per-voxel conversion or check.
    constexpr bool kCopy = std::is_same_v<Src, Dst> && !kSwap && !std::is_floating_point_v<Src>;
    uint64_t mapped = 0;

    // Rows go in blocks of n × n (n = level-1 edge): n rows (y) of n planes (z). Inside a level-1
    // brick the offset is x·n² + y·n + z (eq. 2), so for one x the block's n² voxels are n²
    // consecutive voxels of the brick: the block is transposed and written n² at a time.
    // A block slot holds row (y, z) at (y % n)·n + z % n; past the edge (y ≥ ny or z ≥ nz) a
    // slot is read from the clamped row's slot (clamp-to-edge), which is the last one converted
    // for it. A row that needs neither conversion nor padding is read from the input in place.
    const uint64_t n = layout_.shape().n, RW = G * E;
    Dst* rows = row;  // n² rows of RW voxels
    Dst* colMin = reinterpret_cast<Dst*>(sc.colMin.data());  // n × nq rows of RW
    Dst* colMax = reinterpret_cast<Dst*>(sc.colMax.data());
    const Dst* slot[64 * 64];
    const Dst* rowOf[64 * 64];  // row (y % n, z % n) of the block: its values, wherever they are
    for (uint64_t pz0 = 0; pz0 < nz; pz0 += n) {
        for (uint64_t py0 = 0; py0 < E; py0 += n) {
            for (uint64_t ky = 0; ky < n && py0 + ky < ny; ++ky) {
                const uint64_t ly = py0 + ky;
                for (uint64_t kz = 0; kz < n && pz0 + kz < nz; ++kz) {
                    const uint64_t lz = pz0 + kz;
                    Dst* rk = rows + (ky * n + kz) * RW;
                    const uint8_t* in = s.data + ((lz * Y + (y0 + ly)) * X + xa) * sizeof(Src);
                    const Dst* rv = rk;  // the row's values (rk, or the input itself)
                    if constexpr (kCopy) {
                        if (nx == RW && reinterpret_cast<uintptr_t>(in) % alignof(Dst) == 0) {
                            rv = reinterpret_cast<const Dst*>(in);  // nothing to convert or pad
                        } else {
                            for (uint64_t lx = 0; lx < nx; ++lx) rk[lx] = load<Src, false>(in + lx * sizeof(Src));
                        }
                    } else {
                        for (uint64_t lx = 0; lx < nx; ++lx) {
                            const Src v = load<Src, kSwap>(in + lx * sizeof(Src));
                            const BadValue bad = convert(v, rk[lx], opt_.nanTo, mapped);
                            if (bad != BadValue::kNone) [[unlikely]]
                                return valueError(bad, double(v), xa + lx, y0 + ly, z0 + lz,
                                                  s.index);
                        }
                    }
                    if (rv == rk)
                        for (uint64_t lx = nx; lx < RW; ++lx) rk[lx] = rk[nx - 1];  // clamp in x
                    rowOf[ky * n + kz] = rv;
                    // Macrocells: element-wise min/max over the rows of each y-range holding ly
                    // (vectorizes), then, at the range's last row, over each x-range.
                    for (uint64_t q = 0; q < nq; ++q) {
                        if (ly < sc.yr[q].lo || ly > sc.yr[q].hi) continue;
                        Dst* cmin = colMin + (kz * nq + q) * RW;
                        Dst* cmax = colMax + (kz * nq + q) * RW;
                        if (ly == sc.yr[q].lo) {
                            std::copy(rv, rv + nx, cmin);
                            std::copy(rv, rv + nx, cmax);
                        } else {
                            for (uint64_t lx = 0; lx < nx; ++lx) {
                                cmin[lx] = std::min(cmin[lx], rv[lx]);
                                cmax[lx] = std::max(cmax[lx], rv[lx]);
                            }
                        }
                        if (ly != sc.yr[q].hi) continue;
                        for (uint64_t r = 0; r < nr; ++r) {
                            Dst lo = cmin[sc.xr[r].lo], hi = cmax[sc.xr[r].lo];
                            for (uint32_t lx = sc.xr[r].lo + 1; lx <= sc.xr[r].hi; ++lx) {
                                lo = std::min(lo, cmin[lx]);
                                hi = std::max(hi, cmax[lx]);
                            }
                            sc.b[(r * nq + q) * nz + lz] = MinMax{float(lo), float(hi)};
                        }
                    }
                }
            }
            for (uint64_t ky = 0; ky < n; ++ky)
                for (uint64_t kz = 0; kz < n; ++kz) {
                    const uint64_t sy = std::min(py0 + ky, ny - 1) % n;
                    const uint64_t sz = std::min(pz0 + kz, nz - 1) % n;
                    slot[ky * n + kz] = rowOf[sy * n + sz];
                }
            const uint64_t base = ty[py0] + tz[pz0];
            for (uint64_t g = 0; g < G; ++g) {
                Dst* br = bricks + g * vpb + base;
                const uint64_t gx = g * E;
                uint64_t lx = 0;
#if defined(__SSE2__)
                if constexpr (sizeof(Dst) == 1) {
                    if (n == 4)
                        for (; lx + 16 <= E; lx += 16) transposeStore16(slot, gx + lx, br, tx + lx);
                }
#endif
                for (; lx < E; ++lx) {
                    Dst* d = br + tx[lx];
                    for (uint64_t k = 0; k < n * n; ++k) d[k] = slot[k][gx + lx];
                }
            }
        }
    }
    const uint64_t zDone = std::min(E, (nz + n - 1) / n * n);  // planes written above
    for (uint64_t g = 0; g < G; ++g) {
        Dst* br = bricks + g * vpb;
        // Clamp-to-edge in z: whole groups of planes past the volume repeat plane nz - 1.
        for (uint64_t lz = zDone; lz < E; ++lz)
            for (uint64_t lx = 0; lx < E; ++lx)
                for (uint64_t ly = 0; ly < E; ++ly)
                    br[tx[lx] + ty[ly] + tz[lz]] = br[tx[lx] + ty[ly] + tz[nz - 1]];
        Status st = writer_.writeBrick(layout_.brickNumber(bx0 + g, by, s.index), br);
        if (!st.ok()) {
            recordError(xa + g * E + X * (y0 + Y * z0), s.index, st.error());
            return st;
        }
    }

    // Reduce the partials over z (into sc.b's first entries, unlocked), then merge into level 0.
    for (uint64_t p = 0; p < np; ++p)
        for (uint64_t q = 0; q < nq; ++q)
            for (uint64_t r = 0; r < nr; ++r) {
                float lo = kInf, hi = -kInf;
                for (uint64_t lz = sc.zr[p].lo; lz <= sc.zr[p].hi; ++lz) {
                    const MinMax& m = sc.b[(r * nq + q) * nz + lz];
                    lo = std::min(lo, m.min);
                    hi = std::max(hi, m.max);
                }
                sc.c[(p * nq + q) * nr + r] = MinMax{lo, hi};
            }
    {
        std::lock_guard lk(mcMu_);
        for (uint64_t p = 0; p < np; ++p)
            for (uint64_t q = 0; q < nq; ++q) {
                MinMax* acc = &acc_[(sc.zr[p].index * l0_[1] + sc.yr[q].index) * l0_[0]];
                const MinMax* part = &sc.c[(p * nq + q) * nr];
                for (uint64_t r = 0; r < nr; ++r) {  // consecutive x-ranges: consecutive entries
                    MinMax& g = acc[sc.xr[r].index];
                    g.min = std::min(g.min, part[r].min);
                    g.max = std::max(g.max, part[r].max);
                }
            }
    }
    if (mapped) mapped_.fetch_add(mapped);
    brickedBytes_.fetch_add(nx * ny * nz * sizeof(Src));
    return {};
}

}  // namespace

Result<MemoryPlan> planMemory(const ImportSource& src, const BrickLayout& layout, unsigned threads,
                              const MacrocellParams& macrocell, uint64_t budget,
                              uint64_t programBytes) {
    MemoryPlan p;
    p.planes = std::min(layout.brickEdge(), src.dims[2]);
    p.slabBytes = p.planes * src.dims[0] * src.dims[1] * sampleSize(src.sampleType);
    // Macrocells: level 0 twice (accumulated z slowest, then transposed into the stored order
    // once the slabs are freed) and the levels above once; the grid is written level by level.
    p.fixedBytes = std::max(programBytes, kProgramAllowance) + kStreamAllowance +
                   src.decoderBytes + tableBytes(layout) + 2 * macrocellBytes(src.dims, macrocell) +
                   uint64_t(std::max(1u, threads)) * scratchBytes(layout, macrocell) + kHeaderReserve;
    if (p.fixedBytes + 2 * p.slabBytes <= budget) {
        p.slabBuffers = 2;
    } else if (p.fixedBytes + p.slabBytes <= budget) {
        p.slabBuffers = 1;
    } else {
        const std::string& who = src.headerPath.empty() ? src.dataPath : src.headerPath;
        return fail(who, ": the memory bound of ", formatMiB(budget), " is too small: one slab of ",
                    p.planes, " z-planes (", src.dims[0], " x ", src.dims[1], " x ", p.planes, " ",
                    sampleTypeName(src.sampleType), ", needed to complete a row of ",
                    layout.brickEdge(), "^3 bricks) takes ", formatMiB(p.slabBytes), ", plus ",
                    formatMiB(p.fixedBytes), " for macrocells, brick buffers and the program; "
                    "allow at least ", formatMiB(p.slabBytes + p.fixedBytes),
                    " (--memory), or use smaller bricks (--brick-levels)");
    }
    return p;
}

Result<BrickReport> brickVolume(const ImportSource& src, const std::string& outPath,
                                const BrickerOptions& opt) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string& who = src.headerPath.empty() ? src.dataPath : src.headerPath;
    auto layout = BrickLayout::create(src.dims, src.voxelType(), opt.shape);
    if (!layout) return fail(who, ": ", layout.message());
    if (opt.macrocell.cellsPerMacrocell < 1 || opt.macrocell.group < 2)
        return fail("bad macrocell parameters");
    if (opt.nanTo && !std::isfinite(*opt.nanTo))
        return fail("the value for NaN/Inf voxels must be finite, not ", double(*opt.nanTo));
    const unsigned threads =
        opt.threads ? opt.threads : std::max(1u, std::thread::hardware_concurrency());
    auto plan =
        planMemory(src, *layout, threads, opt.macrocell, opt.memoryBytes, opt.programBytes);
    if (!plan) return plan.error();

    // Open the input before creating the output: a missing or unreadable input leaves nothing.
    auto stream = VoxelStream::open(src);
    if (!stream) return stream.error();

    DatasetInfo info;
    info.spacing = opt.spacing.value_or(src.spacing);
    info.macrocell = opt.macrocell;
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
                       {"memory_planned", plan->totalBytes()},
                       {"program_bytes", std::max(opt.programBytes, kProgramAllowance)},
                       {"slab_buffers", plan->slabBuffers},
                       {"slab_bytes", plan->slabBytes}};
    if (opt.nanTo) prov["non_finite_mapped_to"] = double(*opt.nanTo);
    for (auto it = opt.provenance.begin(); it != opt.provenance.end(); ++it)
        prov[it.key()] = it.value();
    info.provenance = sanitize(prov);

    auto writer = DatasetWriter::create(outPath, *layout, info);
    if (!writer) return writer.error();
    Bricker b(src, *layout, **writer, opt, *plan, threads);
    uint64_t mapped = 0;
    auto grid = b.run(**stream, mapped);
    if (!grid) return grid.error();
    if (opt.progress) {
        opt.progress(BrickProgress{BrickProgress::Phase::kFlushing, src.dataBytes(), src.dataBytes()});
    }
    if (opt.nanTo) (*writer)->amendProvenance("non_finite_mapped_count", mapped);
    auto header = (*writer)->commit(std::move(grid.value()));
    if (!header) return header.error();
    BrickReport r;
    r.header = std::move(header.value());
    r.plan = *plan;
    r.threads = threads;
    r.nonFiniteMapped = mapped;
    r.inputBytes = (*stream)->inputBytes();
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
}

}  // namespace vmdsm::volume
