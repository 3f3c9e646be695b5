
add_executable(motionsearch main.cc args.cc match_flags.cc progress.cc inspect.cc index.cc query.cc eval.cc)
target_link_libraries(motionsearch PRIVATE motionsearch_common nlohmann_json::nlohmann_json)

ms_add_test(cli_test args_test.cc args.cc)
