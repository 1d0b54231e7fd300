# One image for every service; the compose file picks the subcommand.
# Build (from the repository root), after the wheelhouse is made on the host:
#   deploy/container/wheelhouse.sh            # build/wheelhouse: the project + its dependencies
#   podman build -f deploy/Dockerfile -t blimp-assist:latest .
# Nothing is downloaded inside the container: pip installs from the wheelhouse only (--no-index).
# BASE_IMAGE: any image with Python 3.11-3.13 and its venv module. Default the official slim
# image; where no registry is reachable, deploy/container/base-image.sh makes one from Debian's
# packages (debootstrap) and the build passes --build-arg BASE_IMAGE=localhost/blimp-base:bookworm.
ARG BASE_IMAGE=docker.io/library/python:3.11-slim
FROM ${BASE_IMAGE}
ENV PYTHONUNBUFFERED=1 RERUN_ANALYTICS=0 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PATH=/opt/blimp/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
WORKDIR /opt/blimp
# The extras are chosen when the wheelhouse is made (`wheelhouse.sh vehicle` for an SBC-sized
# image); one image serves every compose service, telemetry included, so the default is both.
# Dependencies first, in their own layer: it is reused until they change.
COPY build/wheelhouse/deps /tmp/wheelhouse/deps
RUN python3 -m venv /opt/blimp/venv \
 && /opt/blimp/venv/bin/pip install -q --no-index /tmp/wheelhouse/deps/*.whl \
 && rm -rf /tmp/wheelhouse \
 && (getent passwd blimp >/dev/null || useradd --system --create-home --home-dir /home/blimp \
        --shell /usr/sbin/nologin blimp)
COPY build/wheelhouse/project /tmp/wheelhouse/project
RUN /opt/blimp/venv/bin/pip install -q --no-index --no-deps /tmp/wheelhouse/project/*.whl \
 && /opt/blimp/venv/bin/pip check \
 && rm -rf /tmp/wheelhouse
# Run-time files the services read by path (maneuvers, vehicles, zenoh configs).
COPY deploy ./deploy
USER blimp
RUN rerun analytics disable >/dev/null 2>&1 || true
ENTRYPOINT ["blimp"]
CMD ["--help"]
