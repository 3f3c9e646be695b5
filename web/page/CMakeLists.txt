# The page (docs/web.md, "The page"): its files and the vendored three.js,
# copied to build/web/static/, which motionsearch-web serves by default.
# three.js comes from npm (web/package-lock.json), installed by `npm ci`
# into the build folder and re-run only when the lock file changes; nothing
# is loaded from the internet when the page runs.
option(MOTIONSEARCH_WEB_PAGE "Build the web page (needs node and npm)" ON)
if(NOT MOTIONSEARCH_WEB_PAGE)
  message(STATUS "web page: skipped (MOTIONSEARCH_WEB_PAGE=OFF)")
  return()
endif()

find_program(MS_NODE_EXECUTABLE NAMES node nodejs)
find_program(MS_NPM_EXECUTABLE npm)
if(NOT MS_NODE_EXECUTABLE OR NOT MS_NPM_EXECUTABLE)
  message(FATAL_ERROR
    "The web page needs node and npm to install three.js (web/package.json), but "
    "node=${MS_NODE_EXECUTABLE} npm=${MS_NPM_EXECUTABLE}. Install Debian's nodejs and npm "
    "(tools/debian-packages.txt), or configure with -DMOTIONSEARCH_WEB_PAGE=OFF to build without the page.")
endif()

set(ms_web_npm_dir ${CMAKE_CURRENT_BINARY_DIR}/npm)
set(ms_web_npm_stamp ${ms_web_npm_dir}/npm-ci.stamp)
set(ms_web_lock ${PROJECT_SOURCE_DIR}/web/package-lock.json)
set(ms_web_package ${PROJECT_SOURCE_DIR}/web/package.json)
# For the browser tests (web/tests), which run puppeteer-core from here.
set(MS_WEB_NODE_MODULES ${ms_web_npm_dir}/node_modules CACHE INTERNAL "npm ci's node_modules for the web page and its tests")
set(MS_WEB_NODE ${MS_NODE_EXECUTABLE} CACHE INTERNAL "node, for the browser tests")

# PUPPETEER_SKIP_DOWNLOAD: puppeteer-core never downloads a browser, and the
# variable keeps it so should the dependency change; the tests use Debian's chromium.
add_custom_command(
  OUTPUT ${ms_web_npm_stamp}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${ms_web_npm_dir}
  COMMAND ${CMAKE_COMMAND} -E copy ${ms_web_package} ${ms_web_lock} ${ms_web_npm_dir}/
  COMMAND ${CMAKE_COMMAND} -E env PUPPETEER_SKIP_DOWNLOAD=1 PUPPETEER_SKIP_CHROMIUM_DOWNLOAD=1
          ${MS_NPM_EXECUTABLE} ci --no-audit --no-fund --loglevel=error
  COMMAND ${CMAKE_COMMAND} -E touch ${ms_web_npm_stamp}
  WORKING_DIRECTORY ${ms_web_npm_dir}
  DEPENDS ${ms_web_lock} ${ms_web_package}
  COMMENT "npm ci for the web page (three.js, puppeteer-core)"
  VERBATIM)

set(ms_web_static ${CMAKE_BINARY_DIR}/web/static)
set(ms_web_page_files
  index.html style.css
  main.js api.js body.js viewer.js)
set(ms_web_three ${ms_web_npm_dir}/node_modules/three)
# three.module.js imports ./three.core.js; the addons import "three" (the import map).
set(ms_web_vendor_files
  ${ms_web_three}/build/three.module.js
  ${ms_web_three}/build/three.core.js
  ${ms_web_three}/examples/jsm/loaders/BVHLoader.js
  ${ms_web_three}/examples/jsm/controls/OrbitControls.js
  ${ms_web_three}/LICENSE)

set(ms_web_outputs)
foreach(f IN LISTS ms_web_page_files)
  add_custom_command(
    OUTPUT ${ms_web_static}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/${f} ${ms_web_static}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${f}
    VERBATIM)
  list(APPEND ms_web_outputs ${ms_web_static}/${f})
endforeach()
set(ms_web_vendor_outputs)
foreach(f IN LISTS ms_web_vendor_files)
  get_filename_component(name ${f} NAME)
  if(name STREQUAL "LICENSE")
    set(name three-LICENSE.txt)
  endif()
  list(APPEND ms_web_vendor_outputs ${ms_web_static}/vendor/${name})
endforeach()
add_custom_command(
  OUTPUT ${ms_web_vendor_outputs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${ms_web_static}/vendor
  COMMAND ${CMAKE_COMMAND} -E copy
          ${ms_web_three}/build/three.module.js ${ms_web_three}/build/three.core.js
          ${ms_web_three}/examples/jsm/loaders/BVHLoader.js
          ${ms_web_three}/examples/jsm/controls/OrbitControls.js
          ${ms_web_static}/vendor/
  COMMAND ${CMAKE_COMMAND} -E copy ${ms_web_three}/LICENSE ${ms_web_static}/vendor/three-LICENSE.txt
  DEPENDS ${ms_web_npm_stamp}
  COMMENT "three.js into build/web/static/vendor"
  VERBATIM)

add_custom_target(motionsearch-web-page ALL DEPENDS ${ms_web_outputs} ${ms_web_vendor_outputs} ${ms_web_npm_stamp})
