# Cross-compiling for arm64 with Debian's g++-aarch64-linux-gnu against the
# arm64 -dev packages installed through multiarch (dpkg --add-architecture
# arm64; libopenblas-dev:arm64 ...). Tests run under qemu-aarch64.
# See scripts/test-arm64.sh.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
# Multiarch: libraries in /usr/lib/aarch64-linux-gnu, headers in /usr/include
# (and /usr/include/aarch64-linux-gnu); the header-only packages (Eigen,
# nlohmann-json, CLI11) come from the host's /usr/share.
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/aarch64-linux-gnu/pkgconfig:/usr/share/pkgconfig")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
# qemu-aarch64 runs them with the arm64 loader and libraries of multiarch
# (libc6:arm64, libstdc++6:arm64, libgomp1:arm64), not with -L
# /usr/aarch64-linux-gnu: that is the cross toolchain's libc, of another
# version than the libc6:arm64 the -dev packages bring, and a program mixing
# the two loops forever in its first pthread_create.
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64)
