# sscregd and the sscreg client in a Debian 12 image: built in one stage, run from a slim
# stage holding only the runtime libraries and a non-root user.
#   docker build -f deploy/Dockerfile -t sscreg .
FROM debian:12 AS build
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      g++ cmake ninja-build pkgconf ca-certificates \
      libeigen3-dev libtbb-dev libfmt-dev libspdlog-dev nlohmann-json3-dev libcli11-dev libnanoflann-dev libproj-dev \
      libgtest-dev libgmock-dev libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler \
      libssl-dev libsqlite3-dev libyaml-cpp-dev prometheus-cpp-dev grpc-proto libcpp-httplib-dev libpqxx-dev \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release \
    && cmake --build /build --target sscregd sscreg \
    && install -D -m 0755 /build/server/sscregd /out/usr/local/bin/sscregd \
    && install -D -m 0755 /build/client/sscreg /out/usr/local/bin/sscreg

FROM debian:12-slim
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libgrpc++1.51 libgrpc29 libprotobuf32 libtbb12 libsqlite3-0 libyaml-cpp0.7 \
      libprometheus-cpp-core1.0 libprometheus-cpp-pull1.0 libspdlog1.10 libfmt9 libssl3 libcpp-httplib0.11 libpqxx-6.4 libpq5 libproj25 proj-data ca-certificates \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --home-dir /var/lib/sscreg --create-home sscreg
COPY --from=build /out/ /
COPY deploy/sscregd.yaml /etc/sscreg/sscregd.yaml
USER sscreg
WORKDIR /var/lib/sscreg
EXPOSE 50051 9464 8080
VOLUME ["/var/lib/sscreg"]
# SERVING once the reference is loaded (the client asks grpc.health.v1).
HEALTHCHECK --interval=30s --timeout=5s --start-period=10m --retries=3 \
  CMD ["/usr/local/bin/sscreg", "health", "--server", "127.0.0.1:50051"]
ENTRYPOINT ["/usr/local/bin/sscregd", "--config", "/etc/sscreg/sscregd.yaml"]
