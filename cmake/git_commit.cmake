# DEBUNCH_GIT_COMMIT: `git rev-parse --short HEAD` of the sources at configure time, or
# "unknown" without a .git (a source tarball) or without git. A commit re-runs the
# configure step (HEAD and the branch's ref are configure dependencies), so the
# commit that `debunch --version` prints follows the sources of a build tree.
set(DEBUNCH_GIT_COMMIT "unknown")
if(EXISTS "${PROJECT_SOURCE_DIR}/.git")
  find_package(Git QUIET)
  if(GIT_FOUND)
    execute_process(
      COMMAND "${GIT_EXECUTABLE}" -C "${PROJECT_SOURCE_DIR}" rev-parse --short HEAD
      OUTPUT_VARIABLE _debunch_commit OUTPUT_STRIP_TRAILING_WHITESPACE
      RESULT_VARIABLE _debunch_git_rc ERROR_QUIET)
    if(_debunch_git_rc EQUAL 0 AND NOT _debunch_commit STREQUAL "")
      set(DEBUNCH_GIT_COMMIT "${_debunch_commit}")
      # .git may be a file (a worktree): ask git where HEAD and the branch's ref live.
      execute_process(
        COMMAND "${GIT_EXECUTABLE}" -C "${PROJECT_SOURCE_DIR}" rev-parse --git-path HEAD
        OUTPUT_VARIABLE _debunch_head OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      execute_process(
        COMMAND "${GIT_EXECUTABLE}" -C "${PROJECT_SOURCE_DIR}" symbolic-ref -q HEAD
        OUTPUT_VARIABLE _debunch_ref OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      set(_debunch_watch "${_debunch_head}")
      if(NOT _debunch_ref STREQUAL "")
        execute_process(
          COMMAND "${GIT_EXECUTABLE}" -C "${PROJECT_SOURCE_DIR}" rev-parse --git-path "${_debunch_ref}"
          OUTPUT_VARIABLE _debunch_ref_file OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
        list(APPEND _debunch_watch "${_debunch_ref_file}")
      endif()
      foreach(_f IN LISTS _debunch_watch)
        if(NOT IS_ABSOLUTE "${_f}")
          set(_f "${PROJECT_SOURCE_DIR}/${_f}")
        endif()
        if(EXISTS "${_f}")  # a packed ref has no file of its own
          set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${_f}")
        endif()
      endforeach()
    endif()
  endif()
endif()
