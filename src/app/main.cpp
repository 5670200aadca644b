// vmdsm: distributed interactive ray tracing of large scalar volumes. One program, subcommands.
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

#include "app/cluster_bootstrap.h"
#include "app/commands.h"
#include "app/version.h"
#include "volume/dataset_writer.h"

namespace {

// On Ctrl-C or SIGTERM: remove any half-written output, then die of the signal as usual.
void onSignal(int sig) {
    vmdsm::volume::removeTemporaryFilesOnSignal();
    std::signal(sig, SIG_DFL);
    std::raise(sig);
}

}  // namespace

int main(int argc, char** argv) {
    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);
    std::signal(SIGHUP, onSignal);
    vmdsm::app::installMpiBootstrap();  // a no-op in a program built without MPI

    CLI::App app{
        "vmdsm: distributed interactive isosurface and MIP ray tracing of scalar volumes larger "
        "than one machine's memory, over a page-based (userfaultfd) or object distributed shared "
        "memory."};
    app.require_subcommand(1);
    app.set_version_flag("--version", vmdsm::app::versionString(),
                         "Print the version and the git revision it was built from, then exit");
    app.footer(
        "Run 'vmdsm SUBCOMMAND --help' for the options of each subcommand (docs/cli.md: the "
        "vocabulary they share). Exit status: 0 done, 1 failed, 2 a usage error (an unknown "
        "option, a missing or malformed argument).");
    int exitCode = 0;
    // Added group by group: --help lists the subcommands under these headings in this order.
    vmdsm::app::addBrickCommand(app, exitCode);
    vmdsm::app::addGenCommand(app, exitCode);
    vmdsm::app::addInfoCommand(app, exitCode);
    vmdsm::app::addRenderCommand(app, exitCode);
    vmdsm::app::addViewCommand(app, exitCode);
    vmdsm::app::addSessionCommand(app, exitCode);
    vmdsm::app::addLaunchCommand(app, exitCode);
    vmdsm::app::addNetTestCommand(app, exitCode);
    vmdsm::app::addBenchDsmCommand(app, exitCode);
    vmdsm::app::addCompletionCommand(app, exitCode);
    for (const auto& [group, names] :
         {std::pair<const char*, std::vector<const char*>>{"Data", {"brick", "gen", "info"}},
          {"Rendering", {"render", "view", "session"}},
          {"Cluster", {"launch", "net-test"}},
          {"Benchmarks", {"bench-dsm"}}})
        for (const char* name : names) app.get_subcommand(name)->group(group);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        // --help and --version end the parse with status 0; every other parse error is a usage
        // error, whatever CLI11's own code for it.
        return app.exit(e) == 0 ? 0 : vmdsm::app::kUsageErrorExit;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vmdsm: error: %s\n", e.what());
        return 1;
    }
    return exitCode;
}
