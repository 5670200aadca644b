# Run by `cmake --install` (cmake/Install.cmake sets VMDSM_PROGRAM, VMDSM_HELP2MAN, VMDSM_VERSION,
# VMDSM_DOCS_DIR, VMDSM_MANDIR, VMDSM_DATADIR): writes the bash completion script and the man
# pages into VMDSM_DOCS_DIR from the built program, then installs them under the prefix (file()
# INSTALL honours DESTDIR and records them in install_manifest.txt).
#
# Man pages: vmdsm(1) from `vmdsm --help`, vmdsm-SUB(1) from `vmdsm SUB --help` for each
# subcommand `vmdsm completion --subcommands` lists (help2man runs a two-line wrapper named
# vmdsm-SUB, the name git's pages use too).

function(vmdsm_run out)
  execute_process(COMMAND ${ARGN} OUTPUT_VARIABLE text ERROR_VARIABLE err RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    string(REPLACE ";" " " cmd "${ARGN}")
    message(FATAL_ERROR "vmdsm install: `${cmd}` failed (${rc}): ${err}")
  endif()
  set(${out} "${text}" PARENT_SCOPE)
endfunction()

function(vmdsm_destination var relative)
  if(IS_ABSOLUTE "${relative}")
    set(${var} "${relative}" PARENT_SCOPE)
  else()
    set(${var} "${CMAKE_INSTALL_PREFIX}/${relative}" PARENT_SCOPE)
  endif()
endfunction()

file(REMOVE_RECURSE "${VMDSM_DOCS_DIR}")
file(MAKE_DIRECTORY "${VMDSM_DOCS_DIR}/man1")

vmdsm_run(completion "${VMDSM_PROGRAM}" completion)
file(WRITE "${VMDSM_DOCS_DIR}/vmdsm" "${completion}")
vmdsm_destination(completions "${VMDSM_DATADIR}/bash-completion/completions")
file(INSTALL "${VMDSM_DOCS_DIR}/vmdsm" DESTINATION "${completions}")

if(NOT VMDSM_HELP2MAN)
  message(WARNING "vmdsm install: help2man was not found when the build was configured: no man "
                  "pages (apt-get install help2man, then configure again)")
  return()
endif()

set(see_also "${VMDSM_DOCS_DIR}/see-also.h2m")
vmdsm_run(subcommands "${VMDSM_PROGRAM}" completion --subcommands)
string(REGEX MATCHALL "[^\n]+" subcommands "${subcommands}")
set(refs "")
foreach(sub IN LISTS subcommands)
  string(APPEND refs ".BR vmdsm-${sub} (1)\n")
endforeach()
file(WRITE "${see_also}"
  "[SEE ALSO]\n${refs}\nThe documentation in the source tree: README.md and docs/ (docs/cli.md: "
  "the options every subcommand shares).\n")
set(help2man "${VMDSM_HELP2MAN}" --no-info --no-discard-stderr "--version-string=${VMDSM_VERSION}")

vmdsm_run(ignored ${help2man} "--include=${see_also}"
  "--name=distributed interactive ray tracing of large scalar volumes"
  "--output=${VMDSM_DOCS_DIR}/man1/vmdsm.1" "${VMDSM_PROGRAM}")
set(pages "${VMDSM_DOCS_DIR}/man1/vmdsm.1")
file(WRITE "${see_also}" "[SEE ALSO]\n.BR vmdsm (1)\n")
foreach(sub IN LISTS subcommands)
  vmdsm_run(description "${VMDSM_PROGRAM}" completion --describe ${sub})
  string(STRIP "${description}" description)
  string(REPLACE ";" "," description "${description}")  # a ';' would split the argument list
  set(wrapper "${VMDSM_DOCS_DIR}/vmdsm-${sub}")
  file(WRITE "${wrapper}" "#!/bin/sh\nexec '${VMDSM_PROGRAM}' ${sub} \"$@\"\n")
  file(CHMOD "${wrapper}" PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE)
  vmdsm_run(ignored ${help2man} "--include=${see_also}" "--name=${description}"
    "--output=${VMDSM_DOCS_DIR}/man1/vmdsm-${sub}.1" "${wrapper}")
  list(APPEND pages "${VMDSM_DOCS_DIR}/man1/vmdsm-${sub}.1")
endforeach()
vmdsm_destination(mandir "${VMDSM_MANDIR}/man1")
file(INSTALL ${pages} DESTINATION "${mandir}")
