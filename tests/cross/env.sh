# Sourced by tests/cross/build and tests/cross/test: the cross toolchain route
# (nightly + -Zbuild-std, mingw-w64, cargo-zigbuild, wine64, qemu-aarch64) as
# environment variables. Needs $ROOT (the workspace).
#
# - cargo's own target dir ($TARGET): each cross target builds under $TARGET/<triple>,
#   its std built once there (-Zbuild-std) and shared by every crate of that target.
# - bindgen (fmi-sys) for a cross target: libclang does not find its own headers
#   (stddef.h; mingw's malloc.h includes mm_malloc.h): clang's include folder is added,
#   and for aarch64 the C headers of libc6-dev-arm64-cross.
# - wine: a private prefix under $CROSS, no debug output; cargo's target runner.
# - qemu-aarch64 with the aarch64 sysroot of libc6-dev-arm64-cross.

TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
case $TARGET in /*) ;; *) TARGET=$ROOT/$TARGET ;; esac
CROSS=${CROSS:-$TARGET/cross}

export CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=x86_64-w64-mingw32-gcc
# Debian's wine64 package puts wine64 under /usr/lib/wine, off PATH
WINE=${WINE:-$(command -v wine64 || echo /usr/lib/wine/wine64)}
export WINE
export CARGO_TARGET_X86_64_PC_WINDOWS_GNU_RUNNER=$WINE
clang_include=$(ls -d /usr/lib/llvm-*/lib/clang/*/include 2>/dev/null | sort -V | tail -1)
export BINDGEN_EXTRA_CLANG_ARGS_x86_64_pc_windows_gnu="-isystem $clang_include"
export BINDGEN_EXTRA_CLANG_ARGS_aarch64_unknown_linux_gnu="-isystem $clang_include -isystem /usr/aarch64-linux-gnu/include"
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu"
export WINEPREFIX=${WINEPREFIX:-$CROSS/wineprefix}
export WINEDEBUG=-all
export WINEDLLOVERRIDES="mscoree,mshtml="

# cargo-zigbuild and zig: fmu-build's pinned tools env (installed by fmu-build on first
# use, which tests/cross/build runs first).
zigbuild_tools() {
    local d
    d=$(ls -d "$TARGET"/fmu-build-tools/cargo-zigbuild-* 2>/dev/null | sort -V | tail -1)
    if [[ -z $d || ! -x $d/bin/cargo-zigbuild ]]; then
        echo "cargo-zigbuild not found under $TARGET/fmu-build-tools (run cargo run --release -p fmu-build once)" >&2
        return 1
    fi
    export PATH=$d/bin:$PATH
    export CARGO_ZIGBUILD_PYTHON_PATH=$d/bin/python
}
