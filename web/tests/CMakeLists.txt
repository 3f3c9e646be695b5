# The page in headless Chromium against live servers (browser_test.cc drives
# browser_test.mjs); it skips when chromium, node_modules or the server is absent.
if(NOT MOTIONSEARCH_WEB_PAGE)
  return()
endif()
ms_add_test(web_browser_test browser_test.cc)
if(TARGET web_browser_test)
  target_link_libraries(web_browser_test PRIVATE ms_local_cluster ms_synth motionsearch_web)
  target_compile_definitions(web_browser_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>"
    MS_CLI_BINARY="$<TARGET_FILE:motionsearch>"
    MS_WEB_BINARY="${CMAKE_BINARY_DIR}/web/motionsearch-web"
    MS_WEB_STATIC="${CMAKE_BINARY_DIR}/web/static"
    MS_WEB_NODE="${MS_WEB_NODE}"
    MS_WEB_NODE_MODULES="${MS_WEB_NODE_MODULES}"
    MS_WEB_TEST_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/browser_test.mjs"
    MS_WEB_ARTIFACTS_DIR="${CMAKE_BINARY_DIR}/test-artifacts/web")
  add_dependencies(web_browser_test motionsearch-shard motionsearch-coordinator motionsearch motionsearch-web-page)
  # motionsearch-web (web/server) may be added after this folder: depend on it
  # once every folder is read.
  function(ms_web_browser_test_depend_on_server)
    if(TARGET motionsearch-web)
      add_dependencies(web_browser_test motionsearch-web)
    endif()
  endfunction()
  cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL ms_web_browser_test_depend_on_server)
endif()
