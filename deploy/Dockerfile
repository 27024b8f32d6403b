# roadwatch in a container: `docker build -f deploy/Dockerfile -t roadwatch .` from the repository
# root. Two stages: the build (Rust toolchain, nasm for OpenH264) and a slim Debian runtime with
# ffmpeg (streams and the containers the in-process MP4/Y4M readers do not cover).
FROM rust:1-bookworm AS build
RUN apt-get update \
 && apt-get install -y --no-install-recommends nasm \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p roadwatch-cli \
 && install -m 0755 target/release/roadwatch /usr/local/bin/roadwatch

FROM debian:bookworm-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends ffmpeg ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --create-home --home-dir /var/lib/roadwatch roadwatch
COPY --from=build /usr/local/bin/roadwatch /usr/local/bin/roadwatch
USER roadwatch
WORKDIR /var/lib/roadwatch
# SIGTERM (docker stop, a Kubernetes pod's end) ends a run like Ctrl-C: stored, marked
# incomplete, and a queue job handed back.
STOPSIGNAL SIGTERM
ENTRYPOINT ["roadwatch"]
CMD ["--help"]
