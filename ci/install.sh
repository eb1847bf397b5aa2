#!/usr/bin/env bash
# Installs the C library of nmpc-decomp to a prefix:
#   PREFIX/lib/libnmpc_decomp.so.MAJOR.MINOR.PATCH (+ .so.MAJOR soname link, + .so dev link)
#   PREFIX/lib/libnmpc_decomp.a
#   PREFIX/include/nmpc_decomp.h, nmpc_decomp.hpp
#   PREFIX/lib/pkgconfig/nmpc_decomp.pc
#   PREFIX/lib/cmake/nmpc_decomp/nmpc_decompConfig.cmake, nmpc_decompConfigVersion.cmake
#     (find_package(nmpc_decomp 0.1 CONFIG): nmpc_decomp::nmpc_decomp, nmpc_decomp::nmpc_decomp_static)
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

install -d "$PREFIX/lib/pkgconfig" "$PREFIX/include" "$PREFIX/lib/cmake/nmpc_decomp"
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

# The CMake package. Relocatable: the prefix is found from the config file's own folder. The
# static target carries what a static link needs as interface libraries, as Libs.private does:
# IPOPT (Debian's shared libipopt brings MUMPS, BLAS and gfortran itself; MUMPS and gfortran are
# named too where their development links exist), the C++ runtime of ipopt-sys's shim, and Rust
# std's pthread, dl and m.
cat > "$PREFIX/lib/cmake/nmpc_decomp/nmpc_decompConfig.cmake" <<CMAKE
# nmpc_decomp $VERSION: find_package(nmpc_decomp $VERSION CONFIG REQUIRED) gives
#   nmpc_decomp::nmpc_decomp         the shared library libnmpc_decomp.so, with the include folder
#   nmpc_decomp::nmpc_decomp_static  the static library libnmpc_decomp.a, with its system libraries
# (installed by ci/install.sh; docs/c-api.md, "CMake").
get_filename_component(_nmpc_decomp_prefix "\${CMAKE_CURRENT_LIST_DIR}/../../.." ABSOLUTE)
include(CMakeFindDependencyMacro)
set(THREADS_PREFER_PTHREAD_FLAG ON)
find_dependency(Threads)

if(NOT TARGET nmpc_decomp::nmpc_decomp)
  add_library(nmpc_decomp::nmpc_decomp SHARED IMPORTED)
  set_target_properties(nmpc_decomp::nmpc_decomp PROPERTIES
    IMPORTED_LOCATION "\${_nmpc_decomp_prefix}/lib/libnmpc_decomp.so.$VERSION"
    IMPORTED_SONAME "libnmpc_decomp.so.$MAJOR"
    INTERFACE_INCLUDE_DIRECTORIES "\${_nmpc_decomp_prefix}/include")
endif()

if(NOT TARGET nmpc_decomp::nmpc_decomp_static)
  find_library(NMPC_DECOMP_IPOPT_LIBRARY NAMES ipopt)
  find_library(NMPC_DECOMP_MUMPS_LIBRARY NAMES dmumps_seq dmumps)
  find_library(NMPC_DECOMP_GFORTRAN_LIBRARY NAMES gfortran libgfortran.so.5)
  mark_as_advanced(NMPC_DECOMP_IPOPT_LIBRARY NMPC_DECOMP_MUMPS_LIBRARY NMPC_DECOMP_GFORTRAN_LIBRARY)
  if(NMPC_DECOMP_IPOPT_LIBRARY)
    set(_nmpc_decomp_system "\${NMPC_DECOMP_IPOPT_LIBRARY}")
    foreach(_lib IN ITEMS "\${NMPC_DECOMP_MUMPS_LIBRARY}" "\${NMPC_DECOMP_GFORTRAN_LIBRARY}")
      if(_lib)
        list(APPEND _nmpc_decomp_system "\${_lib}")
      endif()
    endforeach()
    list(APPEND _nmpc_decomp_system stdc++ gcc_s Threads::Threads \${CMAKE_DL_LIBS} m)
    add_library(nmpc_decomp::nmpc_decomp_static STATIC IMPORTED)
    set_target_properties(nmpc_decomp::nmpc_decomp_static PROPERTIES
      IMPORTED_LOCATION "\${_nmpc_decomp_prefix}/lib/libnmpc_decomp.a"
      IMPORTED_LINK_INTERFACE_LANGUAGES "C;CXX"
      INTERFACE_INCLUDE_DIRECTORIES "\${_nmpc_decomp_prefix}/include"
      INTERFACE_LINK_LIBRARIES "\${_nmpc_decomp_system}")
    unset(_nmpc_decomp_system)
  elseif(NOT nmpc_decomp_FIND_QUIETLY)
    message(WARNING "nmpc_decomp: libipopt not found, so nmpc_decomp::nmpc_decomp_static is not defined "
                    "(install coinor-libipopt-dev)")
  endif()
endif()
unset(_nmpc_decomp_prefix)
set(nmpc_decomp_VERSION $VERSION)
CMAKE

# Compatible with any requested version of the same major version that is not newer.
cat > "$PREFIX/lib/cmake/nmpc_decomp/nmpc_decompConfigVersion.cmake" <<CMAKE
set(PACKAGE_VERSION "$VERSION")
if(PACKAGE_FIND_VERSION VERSION_GREATER PACKAGE_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
elseif(NOT PACKAGE_FIND_VERSION_MAJOR STREQUAL "$MAJOR")
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
else()
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
  if(PACKAGE_FIND_VERSION STREQUAL PACKAGE_VERSION)
    set(PACKAGE_VERSION_EXACT TRUE)
  endif()
endif()
# A 64-bit library: unsuitable for a 32-bit project (a project without languages is not checked).
if(CMAKE_SIZEOF_VOID_P AND NOT CMAKE_SIZEOF_VOID_P STREQUAL "8")
  set(PACKAGE_VERSION "\${PACKAGE_VERSION} (64-bit)")
  set(PACKAGE_VERSION_UNSUITABLE TRUE)
endif()
CMAKE

echo "installed libnmpc_decomp $VERSION to $PREFIX"
