# dsmc-codegen's CMake package: generate a controller's C at build time and build it as a library.
#
#   cmake -DDsmcCodegen_DIR=$(dsmc-codegen --cmake-dir) ...
#   find_package(DsmcCodegen CONFIG REQUIRED)
#   dsmc_codegen_add(piezo CONFIG plant.toml)      # a static library target "piezo"
#   target_link_libraries(firmware PRIVATE piezo)
#   dsmc_codegen_add_test(piezo)                   # `dsmc-codegen verify` on its files, with CTest
#
# dsmc_codegen_add(<name> CONFIG <file.toml> [PREFIX <p>] [ARGS <flags>...])
#   Generates the files of <file.toml> (and the extra generate flags ARGS, e.g. --fixed q31 or
#   --law zoh) into <build dir>/<name>/ at build time, and makes <name> a static library of
#   the generated .c with that folder as a PUBLIC include directory. The list of files comes
#   from the tool itself (generate --list-outputs, at configure time): nothing is listed by
#   hand. The files are generated again when the TOML or the tool changes (an upgrade of
#   dsmc-codegen); a generation that leaves a file's text as it was keeps its mtime, so
#   nothing rebuilds after it. The build step writes the files without their proof (it runs
#   under a cross toolchain too, where the host's C compiler is not CMAKE_C_COMPILER): the
#   proof is dsmc_codegen_add_test's.
#
# dsmc_codegen_add_test(<name> [TARGET <avr|cortex-m0|cortex-m4|rv32|stm8>] [VECTORS <n>])
#   Registers `dsmc-codegen verify` of <name>'s files with CTest (bit for bit against the
#   Python reference, through cffi with the host's C compiler), and with TARGET the same proof
#   on that simulated processor too (its toolchain and simulator must be installed).
#
# The tool is found as DSMC_CODEGEN_EXECUTABLE: set it, or it is looked up beside this
# package's Python environment and on PATH.

cmake_minimum_required(VERSION 3.16)
include_guard(GLOBAL)

get_filename_component(_dsmc_codegen_pkg "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)
# <prefix>/lib/pythonX.Y/site-packages/dsmc_codegen/cmake -> <prefix>/bin (a venv or an install)
get_filename_component(_dsmc_codegen_bin "${_dsmc_codegen_pkg}/../../../../bin" ABSOLUTE)
find_program(DSMC_CODEGEN_EXECUTABLE dsmc-codegen HINTS "${_dsmc_codegen_bin}" DOC "the dsmc-codegen command")
if(NOT DSMC_CODEGEN_EXECUTABLE)
  set(DsmcCodegen_FOUND FALSE)
  set(DsmcCodegen_NOT_FOUND_MESSAGE "dsmc-codegen not found beside ${_dsmc_codegen_pkg} nor on PATH; put its \
environment's bin on PATH or set DSMC_CODEGEN_EXECUTABLE to the dsmc-codegen command (pip install dsmc-codegen)")
  return()
endif()
execute_process(COMMAND "${DSMC_CODEGEN_EXECUTABLE}" --version OUTPUT_VARIABLE _dsmc_codegen_version
                OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _dsmc_codegen_rc)
if(NOT _dsmc_codegen_rc EQUAL 0)
  set(DsmcCodegen_FOUND FALSE)
  set(DsmcCodegen_NOT_FOUND_MESSAGE "${DSMC_CODEGEN_EXECUTABLE} --version failed (exit ${_dsmc_codegen_rc})")
  return()
endif()
string(REGEX REPLACE "^dsmc-codegen " "" DsmcCodegen_VERSION "${_dsmc_codegen_version}")
# what the generated files depend on besides the TOML: the tool's own files (an upgrade rewrites them)
set(_dsmc_codegen_depends "${DSMC_CODEGEN_EXECUTABLE}" "${_dsmc_codegen_pkg}/version.py")

function(dsmc_codegen_add name)
  cmake_parse_arguments(PARSE_ARGV 1 ARG "" "CONFIG;PREFIX" "ARGS")
  if(ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "dsmc_codegen_add(${name}): unknown arguments ${ARG_UNPARSED_ARGUMENTS}; expected "
            "CONFIG <file.toml> [PREFIX <p>] [ARGS <flags>...]")
  endif()
  if(NOT ARG_CONFIG)
    message(FATAL_ERROR "dsmc_codegen_add(${name}): CONFIG <file.toml> is required")
  endif()
  get_filename_component(config "${ARG_CONFIG}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")
  if(NOT EXISTS "${config}")
    message(FATAL_ERROR "dsmc_codegen_add(${name}): CONFIG ${config} does not exist")
  endif()
  set(out "${CMAKE_CURRENT_BINARY_DIR}/${name}")
  set(args generate --config "${config}" --out "${out}" ${ARG_ARGS})
  if(ARG_PREFIX)
    list(APPEND args --prefix "${ARG_PREFIX}")
  endif()
  execute_process(COMMAND "${DSMC_CODEGEN_EXECUTABLE}" ${args} --list-outputs
                  OUTPUT_VARIABLE listed ERROR_VARIABLE err RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    string(STRIP "${err}" err)
    message(FATAL_ERROR "dsmc_codegen_add(${name}): ${err}")
  endif()
  # which files a generation writes depends on the TOML: configure again when it changes
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${config}")
  string(REGEX REPLACE "\n$" "" listed "${listed}")
  string(REPLACE "\n" ";" outputs "${listed}")
  set(sources "")
  foreach(f IN LISTS outputs)
    if(f MATCHES "\\.c$")
      list(APPEND sources "${f}")
    endif()
  endforeach()
  if(NOT sources)
    message(FATAL_ERROR "dsmc_codegen_add(${name}): the generation writes no .c (got ${outputs}); expected "
            "the C backend (not --backend verilog)")
  endif()
  add_custom_command(OUTPUT ${outputs}
                     COMMAND "${DSMC_CODEGEN_EXECUTABLE}" ${args} --no-verify -q
                     DEPENDS "${config}" ${_dsmc_codegen_depends}
                     COMMENT "dsmc-codegen: generating ${name} from ${ARG_CONFIG}"
                     VERBATIM)
  add_library(${name} STATIC ${outputs})
  target_include_directories(${name} PUBLIC "${out}")
  set_target_properties(${name} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                        DSMC_CODEGEN_DIR "${out}")
endfunction()

function(dsmc_codegen_add_test name)
  cmake_parse_arguments(PARSE_ARGV 1 ARG "" "TARGET;VECTORS" "")
  if(ARG_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "dsmc_codegen_add_test(${name}): unknown arguments ${ARG_UNPARSED_ARGUMENTS}; expected "
            "[TARGET <processor>] [VECTORS <n>]")
  endif()
  if(NOT TARGET ${name})
    message(FATAL_ERROR "dsmc_codegen_add_test(${name}): no target ${name}; expected dsmc_codegen_add(${name} ...) "
            "first")
  endif()
  get_target_property(dir ${name} DSMC_CODEGEN_DIR)
  if(NOT dir)
    message(FATAL_ERROR "dsmc_codegen_add_test(${name}): ${name} was not made by dsmc_codegen_add")
  endif()
  set(vectors "")
  if(ARG_VECTORS)
    set(vectors --vectors "${ARG_VECTORS}")
  endif()
  # the files exist once the library is built; the test builds it first if it is not
  add_test(NAME ${name}_build COMMAND "${CMAKE_COMMAND}" --build "${CMAKE_BINARY_DIR}" --target ${name})
  add_test(NAME ${name}_verify COMMAND "${DSMC_CODEGEN_EXECUTABLE}" verify "${dir}" ${vectors} -q)
  set_tests_properties(${name}_verify PROPERTIES DEPENDS ${name}_build)
  if(ARG_TARGET)
    add_test(NAME ${name}_verify_${ARG_TARGET}
             COMMAND "${DSMC_CODEGEN_EXECUTABLE}" verify "${dir}" --target "${ARG_TARGET}" ${vectors} -q)
    set_tests_properties(${name}_verify_${ARG_TARGET} PROPERTIES DEPENDS ${name}_build)
  endif()
endfunction()
