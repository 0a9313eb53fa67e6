#!/usr/bin/env bash
# install-deps.sh: installs what the lab needs and is missing, and nothing else.
#
#   scripts/install-deps.sh            Debian packages, then the Python environment
#   scripts/install-deps.sh --system   only the Debian packages
#   scripts/install-deps.sh --venv     only the Python environment
#
# Debian packages: those of PACKAGES that dpkg-query does not list as installed are
# installed with apt-get (after one apt-get update), as root or through sudo.
# Python: $VENV (default .venv) is created with $PYTHON (default python3) and filled from
# requirements.txt; $VENV/.installed records the last successful install, so the step
# is skipped until requirements.txt changes. Running it twice changes nothing.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."

PACKAGES=(build-essential pkg-config libcjson-dev libcriterion-dev valgrind clang libclang-rt-dev libomp-dev
          libseccomp2)
PYTHON=${PYTHON:-python3}
VENV=${VENV:-.venv}
REQUIREMENTS=requirements.txt

say() { echo "install-deps: $*"; }
die() { echo "install-deps: error: $*" >&2; exit 1; }

installed() {
    dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q 'install ok installed'
}

# python3-venv is needed only by Debian's own python3 (it supplies ensurepip); a python3
# from elsewhere (pyenv, a container image) makes virtual environments without it.
python_needs_venv_package() {
    local py
    py=$(command -v "$PYTHON" 2>/dev/null) || return 0  # no python3 at all: the package brings it
    if dpkg-query -S "$(readlink -f "$py")" >/dev/null 2>&1; then
        installed python3-venv && return 1
        return 0
    fi
    "$PYTHON" -m venv --help >/dev/null 2>&1 && "$PYTHON" -c 'import ensurepip' 2>/dev/null \
        && return 1
    return 0
}

install_system() {
    command -v dpkg-query >/dev/null 2>&1 || \
        die "dpkg-query not found: this script installs Debian packages (Debian or Ubuntu)"
    local missing=() pkg
    for pkg in "${PACKAGES[@]}"; do
        installed "$pkg" || missing+=("$pkg")
    done
    python_needs_venv_package && missing+=(python3-venv)
    if [ ${#missing[@]} -eq 0 ]; then
        say "Debian packages: all present"
        return
    fi
    local sudo=()
    if [ "$(id -u)" -ne 0 ]; then
        command -v sudo >/dev/null 2>&1 || \
            die "missing ${missing[*]}; run as root or install sudo to apt-get install them"
        sudo=(sudo)
    fi
    say "installing ${missing[*]}"
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
        --no-install-recommends "${missing[@]}"
}

install_venv() {
    [ -f "$REQUIREMENTS" ] || die "$REQUIREMENTS not found in $(pwd)"
    if [ -f "$VENV/.installed" ] && [ ! "$REQUIREMENTS" -nt "$VENV/.installed" ] \
        && [ -x "$VENV/bin/python" ]; then
        say "$VENV: up to date with $REQUIREMENTS"
        return
    fi
    command -v "$PYTHON" >/dev/null 2>&1 || \
        die "$PYTHON not found: run 'make deps' (it installs python3 with apt-get)"
    "$PYTHON" -c 'import ensurepip, venv' 2>/dev/null || \
        die "$PYTHON cannot make a virtual environment: run 'make deps' (it installs python3-venv)"
    # a half-made environment (no pip, or its python gone) is made again from scratch
    if ! "$VENV/bin/python" -m pip --version >/dev/null 2>&1; then
        say "creating $VENV with $("$PYTHON" --version 2>&1)"
        rm -rf "$VENV"
        "$PYTHON" -m venv "$VENV" || die "$PYTHON -m venv failed: run 'make deps' (python3-venv)"
    fi
    say "installing $REQUIREMENTS into $VENV (once; a few minutes)"
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$REQUIREMENTS" || \
        die "pip could not install $REQUIREMENTS into $VENV (is the package index reachable?)"
    touch "$VENV/.installed"
}

case "${1:-}" in
    "") install_system; install_venv ;;
    --system) install_system ;;
    --venv) install_venv ;;
    -h | --help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//' ;;
    *) die "unknown option $1 (expected --system, --venv or nothing)" ;;
esac
