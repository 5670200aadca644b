// The DSM micro-benchmarks, each beside its bare C program measured in the same
// run; the same code runs as `vmdsm bench-dsm`. See src/vmdsm/dsm_bench.h and docs/dsm.md.
//   dsm_bench [--iters N] [--repeats R] [--only local,remote,object,hits] [--json FILE]
#include <cstdio>
#include <fstream>

#include <CLI/CLI.hpp>

#include "vmdsm/dsm_bench.h"

int main(int argc, char** argv) {
    CLI::App app{"DSM micro-benchmarks against bare C programs"};
    vmdsm::dsm::DsmBenchOptions o;
    std::string only, json;
    app.add_option("--iters", o.iters, "faults or misses per run")->check(CLI::Range(10, 1000000));
    app.add_option("--repeats", o.repeats, "runs per measurement (median reported)")->check(CLI::Range(1, 100));
    app.add_option("--hit-iters", o.hitIters, "acquire+release pairs per hit run");
    app.add_option("--only", only, "comma list of local,remote,object,hits");
    app.add_option("--json", json, "also write the rows as JSON");
    CLI11_PARSE(app, argc, argv);
    if (!only.empty()) {
        o.local = only.find("local") != std::string::npos;
        o.remote = only.find("remote") != std::string::npos;
        o.object = only.find("object") != std::string::npos;
        o.hits = only.find("hits") != std::string::npos;
    }
    o.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
    auto rows = vmdsm::dsm::runDsmBenchmarks(o);
    if (!rows) {
        std::fprintf(stderr, "dsm_bench: %s\n", rows.message().c_str());
        return 1;
    }
    std::printf("%s", vmdsm::dsm::formatBenchTable(rows.value()).c_str());
    if (!json.empty()) std::ofstream(json) << vmdsm::dsm::benchJson(rows.value()).dump(2) << "\n";
    return 0;
}
