#!/usr/bin/env bash
# Build `fmusim`, the command-line FMU simulator of the Modelica Association's
# Reference-FMUs (https://github.com/modelica/Reference-FMUs), against the
# system libraries of Debian 12 (bookworm) with a single gcc call, instead of
# the upstream CMake build (which downloads and builds its own static
# SUNDIALS 7, libxml2 and zlib/minizip).
#
# Usage:
#   tools/build_fmusim.sh REFERENCE_FMUS_CHECKOUT [OUTPUT_BINARY]
#
#   REFERENCE_FMUS_CHECKOUT  a Reference-FMUs tree containing at least fmusim/,
#                            include/ and src/ (tested with tag v0.0.39,
#                            commit c8d4e6d90fa14be49d7622badf30e38eebea5e0a)
#   OUTPUT_BINARY            where to write the executable (default: ./fmusim)
#
# Environment:
#   FMUSIM_VERSION  version string printed by `fmusim --version`
#                   (default: `git describe --tags` if the checkout is a git
#                   work tree, else "development build", like upstream's
#                   build/build.py)
#   CC              C compiler (default: gcc)
#
# Debian packages needed:
#   apt-get install -y gcc libsundials-dev libminizip-dev libxml2-dev zlib1g-dev
#
# Getting the checkout, e.g.:
#   git clone --depth 1 --branch v0.0.39 https://github.com/modelica/Reference-FMUs
# or, from an existing clone / bare repository, export only what is needed:
#   mkdir -p /tmp/reference-fmus
#   git --git-dir=Reference-FMUs/.git archive v0.0.39 fmusim include src \
#       | tar -x -C /tmp/reference-fmus
#
# Notes:
#   * The checkout is only read, never modified; nothing but OUTPUT_BINARY is
#     written (its parent directory is created if needed).
#   * Defines: fmusim/CMakeLists.txt passes FMUSIM_VERSION=... and
#     LIBXML_STATIC (plus YY_NO_UNISTD_H on Windows only). We pass the same.
#   * The upstream sources trigger -Wincompatible-pointer-types warnings
#     (void** vs T** arguments to FMICalloc/FMIRealloc/FMIFree); GCC >= 14
#     turns these into errors by default, so they are kept as warnings.
#     LIBXML_STATIC only changes symbol import/export decorations on Windows,
#     so it is harmless when linking the shared Debian libxml2.
#   * -DSUN_COMM_NULL=NULL: fmusim (FMICVode.c) uses the SUNDIALS >= 7 call
#     SUNContext_Create(SUN_COMM_NULL, ...). Debian 12 ships SUNDIALS 6.4,
#     whose SUNContext_Create takes a `void*` communicator and has no
#     SUN_COMM_NULL macro, so NULL is the equivalent value.
#   * Upstream compiles zlib's contrib/minizip ioapi.c/unzip.c into fmusim;
#     here the Debian libminizip (headers in /usr/include/minizip) is linked
#     instead. SUNDIALS 6 has no libsundials_core; the CVODE, serial N_Vector,
#     dense matrix and dense linear solver libraries are linked separately.
#   * The bison/flex-generated parser for structured variable names
#     (src/structured_variable_name.tab.c, .yy.c and
#     include/structured_variable_name.tab.h) is committed upstream, so no
#     generator is needed; no configure-time header is needed either.

set -euo pipefail

usage() {
    echo "usage: $0 REFERENCE_FMUS_CHECKOUT [OUTPUT_BINARY]" >&2
    exit 2
}

[[ $# -ge 1 && $# -le 2 ]] || usage
case "$1" in -h|--help) usage ;; esac

if [[ ! -d "$1" ]]; then
    echo "error: $1 is not a directory" >&2
    exit 1
fi
checkout=$(cd "$1" && pwd)
output=${2:-./fmusim}
cc=${CC:-gcc}

for d in fmusim include src; do
    if [[ ! -d "$checkout/$d" ]]; then
        echo "error: $checkout/$d not found (is this a Reference-FMUs checkout?)" >&2
        exit 1
    fi
done

for f in /usr/include/libxml2/libxml/parser.h /usr/include/minizip/unzip.h \
         /usr/include/cvode/cvode.h /usr/include/zlib.h; do
    if [[ ! -f "$f" ]]; then
        echo "error: $f missing; install: apt-get install -y libsundials-dev libminizip-dev libxml2-dev zlib1g-dev" >&2
        exit 1
    fi
done

shopt -s nullglob
fmusim_sources=("$checkout"/fmusim/*.c)
fmi_sources=("$checkout"/src/FMI*.c)
parser_sources=("$checkout"/src/structured_variable_name.*.c)
shopt -u nullglob

if [[ ${#fmusim_sources[@]} -eq 0 || ${#fmi_sources[@]} -eq 0 ]]; then
    echo "error: no fmusim/*.c or src/FMI*.c sources in $checkout" >&2
    exit 1
fi
if [[ ${#parser_sources[@]} -ne 2 || ! -f "$checkout/include/structured_variable_name.tab.h" ]]; then
    echo "warning: generated structured_variable_name parser files not found as expected;" \
         "the build may fail (they are committed upstream in src/ and include/)" >&2
fi

if [[ -z "${FMUSIM_VERSION:-}" ]]; then
    # only if the checkout itself is a git work tree, not a folder inside another repository
    if [[ "$(git -C "$checkout" rev-parse --show-toplevel 2>/dev/null || true)" == "$checkout" ]]; then
        FMUSIM_VERSION=$(git -C "$checkout" describe --tags --always 2>/dev/null || true)
    fi
    FMUSIM_VERSION=${FMUSIM_VERSION:-development build}
fi

mkdir -p "$(dirname "$output")"

set -x
"$cc" -O2 -std=gnu11 -Wno-error=incompatible-pointer-types \
    -DFMUSIM_VERSION="\"$FMUSIM_VERSION\"" \
    -DLIBXML_STATIC \
    -DSUN_COMM_NULL=NULL \
    -I"$checkout/fmusim" \
    -I"$checkout/include" \
    -I"$checkout/src" \
    -I/usr/include/libxml2 \
    -I/usr/include/minizip \
    "${fmusim_sources[@]}" \
    "${fmi_sources[@]}" \
    "${parser_sources[@]}" \
    -o "$output" \
    -lsundials_cvode -lsundials_nvecserial -lsundials_sunmatrixdense \
    -lsundials_sunlinsoldense -lxml2 -lminizip -lz -lm -ldl
