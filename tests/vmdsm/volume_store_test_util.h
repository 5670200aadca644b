// Set-up shared by the VolumeStore tests: DSM flags parsed as the program parses them, and one
// store per rank of an in-process cluster (LocalTransportHub) over the same layout and source.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "app/dsm_cli.h"
#include "vmdsm/local_transport.h"
#include "vmdsm/volume_store.h"

namespace vmdsm::dsm::testing {

// The DsmOptions that `args` (e.g. {"--dsm", "page", "--cache-bytes", "1M"}) give.
inline DsmOptions parseDsmOptions(const std::vector<std::string>& args) {
    CLI::App app;
    DsmOptions o;
    app::addDsmOptions(app, o);
    std::vector<const char*> argv{"test"};
    for (const std::string& a : args) argv.push_back(a.c_str());
    app.parse(int(argv.size()), argv.data());
    return o;
}

// A store for each of the hub's ranks, every rank an owner (ranks 0 .. hub size - 1).
inline Result<std::vector<std::unique_ptr<VolumeStore>>> makeStores(
    const DsmOptions& o, const volume::BrickLayout& layout, const BrickSource& source,
    LocalTransportHub& hub) {
    const int ranks = hub.size();
    std::vector<std::unique_ptr<VolumeStore>> stores;
    for (int r = 0; r < ranks; ++r) {
        StoreContext ctx;
        ctx.layout = &layout;
        ctx.source = &source;
        ctx.transport = &hub.endpoint(r);
        ctx.rank = r;
        ctx.owners = ranks;
        auto s = VolumeStore::create(o, ctx);
        if (!s) return fail("rank ", r, ": ", s.message());
        stores.push_back(std::move(*s));
    }
    return stores;
}

}  // namespace vmdsm::dsm::testing
