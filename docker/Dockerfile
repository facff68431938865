# One image, both entry points: ferry-gcs (ground station) and ferry-sitl (simulator).
# Build from the repository root:  docker build -f docker/Dockerfile -t ferry .
# The base is an argument: the public python:3.11-slim by default; docker/run-containers.sh
# passes a Debian bookworm base it makes itself (python3 3.11 + venv) where no registry is
# reachable. Everything is installed at build time from pyproject.toml, at the versions of
# constraints.txt (those CI verified); nothing is downloaded at run time.
ARG BASE=python:3.11-slim

# ---- build: the project and its dependencies into a virtual environment, from wheels only ----
FROM ${BASE} AS build
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1
# Extras: `plot` because every run draws learning.png and trajectory.png (matplotlib). Not
# `fast` by default: numba (~150 MB) speeds up only the lab's batched tours (ferry-gcs
# experiment), neither the SITL nor the daemon; the lab runs without it on the numpy path.
# A lab image: --build-arg EXTRAS=plot,fast
ARG EXTRAS=plot
WORKDIR /src
COPY pyproject.toml README.md constraints.txt ./
COPY ferry_gcs ./ferry_gcs
COPY sitl_sim ./sitl_sim
COPY ferry_dialect ./ferry_dialect
COPY ferry_yaml ./ferry_yaml
# A CA bundle for pip may be lent as the build secret `ca` (a machine whose egress presents its
# own CA: `--secret id=ca,src=/etc/ssl/certs/ca-certificates.crt`). A secret is mounted for this
# RUN only and recorded nowhere in the image; without one pip uses its own bundle.
# --only-binary: no compiler is needed or used; the project's own wheel is built first.
RUN --mount=type=secret,id=ca \
    if [ -s /run/secrets/ca ]; then export PIP_CERT=/run/secrets/ca; fi; \
    python3 -m venv /opt/ferry/venv \
    && /opt/ferry/venv/bin/pip wheel --no-deps --wheel-dir /tmp/dist . \
    && /opt/ferry/venv/bin/pip install --only-binary=:all: --constraint=constraints.txt "$(ls /tmp/dist/ferry-*.whl)[${EXTRAS}]" \
    && /opt/ferry/venv/bin/pip uninstall --yes pip setuptools
# pymavlink ships ~90 MB of generated dialects (20 of them, MAVLink 1 and 2, sources and
# bytecode). ferry speaks its own (ferry_dialect, MAVLink 2); mavutil loads MAVLink 2's `all` at
# import: keep that one and ardupilotmega, common, minimal and standard (a bare mavutil's
# choices), drop the rest (~70 MB; the XML definitions stay).
RUN cd /opt/ferry/venv/lib/python3*/site-packages/pymavlink/dialects \
    && for f in v10/*.py v20/*.py; do \
         case "$f" in \
           */__init__.py|*/ardupilotmega.py|*/common.py|*/minimal.py|*/standard.py|v20/all.py) ;; \
           *) name=$(basename "$f" .py); rm "$f" "$(dirname "$f")/__pycache__/$name".*.pyc ;; \
         esac; \
       done

# ---- run: the venv and the missions on a clean base, a non-root user ----
FROM ${BASE}
ENV PATH=/opt/ferry/venv/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    MPLBACKEND=Agg \
    MAVLINK20=1
COPY --from=build /opt/ferry/venv /opt/ferry/venv
COPY missions /opt/ferry/missions
RUN useradd --create-home --uid 1000 ferry && mkdir -p /runs && chown ferry:ferry /runs
USER ferry
WORKDIR /home/ferry
VOLUME ["/runs"]

# MAVLink over UDP (the SITL's link or the GCS's listening port).
EXPOSE 14550/udp
CMD ["ferry-gcs", "--help"]
