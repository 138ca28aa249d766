# Builds `hamlet` in release mode and runs `hamlet serve` on the built-in model.
#   docker build -f deploy/Dockerfile -t hamlet .
#   docker run -p 50051:50051 -p 9464:9464 hamlet
# (protoc is vendored by the build, so the builder image needs nothing but Rust.)
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin hamlet

FROM debian:bookworm-slim
COPY --from=build /src/target/release/hamlet /usr/local/bin/hamlet
EXPOSE 50051 9464
USER nobody
ENTRYPOINT ["/usr/local/bin/hamlet"]
CMD ["serve"]
