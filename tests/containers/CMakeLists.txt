# The cluster in podman containers (deploy/containers, docs/containers.md): setup, the image from
# the host's programs, 5 shard pods and a coordinator, queried from the host with the CLI and the
# Python client against the embedded engine, a replica and a whole shard stopped and restarted.
# Needs root (rootful podman; CI runs as root after deploy/containers/setup.sh, .ci/run); skips,
# saying so, otherwise. About 100 s; alone (RUN_SERIAL), since it starts six servers and builds an image.
if(TARGET motionsearch-shard AND TARGET motionsearch-coordinator AND TARGET motionsearch-web)
  add_test(NAME containers_cluster
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/containers_test.py
                   --build-dir ${CMAKE_BINARY_DIR} --source ${PROJECT_SOURCE_DIR})
  set_tests_properties(containers_cluster PROPERTIES TIMEOUT 600 LABELS containers RUN_SERIAL TRUE
                       SKIP_REGULAR_EXPRESSION "SKIPPED:")
endif()
