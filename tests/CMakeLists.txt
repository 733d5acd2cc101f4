find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB testing_srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/testing/*.cc")
add_library(sinew_testing STATIC ${testing_srcs})
target_link_libraries(sinew_testing PUBLIC sinew_core GTest::gtest GTest::gmock)
target_include_directories(sinew_testing PUBLIC ${SINEW_SOURCE_DIR})
target_compile_definitions(sinew_testing PUBLIC
  SINEW_SHARED_DATA_DIR="${SINEW_SOURCE_DIR}/../shared/data"
  SINEW_BINARY="${CMAKE_BINARY_DIR}/sinew"
  SINEW_SOURCE_ROOT="${SINEW_SOURCE_DIR}")

# One test binary per library folder: tests/<folder>/*_test.cc.
foreach(folder core calibration capture model solver review export synth character farm e2e)
  file(GLOB test_srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cc")
  if(test_srcs)
    add_executable(${folder}_tests ${test_srcs})
    # Each folder's tests link only that folder's library (and what it uses), so a folder can be
    # built and tested while others are in progress.
    if(folder STREQUAL "e2e")
      set(lib sinew_synth)
    elseif(folder STREQUAL "character")
      set(lib sinew_character sinew_synth)  # the tests build their pairs with the generator
    else()
      set(lib sinew_${folder})
    endif()
    target_link_libraries(${folder}_tests PRIVATE ${lib} sinew_testing)
    # Command-line tests run the built binary: build it with every suite.
    add_dependencies(${folder}_tests sinew)
    set(props ENVIRONMENT "SINEW_TEST_TMP=${CMAKE_BINARY_DIR}/test_tmp")
    # The farm tests share one Slurm cluster (scripts/slurm-local.sh): one at a time.
    if(folder STREQUAL "farm")
      list(APPEND props RESOURCE_LOCK slurm_cluster)
    endif()
    gtest_discover_tests(${folder}_tests DISCOVERY_TIMEOUT 60 PROPERTIES ${props})
  endif()
endforeach()

# Python: the module's pytest tests (python/tests/) and the review page in headless Chromium
# (tests/browser/), both on one small pipeline the CLI builds once (python_fixture).
if(SINEW_PYTHON_EXECUTABLE)
  set(py_fixture "${CMAKE_BINARY_DIR}/test_tmp/python_fixture")
  add_test(NAME python_fixture
           COMMAND ${SINEW_PYTHON_EXECUTABLE} ${SINEW_SOURCE_DIR}/python/tests/make_fixture.py
                   ${CMAKE_BINARY_DIR}/sinew ${py_fixture})
  set_tests_properties(python_fixture PROPERTIES FIXTURES_SETUP sinew_python_fixture TIMEOUT 600)
  set(py_env "SINEW_FIXTURE=${py_fixture}" "SINEW_BINARY=${CMAKE_BINARY_DIR}/sinew"
             "SINEW_PYTHON_DIR=${CMAKE_BINARY_DIR}/python" "SINEW_TEST_TMP=${CMAKE_BINARY_DIR}/test_tmp"
             "SINEW_SCREENSHOT=${CMAKE_BINARY_DIR}/test_tmp/review_page.png")
  if(SINEW_PYTHON_MODULE)
    add_test(NAME python_module
             COMMAND ${SINEW_PYTHON_EXECUTABLE} -m pytest -q -s -p no:cacheprovider ${SINEW_SOURCE_DIR}/python/tests)
    set_tests_properties(python_module PROPERTIES FIXTURES_REQUIRED sinew_python_fixture ENVIRONMENT "${py_env}"
                                                  RUN_SERIAL TRUE TIMEOUT 600)
  endif()
  find_program(SINEW_CHROMIUM chromium)
  find_program(SINEW_CHROMEDRIVER chromedriver)
  if(SINEW_CHROMIUM AND SINEW_CHROMEDRIVER)
    add_test(NAME browser_review_page
             COMMAND ${SINEW_PYTHON_EXECUTABLE} -m pytest -q -s -p no:cacheprovider ${SINEW_SOURCE_DIR}/tests/browser)
    set_tests_properties(browser_review_page PROPERTIES FIXTURES_REQUIRED sinew_python_fixture
                                                        ENVIRONMENT "${py_env}" TIMEOUT 600)
  else()
    message(STATUS "sinew: chromium or chromedriver not found; the review page's browser tests are not registered")
  endif()
endif()
