# The Python package `debunch` (pybind11): build/python/debunch/ holds __init__.py and the
# extension _core, so `PYTHONPATH=build/python python3 -c "import debunch"` works from the
# build tree; `cmake --install` puts the same package into the Python's site directory.

# A sanitizer or fuzzing build instruments debunch_core; a Python interpreter without the
# sanitizer runtime could not load a module linked against it, so there is no module then.
if(NOT "${DEBUNCH_SANITIZE}" STREQUAL "" OR DEBUNCH_BUILD_FUZZ)
  message(STATUS "debunch Python module: skipped in sanitizer/fuzz builds")
  return()
endif()

# Debian's numpy, pytest and pybind11 belong to the system interpreter; another python3 may
# come first on PATH (pyenv, conda). Use /usr/bin/python3 unless the user chose one.
if(NOT DEFINED Python3_EXECUTABLE)
  if(DEFINED Python_EXECUTABLE)
    set(Python3_EXECUTABLE "${Python_EXECUTABLE}")
  elseif(DEFINED PYTHON_EXECUTABLE)
    set(Python3_EXECUTABLE "${PYTHON_EXECUTABLE}")
  elseif(EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
endif()
if(DEFINED Python3_EXECUTABLE)
  set(Python3_EXECUTABLE "${Python3_EXECUTABLE}" CACHE FILEPATH "Python interpreter for the debunch module")
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)  # Debian: pybind11-dev
message(STATUS "debunch Python module for ${Python3_EXECUTABLE} (Python ${Python3_VERSION})")

set(DEBUNCH_PY_DIR ${CMAKE_BINARY_DIR}/python/debunch)

pybind11_add_module(debunch_python MODULE NO_EXTRAS src/debunch_py.cpp)
target_link_libraries(debunch_python PRIVATE debunch_core)
# Env(backend="sumo"): the SUMO corridor, when the build has it. Its static
# library goes into this shared module, so it is built position-independent.
if(DEBUNCH_HAVE_SUMO)
  set_target_properties(debunch_sumo PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_link_libraries(debunch_python PRIVATE debunch_sumo)
  target_compile_definitions(debunch_python PRIVATE DEBUNCH_HAVE_SUMO)
endif()
set_target_properties(debunch_python PROPERTIES
  OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${DEBUNCH_PY_DIR})

# The pure-Python part of the package, copied next to the extension at build time.
file(GLOB DEBUNCH_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/debunch/*.py)
set(DEBUNCH_PY_COPIES)
foreach(src ${DEBUNCH_PY_SOURCES})
  get_filename_component(fname ${src} NAME)
  add_custom_command(
    OUTPUT ${DEBUNCH_PY_DIR}/${fname}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${DEBUNCH_PY_DIR}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${DEBUNCH_PY_DIR}/${fname}
    DEPENDS ${src}
    COMMENT "Copying python/src/debunch/${fname}")
  list(APPEND DEBUNCH_PY_COPIES ${DEBUNCH_PY_DIR}/${fname})
endforeach()
add_custom_target(debunch_python_files ALL DEPENDS ${DEBUNCH_PY_COPIES})
add_dependencies(debunch_python debunch_python_files)

# Install into the interpreter's site directory below CMAKE_INSTALL_PREFIX (Debian:
# lib/python3.X/dist-packages, which /usr/local/... puts on sys.path; else site-packages).
# Debian's python3 reads /usr/lib/python3/dist-packages, not /usr/lib/python3.X/...: when
# the prefix is /usr (the .deb, cmake/debunch_cpack.cmake) the directory is chosen at
# install time, since CPack installs the same build tree into a staging .../usr.
execute_process(
  COMMAND ${Python3_EXECUTABLE} -c [=[
import sys, sysconfig
scheme = sysconfig.get_default_scheme() if hasattr(sysconfig, "get_default_scheme") else "posix_prefix"
debian = "deb_system" in sysconfig.get_scheme_names()
if scheme == "posix_local" or debian:
    print("lib/python%d.%d/dist-packages" % sys.version_info[:2], end="")
else:
    p = sysconfig.get_path("platlib", "posix_prefix", vars={"base": "/@", "platbase": "/@"})
    print(p[3:], end="")
print(";debian" if debian else ";other", end="")
]=]
  OUTPUT_VARIABLE _debunch_site RESULT_VARIABLE _debunch_site_rc)
set(_debunch_debian FALSE)
if(_debunch_site_rc EQUAL 0 AND _debunch_site MATCHES "^([^;]+);(.*)$")
  set(_debunch_site "${CMAKE_MATCH_1}")
  if(CMAKE_MATCH_2 STREQUAL "debian")
    set(_debunch_debian TRUE)
  endif()
else()
  set(_debunch_site "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages")
endif()
# Chosen by the user (-DDEBUNCH_PYTHON_INSTALL_DIR=...): used as given, for every prefix.
set(_debunch_py_auto FALSE)
if(NOT DEFINED DEBUNCH_PYTHON_INSTALL_DIR OR DEBUNCH_PYTHON_INSTALL_DIR STREQUAL _debunch_site)
  set(_debunch_py_auto TRUE)
endif()
set(DEBUNCH_PYTHON_INSTALL_DIR "${_debunch_site}" CACHE STRING
    "Where `cmake --install` puts the debunch Python package (relative to the prefix)")
set(_debunch_py_dest "${DEBUNCH_PYTHON_INSTALL_DIR}/debunch")
if(_debunch_py_auto AND _debunch_debian)
  install(CODE "
    if(CMAKE_INSTALL_PREFIX MATCHES \"(^|/)usr/?$\")
      set(_debunch_py_dir lib/python3/dist-packages)
    else()
      set(_debunch_py_dir \"${DEBUNCH_PYTHON_INSTALL_DIR}\")
    endif()")
  set(_debunch_py_dest "\${_debunch_py_dir}/debunch")  # expanded by the install script
endif()
install(TARGETS debunch_python LIBRARY DESTINATION ${_debunch_py_dest})
install(FILES ${DEBUNCH_PY_SOURCES} DESTINATION ${_debunch_py_dest})
# For the Debian package's dependency on this Python (cmake/debunch_cpack.cmake).
set(DEBUNCH_PYTHON_VERSION "${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}" PARENT_SCOPE)

# The pytest suite, run by `ctest` (it compares against the debunch CLI).
if(DEBUNCH_BUILD_TESTS)
  add_test(NAME python_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_tests PROPERTIES
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;DEBUNCH_CLI=$<TARGET_FILE:debunch>;PYTHONDONTWRITEBYTECODE=1"
    TIMEOUT 300)
endif()
