# Sourced by tests/cross/build and tests/dist: where the cross builds go, and what the
# runner's cross builds need beyond fmu-build's route (fmu-build/src/toolchain.rs).
# Needs $ROOT (the workspace).
#
# - cargo's own target dir ($TARGET): each cross target builds under $TARGET/<triple>,
#   its std built once there (-Zbuild-std) and shared with fmu-build's build of the
#   FMUs for that target (the same flags), so std is built once per target.
# - bindgen (fmi-sys, which flexjoint-run needs and the FMUs do not) for a cross target:
#   libclang does not find its own headers (stddef.h; mingw's malloc.h includes
#   mm_malloc.h): clang's include folder is added, and for aarch64 the C headers of
#   libc6-dev-arm64-cross; cargo-zigbuild sets BINDGEN_EXTRA_CLANG_ARGS_<target with
#   dashes> itself (read first by bindgen) without them, so they go under that name.
# Running the binaries: tests/cross/wine-run (wine64, private prefix, the test-only
# ProcessPrng stand-in) and qemu-aarch64 with the sysroot of libc6-dev-arm64-cross, as
# for tests/cross/abi-tests.

TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
case $TARGET in /*) ;; *) TARGET=$ROOT/$TARGET ;; esac
CROSS=${CROSS:-$TARGET/cross}
clang_include=$(ls -d /usr/lib/llvm-*/lib/clang/*/include 2>/dev/null | sort -V | tail -1)

# cargo-zigbuild and zig: fmu-build's pinned tools env (installed by fmu-build on first
# use; tests/cross/build runs fmu-build first when the FMU is missing).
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
