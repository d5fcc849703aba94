#!/usr/bin/env bash
# Build and test the gaitlab firmware on the host: cmake + ninja into firmware/build, the
# GoogleTest suite under ctest, the portable core cross-compiled for a 32-bit Xtensa target
# (Debian's gcc-xtensa-lx106: the ESP8266's core, of the ESP32's processor family) with
# warnings as errors and its size, then a bounded libFuzzer run of the parser.
#   firmware/ci.sh                  # FUZZ_SECONDS=30 by default
set -euo pipefail
cd "$(dirname "$0")"
FUZZ_SECONDS="${FUZZ_SECONDS:-30}"
export DEBIAN_FRONTEND=noninteractive

need_packages=()
command -v cmake >/dev/null || need_packages+=(cmake)
command -v ninja >/dev/null || need_packages+=(ninja-build)
command -v g++ >/dev/null || need_packages+=(g++)
[ -e /usr/include/gtest/gtest.h ] || need_packages+=(libgtest-dev)
command -v clang++ >/dev/null || need_packages+=(clang)
command -v xtensa-lx106-elf-g++ >/dev/null || need_packages+=(gcc-xtensa-lx106)
[ -e /usr/lib/xtensa-lx106-elf/picolibc.specs ] || need_packages+=(picolibc-xtensa-lx106-elf)
if [ ${#need_packages[@]} -gt 0 ]; then
  echo "ci.sh: installing ${need_packages[*]}"
  apt-get update -qq && apt-get install -y -qq "${need_packages[@]}" >/dev/null
fi

echo "== build (firmware/build)"
cmake -G Ninja -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
timeout 600 ninja -C build

echo "== ctest"
timeout 300 ctest --test-dir build --output-on-failure -j2 | tee build/ctest.log
tests_line="$(grep -E 'tests passed' build/ctest.log || true)"

echo "== cross-compile (xtensa-lx106-elf-g++, -Werror, firmware/build/cross)"
cross=build/cross
mkdir -p "$cross"
objects=()
for source in lib/gaitlab_core/src/*.cpp cross/size_probe.cpp; do
  object="$cross/$(basename "${source%.cpp}").o"
  xtensa-lx106-elf-g++ --specs=/usr/lib/xtensa-lx106-elf/picolibc.specs -std=gnu++17 -Os -mlongcalls \
    -fno-exceptions -fno-rtti -ffunction-sections -fdata-sections -Wall -Wextra -Werror \
    -Ilib/gaitlab_core/src -c "$source" -o "$object"
  objects+=("$object")
done
xtensa-lx106-elf-size -t "${objects[@]}" | tee "$cross/size.txt"
read -r code data bss _ < <(tail -1 "$cross/size.txt")
cross_line="code ${code} bytes, static RAM $((data + bss)) bytes (data ${data} + bss ${bss})"

echo "== fuzz (${FUZZ_SECONDS}s, firmware/build/fuzz)"
cmake -G Ninja -S . -B build/fuzz -DCMAKE_CXX_COMPILER=clang++ -DGAITLAB_FUZZ=ON >/dev/null
timeout 600 ninja -C build/fuzz fuzz_parser
corpus=build/fuzz/corpus
mkdir -p "$corpus"
cp -n fuzz/corpus/* "$corpus"/
timeout $((FUZZ_SECONDS + 60)) build/fuzz/fuzz_parser -max_total_time="$FUZZ_SECONDS" -max_len=600 \
  -print_final_stats=1 "$corpus" >build/fuzz/fuzz.log 2>&1 || { tail -40 build/fuzz/fuzz.log; exit 1; }
runs="$(grep -E '^stat::number_of_executed_units' build/fuzz/fuzz.log | awk '{print $2}')"
cov="$(grep -oE 'cov: [0-9]+' build/fuzz/fuzz.log | tail -1)"

echo "== summary"
echo "ctest: ${tests_line}"
echo "cross: ${cross_line} (portable core + one Firmware, 32-bit Xtensa, -Os)"
echo "fuzz:  ${runs} inputs in ${FUZZ_SECONDS}s, ${cov}, no crash"
echo "simulator: $(pwd)/build/gaitlab-sim"
