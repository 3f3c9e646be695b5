add_executable(motionsearch main.cc match_flags.cc progress.cc inspect.cc index.cc query.cc eval.cc
  remote.cc status.cc health.cc tune.cc export.cc ingest.cc)
target_link_libraries(motionsearch PRIVATE motionsearch_common motionsearch_flags motionsearch_proto motionsearch_rpc
  nlohmann_json::nlohmann_json)
