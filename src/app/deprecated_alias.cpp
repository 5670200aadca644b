#include "app/deprecated_alias.h"

#include <cstdio>

namespace vmdsm::app {

std::string deprecationNote(const std::string& command, const std::string& alias,
                            const std::string& replacement) {
    return "vmdsm " + command + ": warning: " + alias + " is deprecated, use " + replacement +
           " (the old spelling is removed in the next release)";
}

CLI::Option* deprecateAlias(CLI::Option* alias, const std::string& command,
                            const std::string& replacement) {
    const std::string note = deprecationNote(command, alias->get_name(), replacement);
    // A validator on the first value only: it runs once per use of the option, before the
    // value is stored, and changes nothing (an empty string means "valid").
    CLI::Validator warn(
        [note](std::string&) {
            std::fprintf(stderr, "%s\n", note.c_str());
            return std::string();
        },
        "");
    warn.application_index(0);
    alias->check(warn);
    alias->description("deprecated: use " + replacement);
    alias->group("Deprecated (removed in the next release)");
    return alias;
}

}  // namespace vmdsm::app
