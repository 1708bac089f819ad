#!/usr/bin/env bash
# Builds pinocchio_rise (pinocchio_rise.cpp) against the headers of the PyPI wheel
# libpinocchio 4.1 (a dependency of pin 4.1), from scratch, into OUT_DIR (default
# /tmp/peers-chain-build).
#
#   bash benches/peers/chain/build.sh [OUT_DIR]
#
# Needs: a venv with pin==4.1.0 (PINVENV, default /tmp/pinvenv; made here if missing), and
# Debian's libeigen3-dev and liburdfdom-headers-dev (installed here with apt-get if missing):
# the wheel ships Boost 1.90, urdfdom's parser and Pinocchio's headers and libraries, but
# neither Eigen nor urdfdom_headers (urdf_model/*.h, which pinocchio/parsers/urdf.hpp includes).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
OUT_DIR="${1:-/tmp/peers-chain-build}"
PINVENV="${PINVENV:-/tmp/pinvenv}"
CXX="${CXX:-g++}"

if [ ! -x "$PINVENV/bin/python" ]; then
  python3 -m venv "$PINVENV"
  "$PINVENV/bin/pip" install -q pin==4.1.0 example-robot-data numpy scipy
fi
PREFIX="$("$PINVENV/bin/python" -c 'import cmeel, pathlib, sys; print(pathlib.Path(sys.prefix, "lib", "python%d.%d" % sys.version_info[:2], "site-packages", "cmeel.prefix"))')"
[ -d "$PREFIX/include/pinocchio" ] || { echo "build.sh: no Pinocchio headers under $PREFIX" >&2; exit 1; }

if [ ! -f /usr/include/eigen3/Eigen/Core ] || [ ! -f /usr/include/urdf_model/model.h ]; then
  apt-get install -y --no-install-recommends libeigen3-dev liburdfdom-headers-dev >/dev/null ||
    { apt-get update >/dev/null && apt-get install -y --no-install-recommends libeigen3-dev liburdfdom-headers-dev >/dev/null; }
fi
# urdfdom_headers' version, for Pinocchio's PINOCCHIO_URDFDOM_HEADERS_*_VERSION (only defined,
# not tested, by the 4.1 headers).
UH_VERSION="$(dpkg-query -W -f '${Version}' liburdfdom-headers-dev 2>/dev/null | sed 's/-.*//')"
IFS=. read -r UH_MAJOR UH_MINOR UH_PATCH <<<"${UH_VERSION:-1.0.5}"

mkdir -p "$OUT_DIR"

FLAGS=(
  # Optimisation, as asked for the benchmark: this machine's ISA (AVX2 on the EPYC), no asserts.
  -O3 -march=native -DNDEBUG -std=c++17 -pthread
  # From cmeel.prefix/lib/cmake/pinocchio/pinocchioTargets.cmake, target pinocchio_headers,
  # INTERFACE_COMPILE_DEFINITIONS: Pinocchio's joint variants need longer Boost MPL lists than
  # Boost's preprocessed headers give.
  -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30
  -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12
  # Same file, target pinocchio_parsers: the URDF parser is built in.
  -DPINOCCHIO_WITH_URDFDOM
  -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION="$UH_MAJOR"
  -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION="$UH_MINOR"
  -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION="$UH_PATCH"
  # Not PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION (pinocchio_default's definition): without it
  # the algorithms (aba, crba, buildReducedModel) are instantiated from the headers in this
  # translation unit, with -O3 -march=native, instead of being taken from the prebuilt
  # libpinocchio_default.so (generic x86-64).
  #
  # Eigen's alignment and allocator: the wheel's libraries are built for baseline x86-64
  # (SSE2: no ymm instruction in libpinocchio_parsers.so), where Eigen aligns to 16 bytes and
  # takes heap blocks straight from malloc. The Model that the wheel's URDF parser fills is
  # destroyed (and its vectors freed) here, and with -march=native (AVX2) Eigen would align to
  # 32 bytes and use its own over-allocating aligned malloc/free: freeing a block of the
  # wheel's then crashes (free() of a bad pointer in ~ModelTpl, seen). Pinned to 16 bytes and
  # plain malloc, as the wheel was built; the arithmetic still uses AVX2 (unaligned loads).
  -DEIGEN_MAX_ALIGN_BYTES=16 -DEIGEN_MAX_STATIC_ALIGN_BYTES=16 -DEIGEN_MALLOC_ALREADY_ALIGNED=1
  # (The CMake config also puts include/pinocchio/deprecated on the path, for the pre-4.1
  # header names; not needed: every header included here is at its 4.1 place.)
  # Headers: the wheel's (Pinocchio, Boost 1.90, urdfdom's parser) before Debian's Eigen 3.4
  # and urdf_model (in /usr/include).
  -I"$PREFIX/include" -isystem /usr/include/eigen3
  # Quiet the deprecation warnings of Pinocchio's own headers.
  -Wno-deprecated-declarations
)
LIBS=(
  # urdf::buildModel's parsing (details::parseRootTree) lives in libpinocchio_parsers.so, which
  # pulls in libpinocchio_default, coal, urdfdom and Boost 1.90 from the same folder.
  -L"$PREFIX/lib" -lpinocchio_parsers -Wl,-rpath,"$PREFIX/lib"
)

echo "build.sh: $CXX ${FLAGS[*]} $HERE/pinocchio_rise.cpp -o $OUT_DIR/pinocchio_rise ${LIBS[*]}" >&2
"$CXX" "${FLAGS[@]}" "$HERE/pinocchio_rise.cpp" -o "$OUT_DIR/pinocchio_rise" "${LIBS[@]}"
echo "$OUT_DIR/pinocchio_rise"
