# syntax=docker/dockerfile:1
# Multi-stage build: compile in the Rust image, run in a slim Debian with only the binary and the shipped models.

FROM rust:1-slim-bookworm AS build
WORKDIR /src
# Dependencies first, so source edits do not rebuild them.
COPY Cargo.toml Cargo.lock ./
COPY benches ./benches
RUN mkdir -p src && echo 'fn main() {}' > src/main.rs && echo '' > src/lib.rs \
    && cargo build --release --locked --bin spall || true
COPY src ./src
COPY openapi.yaml ./
RUN touch src/main.rs src/lib.rs && cargo build --release --locked --bin spall

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates curl \
    && rm -rf /var/lib/apt/lists/* \
    && groupadd --system --gid 10001 spall \
    && useradd --system --uid 10001 --gid spall --home /var/lib/spall spall \
    && mkdir -p /var/lib/spall/models /var/lib/spall/data \
    && chown -R spall:spall /var/lib/spall
COPY --from=build /src/target/release/spall /usr/local/bin/spall
# The shipped default model; a volume mounted on /var/lib/spall/models replaces it (copy it there first to keep it).
COPY --chown=spall:spall models/ /var/lib/spall/models/
# A numeric user, so Kubernetes' runAsNonRoot can check it (deploy/kubernetes runs as 10001).
USER 10001:10001
WORKDIR /var/lib/spall
ENV SPALL_ADDR=0.0.0.0:8080 \
    SPALL_MODELS_DIR=/var/lib/spall/models \
    SPALL_DATA_DIR=/var/lib/spall/data \
    SPALL_LOG_FORMAT=json
EXPOSE 8080
HEALTHCHECK --interval=15s --timeout=3s --start-period=10s --retries=3 \
    CMD curl -fsS http://127.0.0.1:8080/readyz || exit 1
ENTRYPOINT ["/usr/local/bin/spall"]
CMD ["serve"]
