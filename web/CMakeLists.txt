add_subdirectory(page)
if(MS_BUILD_TESTS)
  add_subdirectory(tests)
endif()
