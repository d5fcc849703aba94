# Host build of the gaitlab firmware: the portable core, its GoogleTest tests, the ESP32
# entry file against Arduino stand-ins, the pty simulator and (with clang) the parser fuzzer.
cmake_minimum_required(VERSION 3.16)
project(gaitlab_firmware CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
add_compile_options(-Wall -Wextra -Werror)

option(GAITLAB_FUZZ "Build the libFuzzer parser harness (needs clang)" OFF)

set(CORE lib/gaitlab_core/src)
add_library(gaitlab_core STATIC ${CORE}/codec.cpp ${CORE}/firmware.cpp ${CORE}/player.cpp ${CORE}/pairing.cpp)
target_include_directories(gaitlab_core PUBLIC ${CORE})

# The board's compiled limits and rest pose, apart from the core so a build can vary them:
# the narrow one (20-160 deg on every servo) is for the host tests of a config wider than
# the board allows.
add_library(gaitlab_board STATIC ${CORE}/board_config.cpp)
target_link_libraries(gaitlab_board PUBLIC gaitlab_core)
add_library(gaitlab_board_narrow STATIC ${CORE}/board_config.cpp)
target_link_libraries(gaitlab_board_narrow PUBLIC gaitlab_core)
target_compile_definitions(gaitlab_board_narrow PRIVATE GAITLAB_SERVO_MIN_DEG=20 GAITLAB_SERVO_MAX_DEG=160)

add_library(gaitlab_sim_hw STATIC host/sim/sim_hardware.cpp)
target_include_directories(gaitlab_sim_hw PUBLIC host/sim)
target_link_libraries(gaitlab_sim_hw PUBLIC gaitlab_core)

# The simulator the Python tests talk to through a pseudo-terminal.
add_executable(gaitlab-sim host/sim/sim_main.cpp)
target_link_libraries(gaitlab-sim PRIVATE gaitlab_sim_hw gaitlab_board)
add_executable(gaitlab-sim-narrow host/sim/sim_main.cpp)
target_link_libraries(gaitlab-sim-narrow PRIVATE gaitlab_sim_hw gaitlab_board_narrow)

# The ESP32 entry file, compiled and linked against host stand-ins for the Arduino calls.
add_library(esp32_entry STATIC src/main.cpp host/arduino/arduino_host.cpp)
target_include_directories(esp32_entry PUBLIC host/arduino)
target_link_libraries(esp32_entry PUBLIC gaitlab_core gaitlab_board)

enable_testing()
find_package(GTest REQUIRED)
add_executable(firmware_tests
  test/test_codec.cpp test/test_firmware.cpp test/test_vectors.cpp test/test_esp32_entry.cpp test/test_safety.cpp)
target_link_libraries(firmware_tests PRIVATE gaitlab_sim_hw gaitlab_board esp32_entry GTest::gtest GTest::gtest_main)
target_compile_definitions(firmware_tests PRIVATE
  GAITLAB_VECTORS="${CMAKE_CURRENT_SOURCE_DIR}/test/vectors.txt")
include(GoogleTest)
gtest_discover_tests(firmware_tests DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 30)

if(GAITLAB_FUZZ)
  add_executable(fuzz_parser fuzz/fuzz_parser.cpp
    ${CORE}/codec.cpp ${CORE}/firmware.cpp ${CORE}/player.cpp ${CORE}/pairing.cpp ${CORE}/board_config.cpp
    host/sim/sim_hardware.cpp)
  target_include_directories(fuzz_parser PRIVATE ${CORE} host/sim)
  target_compile_options(fuzz_parser PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
  target_link_options(fuzz_parser PRIVATE -fsanitize=fuzzer,address,undefined)
endif()
