# The `same` binary in a small runtime image. Build from the repository root:
#   docker build -f deploy/docker/Dockerfile -t same:0.1 .
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p same-agents --bin same

FROM debian:bookworm-slim
RUN apt-get update && apt-get install -y --no-install-recommends ca-certificates python3 python3-pip \
    && rm -rf /var/lib/apt/lists/* && useradd --system --home /var/lib/same same
COPY --from=build /src/target/release/same /usr/local/bin/same
COPY deploy /etc/same/deploy
WORKDIR /etc/same
USER same
ENTRYPOINT ["/usr/local/bin/same"]
