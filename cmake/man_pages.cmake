# Writes the manual pages of the `debunch` command line with help2man, run at build time
# (apps/CMakeLists.txt): debunch.1 and one page per subcommand, debunch-simulate.1, ...
# (subcommands of subcommands too: debunch-scenario-random.1), each from the built
# binary's --help. The subcommands are read from the "Subcommands:" list of --help, so a
# new command gets its page without a change here.
#   cmake -DEXE=build/apps/debunch -DOUT_DIR=build/man -DHELP2MAN=/usr/bin/help2man
#         -DVERSION=0.1.0 [-DSTAMP=file] -P cmake/man_pages.cmake
foreach(v EXE OUT_DIR HELP2MAN VERSION)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "man_pages.cmake: -D${v}=... is required")
  endif()
endforeach()

file(MAKE_DIRECTORY "${OUT_DIR}")
file(GLOB _old "${OUT_DIR}/*.1")
if(_old)
  file(REMOVE ${_old})  # a removed subcommand leaves no stale page
endif()

# The "name description" lines of the Subcommands: section of `EXE WORDS --help`.
function(debunch_subcommands words out_names out_descriptions)
  execute_process(COMMAND "${EXE}" ${words} --help
                  OUTPUT_VARIABLE help RESULT_VARIABLE rc ERROR_QUIET)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "man_pages.cmake: '${EXE} ${words} --help' failed (${rc})")
  endif()
  string(REPLACE ";" "," help "${help}")
  string(REGEX REPLACE "\r?\n" ";" lines "${help}")
  set(names)
  set(descriptions)
  set(in_list FALSE)
  foreach(line IN LISTS lines)
    if(line MATCHES "^[Ss][Uu][Bb][Cc][Oo][Mm][Mm][Aa][Nn][Dd][Ss]:")
      set(in_list TRUE)
    elseif(in_list AND line MATCHES "^  ([A-Za-z0-9][A-Za-z0-9_-]*)( +(.*))?$")
      list(APPEND names "${CMAKE_MATCH_1}")
      string(STRIP "${CMAKE_MATCH_3}" d)
      list(APPEND descriptions "${d}")
    elseif(in_list AND NOT line MATCHES "^   ")
      set(in_list FALSE)  # a blank line or the next section ends the list
    endif()
  endforeach()
  set(${out_names} "${names}" PARENT_SCOPE)
  set(${out_descriptions} "${descriptions}" PARENT_SCOPE)
endfunction()

set(DEBUNCH_MAN_PAGES)  # every page written, for SEE ALSO

# One page for `debunch WORDS` (WORDS empty: the top page), then its subcommands'.
function(debunch_man_page words description parent)
  list(JOIN words "-" dashed)
  list(JOIN words " " spaced)
  if(words STREQUAL "")
    set(dashed "debunch")
    set(program "${EXE}")
  else()
    set(dashed "debunch-${dashed}")
    set(program "${EXE} ${spaced}")
  endif()
  debunch_subcommands("${words}" subs sub_descriptions)
  set(see_also)
  if(NOT parent STREQUAL "")
    list(APPEND see_also "\\fB${parent}\\fR(1)")
  endif()
  foreach(s IN LISTS subs)
    list(APPEND see_also "\\fB${dashed}-${s}\\fR(1)")
  endforeach()
  set(include_file "${OUT_DIR}/${dashed}.h2m")
  if(see_also)
    list(JOIN see_also ",\n" see_also_text)
    file(WRITE "${include_file}" "[SEE ALSO]\n${see_also_text}\n")
  else()
    file(WRITE "${include_file}" "")
  endif()
  execute_process(
    COMMAND "${HELP2MAN}" --no-info --no-discard-stderr --section=1
            "--version-string=${dashed} ${VERSION}" "--source=debunch ${VERSION}"
            "--name=${description}" "--include=${include_file}"
            "--output=${OUT_DIR}/${dashed}.1" "${program}"
    RESULT_VARIABLE rc ERROR_VARIABLE err)
  file(REMOVE "${include_file}")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "man_pages.cmake: help2man failed for '${dashed}': ${err}")
  endif()
  set(pages ${DEBUNCH_MAN_PAGES} "${dashed}.1")
  set(i 0)
  foreach(s IN LISTS subs)
    list(GET sub_descriptions ${i} d)
    math(EXPR i "${i} + 1")
    set(DEBUNCH_MAN_PAGES ${pages})
    set(sub_words ${words} ${s})
    debunch_man_page("${sub_words}" "${d}" "${dashed}")
    set(pages ${DEBUNCH_MAN_PAGES})
  endforeach()
  set(DEBUNCH_MAN_PAGES ${pages} PARENT_SCOPE)
endfunction()

debunch_man_page("" "bus bunching control: simulate, evaluate, train, reproduce" "")
list(LENGTH DEBUNCH_MAN_PAGES n)
message(STATUS "man pages: ${n} in ${OUT_DIR}")
if(DEFINED STAMP)
  file(WRITE "${STAMP}" "${DEBUNCH_MAN_PAGES}\n")
endif()
