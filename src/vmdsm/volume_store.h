// VolumeStore: the one object a worker creates to hold the volume, whatever --dsm says, and
// visitAccess(), which hands the renderer a factory of per-thread voxel-access policies of the
// right type (volume/voxel_access.h):
//   page, replicated → volume::PointerAccess<T> over data() (a plain pointer)
//   object           → ObjectAccess1/8/Many<T> (object_access.h), per --access
//
//   auto store = VolumeStore::create(options, ctx).value();
//   volume::dispatchVoxel(layout.voxelType(), [&](auto tag) {
//       using T = decltype(tag);
//       visitAccess<T>(*store, [&](auto makeAccess) {
//           // in each render thread: auto access = makeAccess(); renderTile(access, …);
//       });
//   });
//   // around each piece of work (a task): were all its voxels the volume's? (read_mark.h)
//   const dsm::ReadMark mark = store->readMark();  … render …
//   if (!store->readsClean(mark)) … // a brick could not be had: drop the pixels, report status()
//
// Construction order: create the store before starting threads that might fork, and after the
// transport can carry requests (for NetTransport: after Communicator::join, because peers may
// fault on our bricks as soon as their stores exist; a barrier after create() keeps everyone's
// first faults from meeting a peer that is still filling).
//
// Thread safety: const methods from any thread; the factory may be called from any thread.
#pragma once

#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "vmdsm/dsm_options.h"
#include "vmdsm/object_access.h"
#include "vmdsm/object_dsm.h"
#include "vmdsm/page_dsm.h"
#include "vmdsm/replicated_store.h"
#include "volume/voxel_access.h"

namespace vmdsm::dsm {

struct StoreContext {
    const volume::BrickLayout* layout = nullptr;
    const BrickSource* source = nullptr;    // owners need it; replicated needs it everywhere
    BrickTransport* transport = nullptr;    // page and object modes
    int rank = 0;
    int firstOwner = 0;                     // owners are ranks firstOwner .. firstOwner+owners-1
    int owners = 1;
    std::function<void(const Error&)> onError;  // first unrecoverable fault (handler thread)
};

class VolumeStore {
public:
    static Result<std::unique_ptr<VolumeStore>> create(const DsmOptions& options,
                                                       const StoreContext& ctx);

    DsmMode mode() const { return options_.mode; }
    const DsmOptions& options() const { return options_; }
    const volume::BrickLayout& layout() const { return layout_; }
    const OwnershipMap* ownership() const { return owners_ ? &*owners_ : nullptr; }
    // page / replicated: the bricked volume; object: nullptr.
    const uint8_t* data() const;
    PageDsm* page() const { return page_.get(); }
    ObjectDsm* object() const { return object_.get(); }
    ReplicatedStore* replicated() const { return replicated_.get(); }

    Status status() const;
    // read_mark.h: a mark before reading, and whether every voxel read since (by this thread)
    // was the volume's; always clean for the replicated store, which cannot fail.
    ReadMark readMark() const;
    bool readsClean(const ReadMark& mark) const;
    // A new version of the volume in every mode (the next timestep of a procedural source,
    // same layout): page DSM drops every remote unit and refills the owned bricks, object DSM
    // invalidates every cache slot and refills the resident set, replicated refills everything
    // (PageDsm/ObjectDsm/ReplicatedStore::reload); `source` is the store's source from then on
    // and must outlive it or the next reload. Between frames only: no render thread may be
    // reading or holding a pin and no fetch may be in flight, on this rank or any peer that
    // could ask it (the cluster's timestep change is a phase between frames,
    // cluster/timestep_change.h).
    Status reload(const BrickSource& source);
    // One line for logs; and the same figures as JSON (per-frame statistics).
    std::string statsSummary() const;
    nlohmann::json statsJson() const;
    void resetStats();

private:
    VolumeStore(const DsmOptions& o, const volume::BrickLayout& l) : options_(o), layout_(l) {}
    DsmOptions options_;
    volume::BrickLayout layout_;
    std::optional<OwnershipMap> owners_;
    std::unique_ptr<PageDsm> page_;
    std::unique_ptr<ObjectDsm> object_;
    std::unique_ptr<ReplicatedStore> replicated_;
};

// Calls f(makeAccess) once, where makeAccess() returns a new per-thread policy of the type the
// store's mode and access pattern call for. T is the volume's C++ voxel type.
template <typename T, typename F>
decltype(auto) visitAccess(const VolumeStore& s, F&& f) {
    if (s.mode() != DsmMode::kObject)
        return f([&s] { return volume::PointerAccess<T>(s.layout(), s.data()); });
    ObjectDsm& o = *s.object();
    switch (s.options().access) {
        case AccessPattern::kOne: return f([&o] { return ObjectAccess1<T>(o); });
        case AccessPattern::kEight: return f([&o] { return ObjectAccess8<T>(o); });
        case AccessPattern::kMany: break;
    }
    return f([&o] { return ObjectAccessMany<T>(o); });
}

}  // namespace vmdsm::dsm
