// `vmdsm completion`: the bash completion script for vmdsm, written from the program's own
// subcommands and options at the moment it runs, so it cannot fall behind them (cmake --install
// installs its output; cmake/Install.cmake). `--subcommands` lists the subcommands, one a line, and
// `--describe NAME` prints one's description: the man pages are made from them and `--help`.
//
// Hidden from `vmdsm --help` (group ""): packaging runs it, users rarely do. Main thread only.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "app/commands.h"

namespace vmdsm::app {

namespace {

struct CompletionOptions {
    bool list = false;
    std::string describe;
};

// The subcommands `vmdsm --help` shows (not this one, not any other hidden one).
std::vector<const CLI::App*> visibleSubcommands(const CLI::App& app) {
    return app.get_subcommands([](const CLI::App* s) { return !s->get_group().empty(); });
}

// Every spelling of every option of `cmd` but the hidden and the deprecated ones
// (deprecated_alias.h puts those in a group of their own): "-o --output --width ...".
std::string optionWords(const CLI::App& cmd) {
    std::string words;
    for (const CLI::Option* opt : cmd.get_options()) {
        const std::string& group = opt->get_group();
        if (group.empty() || group.rfind("Deprecated", 0) == 0 || opt->get_positional()) continue;
        for (const std::string& s : opt->get_snames()) words += " -" + s;
        for (const std::string& l : opt->get_lnames()) words += " --" + l;
    }
    return words.empty() ? words : words.substr(1);
}

// Option and subcommand names are [A-Za-z0-9_-] (CLI11's rule), so no word needs quoting.
std::string bashScript(const CLI::App& app) {
    std::string subs;
    for (const CLI::App* s : visibleSubcommands(app)) subs += s->get_name() + " ";
    std::string out =
        "# bash completion for vmdsm: subcommands, then each subcommand's options; file names "
        "elsewhere.\n"
        "# Written by `vmdsm completion` from the program itself; do not edit.\n"
        "_vmdsm() {\n"
        "    local cur=${COMP_WORDS[COMP_CWORD]} sub= words= i\n"
        "    for ((i = 1; i < COMP_CWORD; i++)); do\n"
        "        # `vmdsm launch [OPTIONS] -- render ...`: after -- comes a command of its own.\n"
        "        if [[ ${COMP_WORDS[i]} == -- ]]; then sub=; continue; fi\n"
        "        if [[ -z $sub && ${COMP_WORDS[i]} != -* ]]; then sub=${COMP_WORDS[i]}; fi\n"
        "    done\n"
        "    case $sub in\n"
        "        '') words='" + subs + optionWords(app) + "' ;;\n";
    for (const CLI::App* s : visibleSubcommands(app))
        out += "        " + s->get_name() + ") words='" + optionWords(*s) + "' ;;\n";
    out +=
        "        *) return 0 ;;\n"
        "    esac\n"
        "    # In a subcommand only an option is completed here; -o default completes file names.\n"
        "    if [[ -z $sub || $cur == -* ]]; then\n"
        "        COMPREPLY=($(compgen -W \"$words\" -- \"$cur\"))\n"
        "    fi\n"
        "}\n"
        "complete -o default -F _vmdsm vmdsm\n";
    return out;
}

int runCompletion(const CLI::App& app, const CompletionOptions& o) {
    if (!o.describe.empty()) {
        for (const CLI::App* s : visibleSubcommands(app))
            if (s->get_name() == o.describe) {
                std::printf("%s\n", s->get_description().c_str());
                return 0;
            }
        std::fprintf(stderr, "vmdsm completion: error: no subcommand \"%s\"\n", o.describe.c_str());
        return 1;
    }
    if (o.list) {
        for (const CLI::App* s : visibleSubcommands(app))
            std::printf("%s\n", s->get_name().c_str());
        return 0;
    }
    std::fputs(bashScript(app).c_str(), stdout);
    return 0;
}

}  // namespace

void addCompletionCommand(CLI::App& app, int& exitCode) {
    auto* cmd = app.add_subcommand(
        "completion", "Print the bash completion script for vmdsm (source it, or install it as "
                      "share/bash-completion/completions/vmdsm)");
    cmd->group("");  // hidden from vmdsm --help
    auto o = std::make_shared<CompletionOptions>();
    cmd->add_flag("--subcommands", o->list, "List the subcommands, one a line");
    cmd->add_option("--describe", o->describe, "Print the description of subcommand NAME");
    cmd->callback([cmd, o, &exitCode] { exitCode = runCompletion(*cmd->get_parent(), *o); });
}

}  // namespace vmdsm::app
