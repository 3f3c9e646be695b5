# The one motion-search image: motionsearch, motionsearch-shard, motionsearch-coordinator and
# motionsearch-synth in /usr/local/bin, and a demo index (synthetic takes, 4 shards) in
# /opt/motionsearch/demo-index that deploy/k8s serves unless told otherwise (docs/deploy.md).
#
#   docker build -f deploy/Dockerfile -t motionsearch:latest .      (from the repository root)
#
# The build stage installs tools/debian-packages.txt, as on a development machine; the runtime
# stage only the shared libraries the programs link (ldd of the four, mapped to Debian 12 packages),
# and checks that each program starts.
FROM debian:12 AS build
COPY tools/debian-packages.txt tools/install-deps.sh /src/tools/
RUN bash /src/tools/install-deps.sh
COPY . /src
RUN cmake -S /src -B /build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMS_BUILD_TESTS=OFF -DMS_BUILD_BENCH=OFF \
 && cmake --build /build --target motionsearch motionsearch-shard motionsearch-coordinator motionsearch-synth \
 && mkdir -p /out/bin \
 && cp /build/cli/motionsearch /build/shard/motionsearch-shard /build/coordinator/motionsearch-coordinator \
       /build/tools/motionsearch-synth /out/bin/ \
 && strip --strip-debug /out/bin/*
# The demo index, with the shard count deploy/k8s/topology.txt is laid out for (4); built where
# the runtime image keeps it, so that the source paths its results name exist there.
RUN /out/bin/motionsearch-synth --out /opt/motionsearch/demo-takes --per-class 4 --seed 7 \
 && /out/bin/motionsearch index --out /opt/motionsearch/demo-index --shards 4 --quiet /opt/motionsearch/demo-takes

FROM debian:12-slim
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libgrpc++1.51 libgrpc29 libprotobuf32 libabsl20220623 libc-ares2 libre2-9 libssl3 liblz4-1 libxxhash0 \
      libstdc++6 zlib1g libprometheus-cpp-core1.0 libprometheus-cpp-pull1.0 libcivetweb1 \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /out/bin/ /usr/local/bin/
COPY --from=build /opt/motionsearch/ /opt/motionsearch/
RUN useradd --uid 10001 --user-group --no-create-home --shell /usr/sbin/nologin motionsearch \
 && motionsearch --help >/dev/null && motionsearch health --help >/dev/null && motionsearch-shard --help >/dev/null && motionsearch-coordinator --help >/dev/null
USER 10001:10001
EXPOSE 50051 9090
CMD ["motionsearch", "--help"]
