# syntax=docker/dockerfile:1
# Builder: the Rust of the dev toolchain. The crate's locked dependencies need >= 1.89
# (tests/dockerfile.rs checks this tag against Cargo.toml and Cargo.lock).
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin gncvt

# Runtime: same Debian release as the builder (glibc), no package installs; the health
# check is the binary's own `gncvt health`.
FROM debian:bookworm-slim
COPY --from=build /src/target/release/gncvt /usr/local/bin/gncvt
# Numeric uid:gid, not in /etc/passwd: nothing in the image runs as root.
USER 10001:10001
ENV GNCVT_ADDR=0.0.0.0:8080
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=3s --start-period=5s --retries=3 \
    CMD ["/usr/local/bin/gncvt", "health", "--addr", "127.0.0.1:8080"]
ENTRYPOINT ["/usr/local/bin/gncvt"]
CMD ["serve"]
