// A cluster node for tests/cluster/dsm_cluster_test.cpp, started by net::runLocalCluster.
// Joins the cluster, holds an oracle volume through a VolumeStore (--dsm …), and runs a scenario:
//   verify      every rank reads every voxel (loadCells per row) and compares with the oracle;
//               exit 0 iff all equal and the DSM reports no error.
//   hang-owner  rank `--victim` stops answering (its server sleeps 4 s per request); rank 1's
//               fetches must time out (--fetch-timeout-ms) with an error naming the victim.
//   kill-owner  rank `--victim` exits abruptly (no goodbye) once reading has started; rank 1
//               keeps reading the victim's bricks; exit 0 iff rank 1 gets an error naming the
//               victim within --bound-ms, and the other ranks exit 0 without hanging.
// Ranks 1..N-1 own the bricks (rank 0 plays the supervisor: it owns nothing, reads everything).
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>

#include "app/dsm_cli.h"
#include "net/bootstrap.h"
#include "net/communicator.h"
#include "testutil/oracle_field.h"
#include "vmdsm/brick_source.h"
#include "vmdsm/net_transport.h"
#include "vmdsm/volume_store.h"

namespace {

using namespace vmdsm;

using testutil::oracleValue;  // the DSM tests' field (tests/testutil/oracle_field.h)

int run(int argc, char** argv) {
    CLI::App app{"dsm test node"};
    dsm::DsmOptions opt;
    app::addDsmOptions(app, opt);
    std::string scenario = "verify";
    std::vector<uint64_t> dims{96, 80, 70};
    int victim = 2;
    int boundMs = 8000;
    int passes = 2;
    app.add_option("--scenario", scenario);
    app.add_option("--dims", dims)->expected(3);
    app.add_option("--victim", victim);
    app.add_option("--bound-ms", boundMs);
    app.add_option("--passes", passes);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }

    auto cluster = net::resolveCluster(net::BootstrapOptions{});
    if (!cluster) {
        std::fprintf(stderr, "bootstrap: %s\n", cluster.message().c_str());
        return 2;
    }
    const int rank = cluster->rank, size = cluster->size;
    auto layout = volume::BrickLayout::create({dims[0], dims[1], dims[2]}, volume::VoxelType::kUint8);
    if (!layout) return 2;
    auto source = dsm::makeVoxelFunctionSource(layout.value(), oracleValue, "oracle");

    net::CommunicatorOptions copt;
    copt.keepAliveSeconds = 2;
    net::Communicator comm(copt);
    auto transport = dsm::NetTransport::create(comm, uint32_t(layout->bytesPerBrick()));
    if (!transport) {
        std::fprintf(stderr, "transport: %s\n", transport.message().c_str());
        return 2;
    }
    std::atomic<bool> victimGone{false};
    comm.onPeerLost([&](int peer, std::string_view why) {
        if (peer == victim) victimGone = true;
        std::fprintf(stderr, "rank %d: lost rank %d (%.*s)\n", rank, peer, int(why.size()), why.data());
    });
    if (Status s = comm.join(cluster.value()); !s) {
        std::fprintf(stderr, "join: %s\n", s.message().c_str());
        return 2;
    }

    dsm::StoreContext ctx;
    ctx.layout = &layout.value();
    ctx.source = source.get();
    ctx.transport = transport->get();
    ctx.rank = rank;
    ctx.firstOwner = 1;
    ctx.owners = size - 1;
    auto store = dsm::VolumeStore::create(opt, ctx);
    if (!store) {
        std::fprintf(stderr, "rank %d: %s\n", rank, store.message().c_str());
        return 3;
    }
    if (Status s = comm.barrier(); !s) {
        std::fprintf(stderr, "barrier: %s\n", s.message().c_str());
        return 2;
    }
    dsm::VolumeStore& st = *store.value();
    const auto& p = layout->paddedDims();

    auto readAll = [&](auto& access, uint64_t xFrom, uint64_t xTo, uint64_t& bad) {
        std::vector<volume::CellCoord> cells;
        std::vector<volume::CellCorners> out;
        for (uint64_t x = xFrom; x < xTo && x + 1 < p[0]; ++x)
            for (uint64_t y = 0; y + 1 < p[1]; ++y) {
                cells.clear();
                for (uint64_t z = 0; z + 1 < p[2]; ++z) cells.push_back({x, y, z});
                out.resize(cells.size());
                access.loadCells(cells.data(), cells.size(), out.data());
                for (size_t i = 0; i < cells.size(); ++i)
                    for (int k = 0; k < 8; ++k)
                        if (out[i].v[k] != float(oracleValue(x + (k >> 2 & 1), y + (k >> 1 & 1), cells[i].z + (k & 1))))
                            ++bad;
            }
    };

    int rc = 0;
    if (scenario == "verify") {
        uint64_t bad = 0;
        for (int pass = 0; pass < passes; ++pass) {
            // Several threads per node, as the renderer has.
            std::vector<std::thread> ts;
            std::atomic<uint64_t> badAll{0};
            for (int t = 0; t < 2; ++t)
                ts.emplace_back([&, t] {
                    uint64_t b = 0;
                    dsm::visitAccess<uint8_t>(st, [&](auto make) {
                        auto a = make();
                        readAll(a, uint64_t(t) * p[0] / 2, uint64_t(t + 1) * p[0] / 2 + 1, b);
                    });
                    badAll += b;
                });
            for (auto& t : ts) t.join();
            bad += badAll;
            if (st.page()) st.page()->evictAll();
            if (st.object()) st.object()->clearCache();
        }
        Status s = st.status();
        std::printf("rank %d: %s; %llu bad corners; %s\n", rank, opt.describe().c_str(),
                    (unsigned long long)bad, st.statsSummary().c_str());
        if (bad || !s.ok()) {
            std::fprintf(stderr, "rank %d: FAILED: %llu bad, status: %s\n", rank,
                         (unsigned long long)bad, s.ok() ? "ok" : s.message().c_str());
            rc = 1;
        }
        (void)comm.barrier();
    } else if (scenario == "kill-owner" || scenario == "hang-owner") {
        if (rank == victim && scenario == "hang-owner") {
            // Stop answering: the next request blocks this rank's loop for a while, then fails.
            std::this_thread::sleep_for(std::chrono::milliseconds(300));
            transport.value()->setServer([](uint64_t, uint64_t) -> Result<const uint8_t*> {
                std::this_thread::sleep_for(std::chrono::milliseconds(4000));
                return fail("hung on purpose");
            });
            std::this_thread::sleep_for(std::chrono::milliseconds(6000));
        } else if (rank == victim) {
            std::this_thread::sleep_for(std::chrono::milliseconds(300));
            std::fflush(stdout);
            ::_exit(0);  // abrupt: no Bye, no flush of the connections
        }
        if (rank == 1) {
            // Read the victim's bricks over and over (dropping the cache) until the DSM fails.
            const auto t0 = std::chrono::steady_clock::now();
            std::chrono::steady_clock::time_point gone{};
            bool failed = false;
            volatile float sink = 0;  // the reads must happen
            while (std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(boundMs + 3000)) {
                dsm::visitAccess<uint8_t>(st, [&](auto make) {
                    auto a = make();
                    for (uint64_t b = 0; b < layout->numBricks(); ++b) {
                        if (st.ownership()->owner(b) != victim) continue;
                        auto o = layout->brickOrigin(b);
                        sink = sink + a.voxel(o[0] + 1, o[1] + 2, o[2] + 3);
                        if (!st.status().ok()) break;  // the renderer checks per tile
                    }
                });
                if (st.page()) st.page()->evictAll();
                if (st.object()) st.object()->clearCache();
                if ((victimGone || (scenario == "hang-owner" &&
                                    std::chrono::steady_clock::now() - t0 > std::chrono::milliseconds(300))) &&
                    gone == std::chrono::steady_clock::time_point{})
                    gone = std::chrono::steady_clock::now();
                if (!st.status().ok()) {
                    failed = true;
                    break;
                }
            }
            const auto now = std::chrono::steady_clock::now();
            const double afterLoss = gone == std::chrono::steady_clock::time_point{}
                                         ? -1
                                         : std::chrono::duration<double, std::milli>(now - gone).count();
            const std::string msg = st.status().ok() ? "" : st.status().message();
            std::printf("rank 1: error after %.0f ms from the loss: %s\n", afterLoss, msg.c_str());
            std::printf("rank 1: %s\n", st.statsSummary().c_str());
            const std::string want = "owned by rank " + std::to_string(victim);
            if (!failed || msg.find(want) == std::string::npos ||
                std::chrono::duration<double, std::milli>(now - t0).count() > boundMs + 300) {
                std::fprintf(stderr, "rank 1: FAILED: expected an error naming rank %d within %d ms\n",
                             victim, boundMs);
                rc = 1;
            }
        } else if (rank != victim) {
            std::this_thread::sleep_for(std::chrono::milliseconds(1000));
        }
    }
    std::fflush(stdout);
    store.value().reset();
    comm.stop();
    return rc;
}

}  // namespace

int main(int argc, char** argv) { return run(argc, argv); }
