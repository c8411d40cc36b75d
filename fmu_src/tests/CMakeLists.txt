# C++ unit tests, run by ctest (driven from `make test`). Each test is one executable that
# uses check.hpp and exits non-zero on failure.

add_executable(test_fmi2_wrapper test_fmi2_wrapper.cpp $<TARGET_OBJECTS:fmubif_fmi2>)
target_link_libraries(test_fmi2_wrapper PRIVATE fmubif_fmi2 model_trailing_wheel)
add_test(NAME fmi2_wrapper COMMAND test_fmi2_wrapper)
add_executable(test_fmi2_cosimulation test_fmi2_cosimulation.cpp $<TARGET_OBJECTS:fmubif_fmi2>)
target_link_libraries(test_fmi2_cosimulation PRIVATE fmubif_fmi2 model_trailing_wheel)
add_test(NAME fmi2_cosimulation COMMAND test_fmi2_cosimulation)
add_executable(test_fmi2_modes test_fmi2_modes.cpp $<TARGET_OBJECTS:fmubif_fmi2>)
target_link_libraries(test_fmi2_modes PRIVATE fmubif_fmi2 model_trailing_wheel)
add_test(NAME fmi2_modes COMMAND test_fmi2_modes)

# The multibody core (fmu_src/mbs).
foreach(t mbs_joints mbs_pendulum mbs_slider_crank mbs_forces mbs_solver mbs_derivatives)
  add_executable(test_${t} test_${t}.cpp)
  target_link_libraries(test_${t} PRIVATE fmubif_mbs)
  add_test(NAME ${t} COMMAND test_${t})
endforeach()
add_executable(test_mbs_nose_gear test_mbs_nose_gear.cpp)
target_link_libraries(test_mbs_nose_gear PRIVATE model_nose_gear_mechanism)
add_test(NAME mbs_nose_gear COMMAND test_mbs_nose_gear)

# Flexible bodies in the multibody core (fmu_src/mbs/flexible).
foreach(t mbs_flexible_beam mbs_flexible_craig_bampton mbs_flexible_body)
  add_executable(test_${t} test_${t}.cpp)
  target_link_libraries(test_${t} PRIVATE fmubif_mbs)
  add_test(NAME ${t} COMMAND test_${t})
endforeach()

# Formatting: every C and C++ source of fmu_src and every fixture model (tests/fixtures/*/*.cpp)
# as the repository's .clang-format has it; `clang-format -i FILE` fixes a failure.
# Without clang-format the package still builds (pip install on any machine); the test is
# then a failure that says what is missing, so ctest in CI cannot pass without the check.
find_program(CLANG_FORMAT clang-format)
get_filename_component(repository "${PROJECT_SOURCE_DIR}/.." ABSOLUTE)
if(CLANG_FORMAT)
  file(GLOB_RECURSE formatted CONFIGURE_DEPENDS
    "${PROJECT_SOURCE_DIR}/*.cpp" "${PROJECT_SOURCE_DIR}/*.hpp" "${PROJECT_SOURCE_DIR}/*.c"
    "${repository}/tests/fixtures/*/*.cpp")
  list(FILTER formatted EXCLUDE REGEX "/CMakeFiles/")  # a build folder inside the sources
  add_test(NAME clang_format
    COMMAND "${CLANG_FORMAT}" "--style=file:${repository}/.clang-format" --dry-run --Werror
            ${formatted})
else()
  message(WARNING "clang-format not found: the clang_format test will fail until it is installed "
                  "(`make system`; Debian: apt-get install clang-format)")
  add_test(NAME clang_format COMMAND "${CMAKE_COMMAND}" -E echo
           "clang-format not found: install it (make system) to check the C++ formatting")
  set_tests_properties(clang_format PROPERTIES FAIL_REGULAR_EXPRESSION "not found")
endif()
