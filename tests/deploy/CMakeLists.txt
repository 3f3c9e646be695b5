# Deployment: the Kubernetes manifests (deploy/k8s) and the example Python client
# (clients/python), all run with Debian's /usr/bin/python3.

# The manifests' objects, probes, selectors and topology, from the YAML files as kustomize reads them.
add_test(NAME k8s_manifests
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/k8s_manifests_test.py ${PROJECT_SOURCE_DIR} --static)
# The same on what `kubectl kustomize deploy/k8s` renders; skips, saying so, without kubectl.
add_test(NAME k8s_manifests_render
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/k8s_manifests_test.py ${PROJECT_SOURCE_DIR} --render)
set_tests_properties(k8s_manifests_render PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED:")

# The Python client against 2 shards and a coordinator on loopback, checked against the embedded
# index (motionsearch query --index --json).
if(TARGET motionsearch-shard AND TARGET motionsearch-coordinator)
  add_test(NAME python_client
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python_client_test.py
                   --motionsearch $<TARGET_FILE:motionsearch>
                   --shard $<TARGET_FILE:motionsearch-shard>
                   --coordinator $<TARGET_FILE:motionsearch-coordinator>
                   --synth $<TARGET_FILE:motionsearch-synth>
                   --source ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_client PROPERTIES TIMEOUT 300)
endif()
