# An ATmega328P firmware that generates its controller at build time (the CMake package):
#   cmake -S examples/avr-atmega328p -B build-avr -DCMAKE_TOOLCHAIN_FILE=$PWD/examples/avr-atmega328p/avr-gcc.cmake \
#         -DDsmcCodegen_DIR=$(dsmc-codegen --cmake-dir)
#   cmake --build build-avr && avr-size build-avr/firmware.elf
cmake_minimum_required(VERSION 3.16)
project(dsmc_avr C)

find_package(DsmcCodegen CONFIG REQUIRED)
dsmc_codegen_add(controller CONFIG controller.toml)

add_executable(firmware.elf main.c)
target_compile_options(firmware.elf PRIVATE -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Werror)
target_link_libraries(firmware.elf PRIVATE controller)
