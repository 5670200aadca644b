// Subcommands of the `vmdsm` program. Each add*Command registers one CLI11 subcommand and its
// callback; the callback returns the process exit status through `exitCode`.
// Called from main only, on the main thread.
#pragma once

#include <CLI/CLI.hpp>

namespace vmdsm::app {

// Each registers a subcommand on `app`; when it runs, its result goes to `exitCode`.
void addInfoCommand(CLI::App& app, int& exitCode);
void addRenderCommand(CLI::App& app, int& exitCode);
void addGenCommand(CLI::App& app, int& exitCode);
void addLaunchCommand(CLI::App& app, int& exitCode);
void addNetTestCommand(CLI::App& app, int& exitCode);
void addBrickCommand(CLI::App& app, int& exitCode);
void addViewCommand(CLI::App& app, int& exitCode);
void addBenchDsmCommand(CLI::App& app, int& exitCode);
void addSessionCommand(CLI::App& app, int& exitCode);
// Hidden from --help: the bash completion script and the man pages' subcommand list.
void addCompletionCommand(CLI::App& app, int& exitCode);

}  // namespace vmdsm::app
