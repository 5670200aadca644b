// `vmdsm bench-dsm`: the DSM micro-benchmarks, each beside its bare C program measured in the
// same run (bench/dsm/dsm_bench.h; docs/dsm.md holds the table and how to read it).
#include <cstdio>
#include <fstream>

#include "app/commands.h"
#include "app/deprecated_alias.h"
#include "bench/dsm/dsm_bench.h"

namespace vmdsm::app {

void addBenchDsmCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "bench-dsm",
        "Measure the page DSM (local and remote faults, 4 KB and 32 KB, handler placement, "
        "UFFDIO_COPY vs UFFDIO_CONTINUE) and the object DSM (hit time per associativity, miss "
        "penalty) against bare C programs doing the same kernel work, in the same run");
    struct Opts {
        bench::DsmBenchOptions bench;
        std::string only, json;
        bool quiet = false;
    };
    auto o = std::make_shared<Opts>();
    cmd->add_option("--iters", o->bench.iters, "Faults or misses per run (default 2000)")
        ->check(CLI::Range(10, 1000000));
    cmd->add_option("--repeats", o->bench.repeats, "Runs per measurement; the median is shown (default 3)")
        ->check(CLI::Range(1, 100));
    cmd->add_option("--hit-iters", o->bench.hitIters, "Acquire+release pairs per hit run (default 2e7)");
    cmd->add_option("--cpu", o->bench.cpuA, "The faulting thread's CPU ('same core')");
    cmd->add_option("--other-cpu", o->bench.cpuB, "The 'other core'");
    cmd->add_option("--only", o->only, "Comma list of: local, remote, object, hits (default all)");
    cmd->add_option("--json-file", o->json, "Also write the rows as JSON to this file");
    deprecateAlias(cmd->add_option("--json", o->json), "bench-dsm", "--json-file");
    cmd->add_flag("-q,--quiet", o->quiet, "Print only the final table");
    cmd->callback([o, &exitCode] {
        bench::DsmBenchOptions b = o->bench;
        if (!o->only.empty()) {
            b.local = o->only.find("local") != std::string::npos;
            b.remote = o->only.find("remote") != std::string::npos;
            b.object = o->only.find("object") != std::string::npos;
            b.hits = o->only.find("hits") != std::string::npos;
        }
        if (!o->quiet) b.progress = [](const std::string& l) { std::fprintf(stderr, "%s\n", l.c_str()); };
        auto rows = bench::runDsmBenchmarks(b);
        if (!rows) {
            std::fprintf(stderr, "vmdsm bench-dsm: %s\n", rows.message().c_str());
            exitCode = 1;
            return;
        }
        std::printf("%s", bench::formatBenchTable(rows.value()).c_str());
        if (!o->json.empty()) {
            std::ofstream f(o->json);
            f << bench::benchJson(rows.value()).dump(2) << "\n";
            if (!f) {
                std::fprintf(stderr, "vmdsm bench-dsm: cannot write %s\n", o->json.c_str());
                exitCode = 1;
                return;
            }
        }
        exitCode = 0;
    });
}

}  // namespace vmdsm::app
