# dpmc image for the Kubernetes manifests (and any container scheduler):
#   docker build -f deploy/Dockerfile -t ghcr.io/your-org/dpmc:0.1.0 .
# The binary is /usr/local/bin/dpmc (the entrypoint); the repository's data/ and campaigns/ are
# in /opt/dpmc, so a campaign may name /opt/dpmc/data/vessels/drillship-1to40.toml. Mesa's
# Vulkan drivers give wgpu a software adapter; on GPU nodes the NVIDIA container toolkit adds
# the NVIDIA Vulkan driver.
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin dpmc

FROM debian:bookworm-slim
RUN apt-get update && apt-get install -y --no-install-recommends mesa-vulkan-drivers libvulkan1 ca-certificates \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/dpmc /usr/local/bin/dpmc
COPY data /opt/dpmc/data
COPY campaigns /opt/dpmc/campaigns
ENV XDG_RUNTIME_DIR=/tmp
# Run as an unprivileged user (uid 10001); results go to a mounted, writable --out.
RUN useradd --system --uid 10001 --no-create-home dpmc
USER 10001
WORKDIR /opt/dpmc
ENTRYPOINT ["dpmc"]
