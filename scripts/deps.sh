# Sourced by the scripts: installs the Debian packages biasreg needs, and only
# those missing (nothing, and no apt-get call, when all are there).
# Usage: biasreg_install_deps build|plots|peer|fuzz|tidy|report|docs ...

biasreg_packages_build=(cmake make g++ libeigen3-dev libfmt-dev libgtest-dev libbenchmark-dev
                        libtomlplusplus-dev libcli11-dev nlohmann-json3-dev librandom123-dev
                        pybind11-dev python3-dev python3-numpy python3-pytest python3-matplotlib
                        libopenmpi-dev openmpi-bin libboost-dev libgeographiclib-dev libpcap-dev
                        libsleef-dev python3-venv python3-setuptools python3-wheel python3-pip)
biasreg_packages_plots=(python3 python3-matplotlib python3-numpy)
biasreg_packages_peer=(python3 python3-numpy python3-scipy time)
biasreg_packages_fuzz=(clang libclang-rt-14-dev libomp-14-dev)
biasreg_packages_tidy=(clang-tidy)
# The test of report.html in a real browser (tests/report/browser_test.py).
biasreg_packages_report=(chromium)
biasreg_packages_docs=(doxygen mkdocs mkdocs-material python3-pymdownx libjs-katex mkdocstrings
                       mkdocstrings-python-handlers black git)

biasreg_install_deps() {
  local wanted=() missing=() group pkg
  for group in "$@"; do
    local -n list="biasreg_packages_${group}"
    wanted+=("${list[@]}")
  done
  for pkg in "${wanted[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
      missing+=("$pkg")
    fi
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "biasreg: installing ${missing[*]}" >&2
  local sudo=()
  [ "$(id -u)" -ne 0 ] && sudo=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq >/dev/null
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

# The Python that has matplotlib: Debian's /usr/bin/python3 first (the first
# python3 on PATH may be another interpreter without it).
biasreg_plot_python() {
  local candidate
  for candidate in /usr/bin/python3 "$(command -v python3 2>/dev/null)"; do
    if [ -x "$candidate" ] && "$candidate" -c 'import matplotlib, numpy' 2>/dev/null; then
      echo "$candidate"
      return 0
    fi
  done
  echo "biasreg: no python3 with matplotlib and numpy (apt-get install python3-matplotlib)" >&2
  return 1
}
