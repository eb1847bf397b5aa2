#!/usr/bin/env bash
# Installs the C library of nmpc-decomp to a prefix:
#   PREFIX/lib/libnmpc_decomp.so.MAJOR.MINOR.PATCH (+ .so.MAJOR soname link, + .so dev link)
#   PREFIX/lib/libnmpc_decomp.a
#   PREFIX/include/nmpc_decomp.h, nmpc_decomp.hpp
#   PREFIX/lib/pkgconfig/nmpc_decomp.pc
# Usage: bash ci/install.sh PREFIX      (e.g. /usr/local; builds the release profile first)
set -euo pipefail
cd "$(dirname "$0")/.."

PREFIX=${1:?usage: ci/install.sh PREFIX}
mkdir -p "$PREFIX"
PREFIX=$(cd "$PREFIX" && pwd)

cargo build --release --locked -p nmpc-ffi
TARGET=${CARGO_TARGET_DIR:-target}/release

VERSION=$(cargo pkgid -p nmpc-ffi | sed 's/.*[#@]//')
MAJOR=${VERSION%%.*}

install -d "$PREFIX/lib/pkgconfig" "$PREFIX/include"
install -m 0755 "$TARGET/libnmpc_decomp.so" "$PREFIX/lib/libnmpc_decomp.so.$VERSION"
ln -sf "libnmpc_decomp.so.$VERSION" "$PREFIX/lib/libnmpc_decomp.so.$MAJOR"
ln -sf "libnmpc_decomp.so.$MAJOR" "$PREFIX/lib/libnmpc_decomp.so"
install -m 0644 "$TARGET/libnmpc_decomp.a" "$PREFIX/lib/libnmpc_decomp.a"
install -m 0644 include/nmpc_decomp.h include/nmpc_decomp.hpp "$PREFIX/include/"

# Libs.private: what a static link of libnmpc_decomp.a needs: IPOPT (Debian's shared libipopt, which
# brings MUMPS and BLAS itself), the C++ runtime of ipopt-sys's shim, and Rust's std. Not
# `Requires.private: ipopt`: Debian's ipopt.pc lists -lblas -llapack for static links, which have
# no development links on a machine with only coinor-libipopt-dev.
cat > "$PREFIX/lib/pkgconfig/nmpc_decomp.pc" <<PC
prefix=$PREFIX
libdir=\${prefix}/lib
includedir=\${prefix}/include

Name: nmpc_decomp
Description: Decomposed NMPC for 6-axis robot arms (C API of nmpc-decomp)
Version: $VERSION
Libs: -L\${libdir} -lnmpc_decomp
Libs.private: -lipopt -lstdc++ -lgcc_s -lpthread -ldl -lm -lc
Cflags: -I\${includedir}
PC

echo "installed libnmpc_decomp $VERSION to $PREFIX"
