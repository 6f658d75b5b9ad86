# syntax=docker/dockerfile:1
# deixis services in a container: for a machine with Docker (the project's CI machines run no
# Docker engine). deploy/docker-compose.yml builds this image and runs every service from it.
#   docker build -t deixis .              (amd64; on arm64: --build-arg EXTRAS=view,ros2 , no RealSense)
#   docker run --rm deixis run camera     (any `deixis` command: the entrypoint is deixis)
FROM python:3.11-slim-bookworm

# The view and ros2 extras too: compose runs `deixis run view` and `deixis run ros2` from it.
ARG EXTRAS=realsense,view,ros2
ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    DEIXIS_CELL=/etc/deixis/cell.toml

# libusb-1.0: pyrealsense2 loads it at import (a camera comes in with --device /dev/bus/usb).
RUN apt-get update \
    && apt-get install -y --no-install-recommends libusb-1.0-0 \
    && rm -rf /var/lib/apt/lists/*

# Installed as a package (not editable), then the sources go: the image holds site-packages.
# The product only: no lab/ and no lab extra (`deixis evaluate` and `bench` say so and exit 2).
# The bundled MoveNet model ships inside the package; the build fails if it did not. The demo
# cell (the simulated cell) becomes /etc/deixis/cell.toml; mount your own over it.
COPY pyproject.toml README.md /tmp/deixis/
COPY schemas /tmp/deixis/schemas
COPY settings /tmp/deixis/settings
COPY services /tmp/deixis/services
COPY cli /tmp/deixis/cli
RUN pip install "/tmp/deixis${EXTRAS:+[$EXTRAS]}" \
    && mkdir -p /etc/deixis \
    && cp /tmp/deixis/settings/cells/default.toml /etc/deixis/cell.toml \
    && rm -rf /tmp/deixis \
    && python -c "import pathlib, services.pose as p; m = pathlib.Path(p.__file__).parent / 'models' / 'movenet_multipose_lightning.onnx'; assert m.stat().st_size > 1_000_000, m"

# Non-root; video and plugdev for a camera passed in as a device.
RUN useradd --system --uid 10001 --user-group --groups video,plugdev \
        --home-dir /var/lib/deixis --create-home --shell /usr/sbin/nologin deixis
USER deixis
WORKDIR /var/lib/deixis

ENTRYPOINT ["deixis"]
CMD ["run", "camera"]
