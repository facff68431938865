# One image, both entry points: ferry-gcs (ground station) and ferry-sitl (simulator).
# Build from the repository root:  docker build -f docker/Dockerfile -t ferry .
# Everything is installed at build time from pyproject.toml; nothing is downloaded at run time.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    MPLBACKEND=Agg \
    MAVLINK20=1

WORKDIR /opt/ferry
COPY pyproject.toml README.md ./
COPY ferry_gcs ./ferry_gcs
COPY sitl_sim ./sitl_sim
COPY ferry_dialect ./ferry_dialect
COPY missions ./missions

# Only what pyproject.toml declares: the package, its `plot` extra (for learning.png etc.) and
# its `fast` extra (numba: the lab's compiled tour kernel). The install is read-only for the
# `ferry` user: numba then caches its kernel in the user cache (compiled.py explains).
RUN pip install ".[plot,fast]"

RUN useradd --create-home --uid 1000 ferry && mkdir -p /runs && chown ferry:ferry /runs
USER ferry
WORKDIR /home/ferry
VOLUME ["/runs"]

# MAVLink over UDP (the SITL's link or the GCS's listening port).
EXPOSE 14550/udp
CMD ["ferry-gcs", "--help"]
