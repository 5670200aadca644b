# `cmake --install BUILD [--prefix P]`: the vmdsm program, a man page for it and one for each
# subcommand, and the bash completion script. Included by src/app/CMakeLists.txt, which defines
# the target vmdsm.
#
# The man pages and the completion script are written at install time, by the installed
# program's own build (cmake/InstallDocs.cmake): the pages from each `--help` through help2man
# (Debian package help2man, scripts/setup.sh), the completion by `vmdsm completion`, which reads
# the subcommands and options from the program's command-line parser. Neither can fall behind
# the program, and no build pays for them.
include(GNUInstallDirs)

install(TARGETS vmdsm RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

find_program(VMDSM_HELP2MAN help2man)
if(NOT VMDSM_HELP2MAN)
  message(STATUS "help2man not found: cmake --install will write no man pages "
                 "(apt-get install help2man, or bash scripts/setup.sh)")
endif()

install(CODE "
  set(VMDSM_PROGRAM \"$<TARGET_FILE:vmdsm>\")
  set(VMDSM_HELP2MAN \"${VMDSM_HELP2MAN}\")
  set(VMDSM_VERSION \"${PROJECT_VERSION}\")
  set(VMDSM_DOCS_DIR \"${CMAKE_CURRENT_BINARY_DIR}/install-docs\")
  set(VMDSM_MANDIR \"${CMAKE_INSTALL_MANDIR}\")
  set(VMDSM_DATADIR \"${CMAKE_INSTALL_DATADIR}\")
")
install(SCRIPT ${PROJECT_SOURCE_DIR}/cmake/InstallDocs.cmake)
