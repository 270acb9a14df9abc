# The Debian package: `cpack -G DEB` in the build tree writes debunch_VERSION_ARCH.deb with
# everything `cmake --install` puts under /usr (packaging/deb-test.sh builds, installs,
# runs and purges it). The dependencies on shared libraries come from dpkg-shlibdeps; the
# Python module adds the interpreter and numpy, the figure scripts matplotlib.
set(DEBUNCH_PACKAGE_MAINTAINER "debunch maintainers <maintainers@users.noreply.debunch.example>"
    CACHE STRING "Maintainer field of the Debian package")

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME debunch)
set(CPACK_PACKAGE_VENDOR "debunch")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "${DEBUNCH_PACKAGE_MAINTAINER}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "bus bunching control simulator")
set(CPACK_RESOURCE_FILE_LICENSE ${PROJECT_SOURCE_DIR}/LICENSE)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)

set(CPACK_DEBIAN_PACKAGE_NAME debunch)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # debunch_0.1.0_amd64.deb
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "${DEBUNCH_PACKAGE_MAINTAINER}")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# The extended description (CPack indents it and writes " ." for the empty line); the
# synopsis is CPACK_PACKAGE_DESCRIPTION_SUMMARY.
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
"A discrete-event simulator of a looped, signalized bus corridor with holding at
stops, transit signal priority and cruise speed control; the classic controllers,
an MPC and a DPPO-trained multi-strategy controller, evaluated over many seeds on
the same random draws (debunch simulate, evaluate, train, reproduce, serve).

The package holds the debunch command and its manual pages, the figure scripts,
the Python module (import debunch), and the static libraries, headers and CMake
package (find_package(debunch)) for building against the simulator.")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(_debunch_deb_depends)
if(TARGET debunch_python AND DEBUNCH_PYTHON_VERSION MATCHES "^([0-9]+)\\.([0-9]+)$")
  # The extension module is built for this Python minor version only.
  math(EXPR _debunch_py_next "${CMAKE_MATCH_2} + 1")
  list(APPEND _debunch_deb_depends "python3 (>= ${DEBUNCH_PYTHON_VERSION})"
       "python3 (<< ${CMAKE_MATCH_1}.${_debunch_py_next})" python3-numpy)
endif()
if(DEBUNCH_HAVE_SUMO)
  # libsumocpp.so has no versioned soname, so dpkg-shlibdeps cannot name its package: the
  # sumo package it comes from, within the version it was built against.
  set(_debunch_sumo_dep sumo)
  execute_process(COMMAND dpkg-query -W [=[-f=${Version}]=] sumo
                  OUTPUT_VARIABLE _debunch_sumo_version RESULT_VARIABLE _debunch_rc ERROR_QUIET)
  if(_debunch_rc EQUAL 0 AND _debunch_sumo_version MATCHES "^([0-9]+:)?([0-9]+)\\.([0-9]+)")
    math(EXPR _debunch_sumo_next "${CMAKE_MATCH_3} + 1")
    set(_debunch_sumo_dep "sumo (>= ${CMAKE_MATCH_2}.${CMAKE_MATCH_3}), sumo (<< ${CMAKE_MATCH_2}.${_debunch_sumo_next})")
  endif()
  list(APPEND _debunch_deb_depends "${_debunch_sumo_dep}")
endif()
list(JOIN _debunch_deb_depends ", " CPACK_DEBIAN_PACKAGE_DEPENDS)  # merged with shlibdeps'
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "python3-matplotlib")  # the figures (figures/*.py)

include(CPack)
