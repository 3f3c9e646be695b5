# The web viewer (docs/web.md): the server, and the page it serves.
add_subdirectory(server)
add_subdirectory(page)
if(MS_BUILD_TESTS)
  add_subdirectory(tests)
endif()
