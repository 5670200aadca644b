// Voxel-access policies over the object DSM (volume/voxel_access.h): the paper's three access
// patterns of Table 2.
//   ObjectAccess1<T>    "Access 1": acquire and release once per voxel corner (8 per cell).
//   ObjectAccess8<T>    "Access 8": per cell, acquire each distinct brick of its 8 corners once
//                       (usually one brick).
//   ObjectAccessMany<T> "Access Many" (kBatched): per ray segment inside one bottom macrocell,
//                       each brick the segment touches is acquired once, when the walk first
//                       reads it, and read through the plain pointer for every cell inside it
//                       (§3, Figure 5). The renderer brackets the segment with beginSegment()/
//                       endSegment() (traversal.h) and reads the cells lazily, so cells behind
//                       the first crossing are never read; a loadCells call is one segment. A
//                       cell inside the brick of the cell before costs two compares more than
//                       volume::PointerAccess.
// All three read exactly the bytes the other modes read, so images are bit-identical.
//
// Each policy object belongs to one render thread (it keeps that thread's AccessCounters and
// scratch space) and holds at most one pin at a time (a thread that waited for a slot while
// holding a pin could deadlock with another doing the same). On destruction (or flush()) its
// counters are added to the DSM's statistics.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "vmdsm/object_dsm.h"
#include "volume/voxel_access.h"

namespace vmdsm::dsm {

template <typename T>
class ObjectAccessBase {
public:
    explicit ObjectAccessBase(ObjectDsm& dsm)
        : dsm_(&dsm),
          bx_(dsm.layout().brickTableX()),
          by_(dsm.layout().brickTableY()),
          bz_(dsm.layout().brickTableZ()),
          lx_(dsm.localTableX()),
          ly_(dsm.localTableY()),
          lz_(dsm.localTableZ()) {}
    ~ObjectAccessBase() { flush(); }
    ObjectAccessBase(ObjectAccessBase&& o) noexcept
        : dsm_(o.dsm_), bx_(o.bx_), by_(o.by_), bz_(o.bz_), lx_(o.lx_), ly_(o.ly_), lz_(o.lz_),
          counters_(o.counters_) {
        o.counters_ = {};
    }
    ObjectAccessBase(const ObjectAccessBase&) = delete;
    ObjectAccessBase& operator=(const ObjectAccessBase&) = delete;

    // One acquire for one voxel.
    float voxel(uint64_t x, uint64_t y, uint64_t z) {
        const ObjectDsm::Pin p = dsm_->acquire(bx_[x] + by_[y] + bz_[z], &counters_);
        const float v = float(reinterpret_cast<const T*>(p.data)[lx_[x] + ly_[y] + lz_[z]]);
        dsm_->release(p);
        return v;
    }
    const AccessCounters& counters() const { return counters_; }
    ObjectDsm* dsm() const { return dsm_; }
    // Adds this thread's counters to the DSM's and zeroes them.
    void flush() {
        if (dsm_ && counters_.acquires) dsm_->addCounters(counters_);
        counters_ = {};
    }

protected:
    ObjectDsm* dsm_;
    const uint64_t *bx_, *by_, *bz_;
    const uint32_t *lx_, *ly_, *lz_;
    AccessCounters counters_;
};

template <typename T>
class ObjectAccess1 : public ObjectAccessBase<T> {
public:
    static constexpr bool kBatched = false;
    using ObjectAccessBase<T>::ObjectAccessBase;
    using ObjectAccessBase<T>::voxel;

    void loadCell(uint64_t x, uint64_t y, uint64_t z, volume::CellCorners& c) {
        for (int i = 0; i < 8; ++i) c.v[i] = voxel(x + (i >> 2 & 1), y + (i >> 1 & 1), z + (i & 1));
    }
    void loadCells(const volume::CellCoord* cells, size_t n, volume::CellCorners* out) {
        for (size_t i = 0; i < n; ++i) loadCell(cells[i].x, cells[i].y, cells[i].z, out[i]);
    }
};

template <typename T>
class ObjectAccess8 : public ObjectAccessBase<T> {
public:
    static constexpr bool kBatched = false;
    using ObjectAccessBase<T>::ObjectAccessBase;
    using ObjectAccessBase<T>::voxel;

    void loadCell(uint64_t x, uint64_t y, uint64_t z, volume::CellCorners& c) {
        const uint64_t bx0 = this->bx_[x], bx1 = this->bx_[x + 1], by0 = this->by_[y],
                       by1 = this->by_[y + 1], bz0 = this->bz_[z], bz1 = this->bz_[z + 1];
        const uint32_t lx[2] = {this->lx_[x], this->lx_[x + 1]},
                       ly[2] = {this->ly_[y], this->ly_[y + 1]},
                       lz[2] = {this->lz_[z], this->lz_[z + 1]};
        if (bx0 == bx1 && by0 == by1 && bz0 == bz1) {  // the common case: one brick
            const ObjectDsm::Pin p = this->dsm_->acquire(bx0 + by0 + bz0, &this->counters_);
            const T* d = reinterpret_cast<const T*>(p.data);
            for (int i = 0; i < 8; ++i) c.v[i] = float(d[lx[i >> 2 & 1] + ly[i >> 1 & 1] + lz[i & 1]]);
            this->dsm_->release(p);
            return;
        }
        const uint64_t bxs[2] = {bx0, bx1}, bys[2] = {by0, by1}, bzs[2] = {bz0, bz1};
        uint64_t b[8];
        for (int i = 0; i < 8; ++i) b[i] = bxs[i >> 2 & 1] + bys[i >> 1 & 1] + bzs[i & 1];
        uint8_t done = 0;
        for (int i = 0; i < 8; ++i) {
            if (done & (1u << i)) continue;
            const ObjectDsm::Pin p = this->dsm_->acquire(b[i], &this->counters_);
            const T* d = reinterpret_cast<const T*>(p.data);
            for (int j = i; j < 8; ++j)
                if (!(done & (1u << j)) && b[j] == b[i]) {
                    c.v[j] = float(d[lx[j >> 2 & 1] + ly[j >> 1 & 1] + lz[j & 1]]);
                    done |= uint8_t(1u << j);
                }
            this->dsm_->release(p);
        }
    }
    void loadCells(const volume::CellCoord* cells, size_t n, volume::CellCorners* out) {
        for (size_t i = 0; i < n; ++i) loadCell(cells[i].x, cells[i].y, cells[i].z, out[i]);
    }
};

template <typename T>
class ObjectAccessMany : public ObjectAccessBase<T> {
public:
    static constexpr bool kBatched = true;
    static constexpr int kMaxCopies = 4;

    explicit ObjectAccessMany(ObjectDsm& dsm)
        : ObjectAccessBase<T>(dsm),
          tx_(dsm.layout().tableX()),
          ty_(dsm.layout().tableY()),
          tz_(dsm.layout().tableZ()),
          vpb_(dsm.layout().voxelsPerBrick()),
          none_(dsm.layout().totalVoxels()),
          lo_(none_),
          sets_(std::max<uint64_t>(1, dsm.stats().sets)),
          direct_(dsm.config().assoc == 1) {}
    ~ObjectAccessMany() { releaseCurrent(); }
    // No pin is held between calls outside a segment, and a policy is not moved inside one.
    ObjectAccessMany(ObjectAccessMany&& o) noexcept
        : ObjectAccessBase<T>(std::move(o)),
          tx_(o.tx_),
          ty_(o.ty_),
          tz_(o.tz_),
          vpb_(o.vpb_),
          none_(o.none_),
          lo_(none_),
          sets_(o.sets_),
          direct_(o.direct_) {}

    // A ray segment inside one bottom macrocell (traversal.h): between beginSegment() and the
    // matching endSegment() the brick being read stays pinned and its voxels are read through the
    // plain pointer; moving on to another brick releases it first (one pin at a time, so threads
    // never wait for each other's pins while holding one). A brick of the same cache set as the
    // pinned one would evict it; then the pinned brick is first copied to this thread's buffer,
    // which serves it for the rest of the segment (each brick is fetched at most once per
    // segment, as with the paper's pretraversal; direct-mapped caches only, where the next brick
    // of the set certainly evicts it). Nestable; the outermost endSegment releases.
    void beginSegment() { ++depth_; }
    void endSegment() {
        if (--depth_ == 0) {
            releaseCurrent();
            copies_ = 0;
        }
    }

    float voxel(uint64_t x, uint64_t y, uint64_t z) {
        if (depth_ == 0) return ObjectAccessBase<T>::voxel(x, y, z);
        const uint64_t b = this->bx_[x] + this->by_[y] + this->bz_[z];
        return float(brickData(b)[tx_[x] + ty_[y] + tz_[z] - b * vpb_]);
    }

    void loadCell(uint64_t x, uint64_t y, uint64_t z, volume::CellCorners& c) {
        const uint64_t x0 = tx_[x], x1 = tx_[x + 1], y0 = ty_[y], y1 = ty_[y + 1], z0 = tz_[z],
                       z1 = tz_[z + 1];
        // Corners (x0,y0,z0) and (x1,y1,z1) inside the current brick ⇒ all eight are (bricks
        // are boxes, and a voxel's brick is its index / voxelsPerBrick).
        if (x0 + y0 + z0 - lo_ < vpb_ && x1 + y1 + z1 - lo_ < vpb_) {
            volume::gatherCorners(cur_, x0 - lo_, x1 - lo_, y0, y1, z0, z1, c);
            return;  // only inside a segment is there a current brick
        }
        const uint64_t xs[2] = {x0, x1}, ys[2] = {y0, y1}, zs[2] = {z0, z1};
        const uint64_t bxs[2] = {this->bx_[x], this->bx_[x + 1]},
                       bys[2] = {this->by_[y], this->by_[y + 1]},
                       bzs[2] = {this->bz_[z], this->bz_[z + 1]};
        if (bxs[0] == bxs[1] && bys[0] == bys[1] && bzs[0] == bzs[1]) {  // one brick, another
            const uint64_t bb = bxs[0] + bys[0] + bzs[0];
            const T* d = brickData(bb);
            const uint64_t lo = bb * vpb_;
            for (int i = 0; i < 8; ++i)
                c.v[i] = float(d[xs[i >> 2 & 1] + ys[i >> 1 & 1] + zs[i & 1] - lo]);
            if (depth_ == 0) releaseCurrent();
            return;
        }
        uint64_t b[8];
        for (int i = 0; i < 8; ++i) b[i] = bxs[i >> 2 & 1] + bys[i >> 1 & 1] + bzs[i & 1];
        // Bricks at hand (pinned or copied) first, then each other distinct brick once; the last
        // one acquired stays current.
        uint8_t done = 0;
        for (int pass = 0; pass < 2; ++pass)
            for (int i = 0; i < 8; ++i) {
                if (done & (1u << i)) continue;
                const T* d = pass == 0 ? atHand(b[i]) : brickData(b[i]);
                if (!d) continue;
                const uint64_t lo = b[i] * vpb_;
                for (int j = i; j < 8; ++j)
                    if (!(done & (1u << j)) && b[j] == b[i]) {
                        c.v[j] = float(d[xs[j >> 2 & 1] + ys[j >> 1 & 1] + zs[j & 1] - lo]);
                        done = uint8_t(done | (1u << j));
                    }
            }
        if (depth_ == 0) releaseCurrent();
    }

    // One call = one segment.
    void loadCells(const volume::CellCoord* cells, size_t n, volume::CellCorners* out) {
        beginSegment();
        for (size_t i = 0; i < n; ++i) loadCell(cells[i].x, cells[i].y, cells[i].z, out[i]);
        endSegment();
    }

private:
    // The pinned brick or a copy of this segment, or null.
    const T* atHand(uint64_t b) const {
        if (cur_ && b == curBrick_) return cur_;
        for (int i = 0; i < copies_; ++i)
            if (copyBrick_[i] == b) return reinterpret_cast<const T*>(copy_[i].data());
        return nullptr;
    }
    // Brick b's data: at hand, or acquired (releasing the current pin; copying it first if b
    // would evict it from a shared set and the segment may need it again).
    const T* brickData(uint64_t b) {
        if (const T* d = atHand(b)) return d;
        if (cur_ && direct_ && depth_ > 0 && copies_ < kMaxCopies &&
            b % sets_ == curBrick_ % sets_ && remote(b) && remote(curBrick_)) {
            const uint64_t bytes = this->dsm_->brickBytes();
            copy_[copies_].resize(bytes);
            std::memcpy(copy_[copies_].data(), cur_, bytes);
            copyBrick_[copies_++] = curBrick_;
        }
        releaseCurrent();
        pin_ = this->dsm_->acquire(b, &this->counters_);
        pinned_ = true;
        curBrick_ = b;
        cur_ = reinterpret_cast<const T*>(pin_.data);
        lo_ = b * vpb_;
        return cur_;
    }
    bool remote(uint64_t b) const { return this->dsm_->owners().owner(b) != this->dsm_->rank(); }
    void releaseCurrent() {
        if (pinned_) this->dsm_->release(pin_);
        pinned_ = false;
        cur_ = nullptr;
        lo_ = none_;  // i - none_ wraps past vpb_ for every voxel index i < totalVoxels
    }

    const uint64_t *tx_, *ty_, *tz_;  // global voxel index tables (brick·vpb + in-brick)
    uint64_t vpb_, none_;
    const T* cur_ = nullptr;  // the pinned brick's data (inside a segment)
    uint64_t lo_;             // its first voxel index (none_: no current brick)
    uint64_t curBrick_ = 0;
    uint64_t sets_;
    bool direct_;  // direct-mapped: a brick of the pinned one's set evicts it
    ObjectDsm::Pin pin_{};
    bool pinned_ = false;
    int depth_ = 0, copies_ = 0;
    uint64_t copyBrick_[kMaxCopies] = {};
    std::vector<uint8_t> copy_[kMaxCopies];
};

static_assert(volume::VoxelAccess<ObjectAccess1<uint8_t>>);
static_assert(volume::VoxelAccess<ObjectAccess8<uint8_t>>);
static_assert(volume::VoxelAccess<ObjectAccessMany<uint8_t>>);
// The renderer brackets Access Many's segments (render/traversal.h walkCells).
static_assert(volume::SegmentAccess<ObjectAccessMany<uint8_t>>);
static_assert(!volume::SegmentAccess<ObjectAccess1<uint8_t>>);
static_assert(!volume::SegmentAccess<ObjectAccess8<uint8_t>>);

}  // namespace vmdsm::dsm
