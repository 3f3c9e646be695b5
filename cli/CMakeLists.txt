# The flag parser, shared with the server programs.
add_library(motionsearch_args STATIC args.cc)
target_include_directories(motionsearch_args PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(motionsearch_args PUBLIC absl::status absl::statusor absl::strings)

add_executable(motionsearch main.cc match_flags.cc progress.cc inspect.cc index.cc query.cc eval.cc
  remote.cc status.cc health.cc tune.cc)
target_link_libraries(motionsearch PRIVATE motionsearch_common motionsearch_args motionsearch_proto motionsearch_rpc
  nlohmann_json::nlohmann_json)

ms_add_test(cli_test args_test.cc)
if(TARGET cli_test)
  target_link_libraries(cli_test PRIVATE motionsearch_args)
endif()
