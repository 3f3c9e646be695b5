# motionsearch-web (docs/web.md): the page's HTTP server and JSON API over the
# public gRPC API. HTTP from Debian's libcpp-httplib, found with pkg-config:
# its .pc carries the CPPHTTPLIB_*_SUPPORT definitions the library was built
# with, which every user of its header must share.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

add_library(motionsearch_web STATIC api_json.cc backend.cc embedded_index.cc motion_list.cc routes.cc uploads.cc)
target_include_directories(motionsearch_web PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_web PUBLIC motionsearch_coordinator_service motionsearch_shard_service
  motionsearch_rpc motionsearch_proto motionsearch_import motionsearch_export nlohmann_json::nlohmann_json PkgConfig::HTTPLIB
  absl::synchronization absl::time)

add_executable(motionsearch-web main.cc)
target_link_libraries(motionsearch-web PRIVATE motionsearch_web)
set_target_properties(motionsearch-web PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/web)

# The API end to end: the web server as a process, embedded and in front of a
# LocalCluster, over a synthetic index.
ms_add_test(web_api_test web_api_test.cc)
if(TARGET web_api_test)
  target_link_libraries(web_api_test PRIVATE motionsearch_web ms_local_cluster ms_synth)
  target_compile_definitions(web_api_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>"
    MS_WEB_BINARY="$<TARGET_FILE:motionsearch-web>")
  add_dependencies(web_api_test motionsearch-shard motionsearch-coordinator motionsearch-web)
endif()

# Its start, HTTPS and the TLS cluster behind it (certificates from deploy/gen-certs.sh).
ms_add_test(web_security_test web_security_test.cc)
if(TARGET web_security_test)
  target_link_libraries(web_security_test PRIVATE motionsearch_web ms_local_cluster ms_synth)
  target_compile_definitions(web_security_test PRIVATE
    MS_SHARD_BINARY="$<TARGET_FILE:motionsearch-shard>"
    MS_COORDINATOR_BINARY="$<TARGET_FILE:motionsearch-coordinator>"
    MS_WEB_BINARY="$<TARGET_FILE:motionsearch-web>"
    MS_GEN_CERTS_SCRIPT="${PROJECT_SOURCE_DIR}/deploy/gen-certs.sh")
  add_dependencies(web_security_test motionsearch-shard motionsearch-coordinator motionsearch-web)
endif()

ms_add_test(web_unit_test web_unit_test.cc)
if(TARGET web_unit_test)
  target_link_libraries(web_unit_test PRIVATE motionsearch_web)
endif()
