# A firmware build that generates its controller: the paper's actuator at 10 kHz with the ZOH
# law in q15, built into a static library and linked into a (host) program; `ctest` proves the
# generated files. Configure with the tool's package:
#   cmake -S examples/cmake -B build -DDsmcCodegen_DIR=$(dsmc-codegen --cmake-dir)
#   cmake --build build && ctest --test-dir build
cmake_minimum_required(VERSION 3.16)
project(dsmc_example C)
enable_testing()

find_package(DsmcCodegen CONFIG REQUIRED)

dsmc_codegen_add(piezo CONFIG piezo.toml PREFIX piezo)
dsmc_codegen_add_test(piezo VECTORS 20000)

add_executable(step_response main.c)
target_link_libraries(step_response PRIVATE piezo)
