#!/usr/bin/env bash
# Builds the Debian package of a build tree (cpack -G DEB), installs it with apt-get, runs
# the installed debunch from a directory with no source tree (reproduce --quick, serve
# --help, the Python module, the man pages), and purges it again on exit, so that no later
# run picks up an installed copy. As root (or with sudo).
#   packaging/deb-test.sh [BUILD_DIR]     (default: build; built already)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
apt_get=("${sudo_cmd[@]}" apt-get -o DPkg::Lock::Timeout=300 -y -qq)

tmp="$(mktemp -d /tmp/debunch-deb.XXXXXX)"
installed=0
cleanup() {
  if [ "$installed" -eq 1 ]; then
    "${apt_get[@]}" purge debunch > "$tmp/purge.log" 2>&1 || cat "$tmp/purge.log" >&2
    if dpkg-query -W -f='${Status}' debunch 2>/dev/null | grep -q "installed"; then
      echo "deb-test: debunch is still installed" >&2
    fi
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT
trap 'exit 130' INT TERM  # the EXIT trap purges then too

if dpkg-query -W -f='${Status}' debunch 2>/dev/null | grep -q "install ok installed"; then
  echo "deb-test: purging a debunch package left installed"
  "${apt_get[@]}" purge debunch > /dev/null
fi

# The package: built from the build tree as it is (cpack installs it into a staging /usr).
(cd "$tmp" && cpack -G DEB --config "$build/CPackConfig.cmake" -B "$tmp/pkg") > "$tmp/cpack.log" 2>&1 \
  || { cat "$tmp/cpack.log"; exit 1; }
deb="$(ls "$tmp"/pkg/debunch_*.deb)"
echo "deb-test: $(basename "$deb") ($(du -h "$deb" | cut -f1))"
dpkg-deb -f "$deb" Package Version Architecture Maintainer Depends Recommends
[ "$(dpkg-deb -f "$deb" Package)" = debunch ] || { echo "deb-test: package is not named debunch"; exit 1; }
dpkg-deb -c "$deb" > "$tmp/contents.txt"
expected=(./usr/bin/debunch ./usr/share/debunch/figures/plot.py ./usr/lib/cmake/debunch/debunch-config.cmake
          ./usr/include/debunch/sim/simulation.hpp ./usr/lib/python3/dist-packages/debunch/__init__.py)
have_man=0
if [ -e "$build/man/pages.stamp" ]; then
  have_man=1
  expected+=(./usr/share/man/man1/debunch.1 ./usr/share/man/man1/debunch-reproduce.1)
else
  echo "deb-test: this build has no man pages (help2man was not found when it was configured)"
fi
for f in "${expected[@]}"; do
  grep -q " $f\$" "$tmp/contents.txt" || { echo "deb-test: $f is not in the package"; exit 1; }
done

installed=1  # from here on, the trap purges
(cd "$tmp/pkg" && "${apt_get[@]}" install "./$(basename "$deb")") > "$tmp/install.log" 2>&1 \
  || { cat "$tmp/install.log"; exit 1; }
echo "deb-test: installed"

# Outside any source tree, with nothing of the build on the paths.
mkdir "$tmp/run" && cd "$tmp/run"
unset PYTHONPATH
export PATH=/usr/bin:/bin
[ "$(command -v debunch)" = /usr/bin/debunch ] || { echo "deb-test: debunch is not /usr/bin/debunch"; exit 1; }
debunch --version
debunch reproduce --quick --out "$tmp/run/reproduce" > reproduce.log 2> reproduce.err \
  || { cat reproduce.log reproduce.err; exit 1; }
tail -n 2 reproduce.log
[ -s "$tmp/run/reproduce/report.md" ] || { echo "deb-test: no report.md"; exit 1; }
if grep -qi "warning" reproduce.err; then echo "deb-test: reproduce warned:"; cat reproduce.err; exit 1; fi
grep -q "and its figures in" reproduce.log || { echo "deb-test: reproduce drew no figures"; exit 1; }
ls "$tmp/run/reproduce/figures" | grep -q '\.png$' || { echo "deb-test: no figure files"; exit 1; }
debunch serve --help > serve-help.txt
grep -q "^Usage:.*serve" serve-help.txt || { cat serve-help.txt; exit 1; }
echo "deb-test: debunch serve --help OK"
/usr/bin/python3 -c "import debunch, sys; print('deb-test: import debunch from', debunch.__file__)" > python.txt
cat python.txt
grep -q "from /usr/lib/python3/dist-packages/debunch/" python.txt || { echo "deb-test: not the installed module"; exit 1; }
if [ "$have_man" -eq 1 ]; then
  [ -e /usr/share/man/man1/debunch-simulate.1 ] || { echo "deb-test: no man page debunch-simulate"; exit 1; }
  man_page="$(man -w debunch-simulate 2>/dev/null || true)"
  echo "deb-test: man debunch-simulate: ${man_page:-/usr/share/man/man1/debunch-simulate.1 (no man command)}"
fi
echo "deb-test: OK"
