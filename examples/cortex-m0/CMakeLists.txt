# A Cortex-M0 firmware that generates its controller at build time (the CMake package):
#   cmake -S examples/cortex-m0 -B build-m0 -DCMAKE_TOOLCHAIN_FILE=$PWD/examples/cortex-m0/arm-none-eabi.cmake \
#         -DDsmcCodegen_DIR=$(dsmc-codegen --cmake-dir)
#   cmake --build build-m0
#   qemu-system-arm -M microbit -display none -semihosting -kernel build-m0/firmware.elf   (prints 64 outputs)
cmake_minimum_required(VERSION 3.16)
project(dsmc_cortex_m0 C)

find_package(DsmcCodegen CONFIG REQUIRED)
dsmc_codegen_add(piezo CONFIG ../cmake/piezo.toml PREFIX piezo)

add_executable(firmware.elf main.c startup.c)
target_compile_options(firmware.elf PRIVATE -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Werror)
target_link_libraries(firmware.elf PRIVATE piezo gcc)  # libgcc: the compiler's helpers, where the code needs one (no C library)
