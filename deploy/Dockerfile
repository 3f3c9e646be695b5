# The one motion-search image: motionsearch, motionsearch-shard, motionsearch-coordinator,
# motionsearch-synth and motionsearch-web in /usr/local/bin, and a demo index (synthetic takes,
# 4 shards) in /opt/motionsearch/demo-index that deploy/k8s serves unless told otherwise
# (docs/deploy.md, docs/containers.md).
#
# Two ways to build it, from the repository root:
#
#   podman build -f deploy/Dockerfile --ignorefile deploy/Dockerfile.dockerignore -t motionsearch:latest .
#       compiles inside (the default, last stage "runtime"; 35 min on 2 busy cores, docs/containers.md)
#
#   bash deploy/containers/build-image.sh [--build-dir build]
#       the cheap path (CI): the stage "host-binaries" takes the programs already built on this
#       Debian 12 host, and the web page's files if built, from a context folder the script
#       stages (bin/, static/); `podman build --target host-binaries` on that folder
#
# The build stage installs tools/debian-packages.txt, as on a development machine; the runtime
# stages only the shared libraries the programs link (ldd of the five, mapped to Debian 12
# packages), and check that each program starts.
FROM debian:12 AS build
COPY tools/debian-packages.txt tools/install-deps.sh /src/tools/
RUN bash /src/tools/install-deps.sh
COPY . /src
# The page needs npm's three.js (web/package-lock.json), which an image build cannot be assumed to
# reach: this stage builds the servers without it; host-binaries carries the host's page.
RUN cmake -S /src -B /build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMS_BUILD_TESTS=OFF -DMS_BUILD_BENCH=OFF \
      -DMOTIONSEARCH_WEB_PAGE=OFF \
 && cmake --build /build --target motionsearch motionsearch-shard motionsearch-coordinator motionsearch-synth \
      motionsearch-web \
 && mkdir -p /out/bin /out/static \
 && cp /build/cli/motionsearch /build/shard/motionsearch-shard /build/coordinator/motionsearch-coordinator \
       /build/tools/motionsearch-synth /build/web/motionsearch-web /out/bin/ \
 && strip --strip-debug /out/bin/*

# What both runtime stages share: the shared libraries and the user the manifests run as.
FROM debian:12-slim AS runtime-base
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libgrpc++1.51 libgrpc29 libprotobuf32 libabsl20220623 libc-ares2 libre2-9 libssl3 liblz4-1 libxxhash0 \
      libstdc++6 zlib1g libprometheus-cpp-core1.0 libprometheus-cpp-pull1.0 libcivetweb1 \
      libassimp5 libcpp-httplib0.11 \
 && apt-get clean && rm -rf /var/lib/apt/lists/* \
 && useradd --uid 10001 --user-group --no-create-home --shell /usr/sbin/nologin motionsearch

# The cheap path: programs built on the host (same Debian 12), staged by build-image.sh.
FROM runtime-base AS host-binaries
COPY bin/ /usr/local/bin/
# The page's files (empty when the host built without the page).
COPY static/ /usr/local/share/motionsearch/static/
# The demo index, with the shard count deploy/k8s/topology.txt is laid out for (4); built where
# the image keeps it, so that the source paths its results name exist there.
RUN motionsearch-synth --out /opt/motionsearch/demo-takes --per-class 4 --seed 7 \
 && motionsearch index --out /opt/motionsearch/demo-index --shards 4 --quiet /opt/motionsearch/demo-takes \
 && motionsearch --help >/dev/null && motionsearch health --help >/dev/null && motionsearch-shard --help >/dev/null \
 && motionsearch-coordinator --help >/dev/null && motionsearch-web --help >/dev/null
USER 10001:10001
EXPOSE 50051 9090 8080
CMD ["motionsearch", "--help"]

# The default: everything compiled in the build stage above.
FROM runtime-base AS runtime
COPY --from=build /out/bin/ /usr/local/bin/
COPY --from=build /out/static/ /usr/local/share/motionsearch/static/
RUN motionsearch-synth --out /opt/motionsearch/demo-takes --per-class 4 --seed 7 \
 && motionsearch index --out /opt/motionsearch/demo-index --shards 4 --quiet /opt/motionsearch/demo-takes \
 && motionsearch --help >/dev/null && motionsearch health --help >/dev/null && motionsearch-shard --help >/dev/null \
 && motionsearch-coordinator --help >/dev/null && motionsearch-web --help >/dev/null
USER 10001:10001
EXPOSE 50051 9090 8080
CMD ["motionsearch", "--help"]
