# One image for every service; the compose file picks the subcommand. The image installs the
# project from its build context (this repository), with the dependencies from the package index:
#   docker compose up                 # builds it on first use, or: docker compose build
#   docker build -f deploy/Dockerfile -t blimp-assist:latest .
# Offline, where no package index is reachable: make a wheelhouse on a machine that has one
# (deploy/container/wheelhouse.sh writes build/wheelhouse) and build with --build-arg WHEELHOUSE=1
# (docker compose: BLIMP_WHEELHOUSE=1); pip then installs from those wheels only (--no-index).
# BASE_IMAGE: any image with Python 3.11-3.13 and its venv module. Default the official slim
# image; where no image registry is reachable, deploy/container/base-image.sh makes one from
# Debian's packages (debootstrap): --build-arg BASE_IMAGE=localhost/blimp-base:bookworm.
ARG BASE_IMAGE=docker.io/library/python:3.11-slim
FROM ${BASE_IMAGE}
# EXTRAS: one image serves every compose service, telemetry included, so the default is both;
# `vehicle` alone makes an SBC-sized image (no rerun, pygame, matplotlib, datafusion).
ARG EXTRAS=vehicle,ground
ARG WHEELHOUSE=0
ENV PYTHONUNBUFFERED=1 RERUN_ANALYTICS=0 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PATH=/opt/blimp/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
WORKDIR /opt/blimp
# Dependencies first, in their own layer, from pyproject.toml alone: it is reused until the
# dependency list changes. `build/wheelhouse/dep[s]` is a pattern so that the build works
# without a wheelhouse (a fresh clone has none); with one, its dependency wheels come along.
COPY pyproject.toml build/wheelhouse/dep[s] /tmp/build/
RUN set -eu; \
    if [ "$WHEELHOUSE" = 1 ]; then \
      ls /tmp/build/*.whl >/dev/null 2>&1 || { echo "WHEELHOUSE=1 but no wheels in" \
        "build/wheelhouse/deps: run deploy/container/wheelhouse.sh first" >&2; exit 1; }; \
      set -- --no-index --find-links /tmp/build; \
    else set --; fi; \
    python3 -c 'import sys, tomllib; p = tomllib.load(open(sys.argv[1], "rb"))["project"]; \
print("\n".join(p["dependencies"] + [d for e in sys.argv[2].split(",") if e \
for d in p["optional-dependencies"][e]]))' /tmp/build/pyproject.toml "$EXTRAS" \
      >/tmp/build/requirements.txt; \
    python3 -m venv /opt/blimp/venv; \
    /opt/blimp/venv/bin/pip install -q "$@" -r /tmp/build/requirements.txt "setuptools>=77"; \
    getent passwd blimp >/dev/null || useradd --system --create-home --home-dir /home/blimp \
      --shell /usr/sbin/nologin blimp
# The project itself, from the build context (changes with every source edit).
COPY pyproject.toml README.md /opt/blimp/src/
COPY schemas /opt/blimp/src/schemas
COPY services /opt/blimp/src/services
COPY dashboards /opt/blimp/src/dashboards
# Run-time files the services read by path (maneuvers, vehicles, zenoh configs); the package's
# maneuver link (services/pilot/maneuvers -> deploy/maneuvers) resolves inside src/ too.
COPY deploy /opt/blimp/deploy
COPY deploy/maneuvers /opt/blimp/src/deploy/maneuvers
RUN set -eu; \
    /opt/blimp/venv/bin/pip install -q --no-index --no-deps --no-build-isolation /opt/blimp/src; \
    /opt/blimp/venv/bin/pip check; \
    rm -rf /tmp/build /opt/blimp/src
USER blimp
RUN rerun analytics disable >/dev/null 2>&1 || true
ENTRYPOINT ["blimp"]
CMD ["--help"]
