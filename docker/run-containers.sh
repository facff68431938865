#!/usr/bin/env bash
# `make containers`: build the image and fly a learning run between two containers, from nothing.
#
# On a Debian/Ubuntu machine (as root, or with sudo; no Docker or registry needed): installs podman,
# runc, podman-compose and debootstrap if missing (apt-get); makes a local Debian bookworm base
# image once with debootstrap (no registry needed) and reuses it afterwards; builds
# docker/Dockerfile on it; runs docker/compose.yaml with podman-compose (the `sitl` and `gcs`
# services on their own network, the GCS flying a learning run against the SITL by service
# name) with the run folder bind-mounted from the host; checks that folder (trials.jsonl
# complete, `ferry-gcs replay` reproduces every update, the GCS exited 0); tears the stack down.
# Exit 0 only if all of that held; otherwise exit 1 with one line saying what failed.
#
#   docker/run-containers.sh [all|setup|base|image|fly]     (default: all; each implies setup)
#
# Environment: FERRY_RUNS (host folder for the run; default runs/containers/<UTC time>, must not
# hold a run), FERRY_BASE (base image; unset: the local Debian one, made if missing),
# FERRY_CA (CA bundle lent to pip as a build secret, never stored in the image; default the
# host's bundle; `none` for none),
# FERRY_MIRROR (Debian mirror for debootstrap), FERRY_TIMEOUT_S (bound on the flight, 600).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
COMPOSE_FILE=$ROOT/docker/compose.yaml
PROJECT=ferry
NETWORK=${PROJECT}_ferrynet
LOCAL_BASE=localhost/ferry-base:bookworm
IMAGE=localhost/ferry:latest  # compose.yaml's `image: ferry:latest`
MIRROR=${FERRY_MIRROR:-http://deb.debian.org/debian}
CA=${FERRY_CA:-${PIP_CERT:-/etc/ssl/certs/ca-certificates.crt}}
TIMEOUT_S=${FERRY_TIMEOUT_S:-600}
CONF_DROPIN=/etc/containers/containers.conf.d/50-ferry-runc.conf
IMAGE_UID=1000  # the image's `ferry` user (docker/Dockerfile)

say() { printf 'run-containers: %s\n' "$*" >&2; }
die() { say "$*"; exit 1; }
clock() { date +%s; }

SUDO=()
if [[ $EUID -ne 0 ]]; then
    type -P sudo >/dev/null || die "needs root (apt-get, rootful podman): run as root or install sudo"
    SUDO=(sudo)
fi
PODMAN=("${SUDO[@]}" podman)

# 1. Tools from the distribution, and the two podman settings this machine kind needs.
setup() {
    local missing=()
    type -P podman >/dev/null || missing+=(podman)
    type -P runc >/dev/null || missing+=(runc)
    type -P podman-compose >/dev/null || missing+=(podman-compose)
    type -P debootstrap >/dev/null || missing+=(debootstrap)
    if ((${#missing[@]})); then
        type -P apt-get >/dev/null || die "missing ${missing[*]} and no apt-get to install them"
        say "installing ${missing[*]} (apt-get)"
        "${SUDO[@]}" apt-get update -qq || die "apt-get update failed"
        "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive \
            apt-get install -y -qq "${missing[@]}" >/dev/null || die "apt-get install failed"
    fi
    # crun, podman's default runtime, fails on hybrid-cgroup hosts ("cgroups in hybrid mode not
    # supported"), and default ulimits cannot be set inside some sandboxes ("error setting
    # rlimit type 7"). A drop-in selects runc and no default ulimits; the main containers.conf
    # is left alone. Written once, kept if it exists; delete it to undo.
    if [[ ! -e $CONF_DROPIN ]]; then
        say "writing $CONF_DROPIN (runtime runc, default_ulimits = [])"
        "${SUDO[@]}" mkdir -p "$(dirname "$CONF_DROPIN")"
        printf '%s\n' "# written by ferry's docker/run-containers.sh (delete to undo)" \
            '[containers]' 'default_ulimits = []' '' '[engine]' 'runtime = "runc"' |
            "${SUDO[@]}" tee "$CONF_DROPIN" >/dev/null
    fi
}

# 2. The base image: Debian bookworm's python3 (3.11) and venv, made with debootstrap, once.
base() {
    [[ -z ${FERRY_BASE:-} ]] || return 0
    if "${PODMAN[@]}" image exists "$LOCAL_BASE"; then
        say "base $LOCAL_BASE exists, reused (podman rmi it to remake)"
        return
    fi
    local rootfs log
    rootfs=$("${SUDO[@]}" mktemp -d /var/tmp/ferry-base.XXXXXX)
    log=$rootfs.log
    say "making $LOCAL_BASE with debootstrap in $rootfs (network-bound, minutes; log $log)"
    if ! "${SUDO[@]}" nice -n 10 debootstrap --variant=minbase --include=python3,python3-venv \
            bookworm "$rootfs" "$MIRROR" >"$log" 2>&1; then
        die "debootstrap failed: see $log (rootfs left in $rootfs)"
    fi
    # Nothing reads documentation, manuals or translations in a container (~50 MB); the
    # packages' copyright files stay.
    "${SUDO[@]}" find "$rootfs/usr/share/doc" -xdev -type f ! -name copyright -delete
    "${SUDO[@]}" rm -rf --one-file-system "$rootfs"/usr/share/{man,info,locale}/* \
        "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/cache/apt/*.bin "$rootfs"/var/lib/apt/lists/*
    "${SUDO[@]}" tar --one-file-system -C "$rootfs" -c . |
        "${PODMAN[@]}" import --change 'CMD ["/bin/bash"]' - "$LOCAL_BASE" >/dev/null 2>&1 ||
        die "podman import of $rootfs failed"
    "${SUDO[@]}" rm -rf --one-file-system "$rootfs" "$log"
}

# 3. The image (layers cached by podman: a rebuild after no change takes seconds).
image() {
    local args=(build --layers --file "$ROOT/docker/Dockerfile" --tag "$IMAGE"
                --build-arg "BASE=${FERRY_BASE:-$LOCAL_BASE}")
    if [[ $CA != none ]]; then
        [[ -s $CA ]] || die "FERRY_CA=$CA: no such file (give a CA bundle or FERRY_CA=none)"
        args+=(--secret "id=ca,src=$CA")
    fi
    say "building $IMAGE on ${FERRY_BASE:-$LOCAL_BASE}"
    "${SUDO[@]}" nice -n 10 podman "${args[@]}" "$ROOT" >&2 || die "podman build failed"
    say "$IMAGE: $("${PODMAN[@]}" image inspect --format '{{.Size}}' "$IMAGE" |
        awk '{printf "%.0f MB", $1 / 1e6}')"
}

# 4. The compose stack: fly, check the run folder on the host, tear down.
compose() { "${SUDO[@]}" env "FERRY_RUNS=$RUNS" podman-compose -p "$PROJECT" -f "$COMPOSE_FILE" "$@"; }

teardown() {
    # rm --volumes first: the image declares VOLUME /runs, so the sitl container (nothing mounted
    # there) has an anonymous volume that `podman-compose down` would leave behind.
    local service
    for service in gcs sitl; do
        "${PODMAN[@]}" rm --force --volumes "${PROJECT}_${service}_1" >/dev/null 2>&1 || true
    done
    compose down >/dev/null 2>&1 || true
    if "${PODMAN[@]}" network exists "$NETWORK"; then
        "${PODMAN[@]}" network rm "$NETWORK" >/dev/null
    fi
}

fly() {
    RUNS=${FERRY_RUNS:-$ROOT/runs/containers/$(date -u +%Y%m%dT%H%M%SZ)}
    [[ $RUNS = /* ]] || RUNS=$PWD/$RUNS
    [[ ! -e $RUNS/demo ]] ||
        die "$RUNS/demo exists: give another FERRY_RUNS (a run is never overwritten)"
    "${PODMAN[@]}" image exists "$IMAGE" || die "no image $IMAGE: run '$0 image' first"
    mkdir -p "$RUNS"
    "${SUDO[@]}" chown "$IMAGE_UID:$IMAGE_UID" "$RUNS"  # the container's user writes the run
    teardown  # a stack left over by an interrupted run
    trap 'teardown; "${SUDO[@]}" chown -R "$(id -u):$(id -g)" "$RUNS"' EXIT
    say "flying: sitl + gcs (docker/compose.yaml), run folder $RUNS/demo"
    compose up -d --no-build 2>&1 | "${SUDO[@]}" tee "$RUNS/podman-compose.log" >/dev/null ||
        die "podman-compose up failed: see $RUNS/podman-compose.log"
    local rc
    rc=$(timeout "$TIMEOUT_S" "${PODMAN[@]}" wait "${PROJECT}_gcs_1" 2>&1) ||
        rc="no exit status (podman wait: ${rc:-timed out after $TIMEOUT_S s})"
    local service
    for service in gcs sitl; do  # both logs beside the run folder
        "${PODMAN[@]}" logs "${PROJECT}_${service}_1" 2>&1 |
            "${SUDO[@]}" tee "$RUNS/$service.log" >/dev/null || true
    done
    tail -n 4 "$RUNS/gcs.log" >&2
    [[ $rc == 0 ]] || die "the gcs container ended with $rc: see $RUNS/gcs.log and $RUNS/sitl.log"
    # The run folder, read back on the host through the image's own tools: every trial of
    # seeds.json logged once, in order, none aborted, and replay reproduces every update.
    "${PODMAN[@]}" run --rm --network none --volume "$RUNS:/runs:ro" "$IMAGE" python -c '
import json, sys
run = "/runs/demo"
n = json.load(open(run + "/seeds.json"))["trials"]
recs = [json.loads(line) for line in open(run + "/trials.jsonl")]
trials = [r["trial"] for r in recs]
if trials != list(range(n)) or any(r["report"]["aborted"] for r in recs):
    sys.exit(f"{run}/trials.jsonl: trials {trials}, expected 0..{n - 1} none aborted")
print(f"run-containers: {run}/trials.jsonl: {n} trials, none aborted", file=sys.stderr)
' || die "the run folder $RUNS/demo is not complete"
    "${PODMAN[@]}" run --rm --network none --volume "$RUNS:/runs:ro" "$IMAGE" \
        ferry-gcs replay /runs/demo --no-plots >/dev/null || die "ferry-gcs replay $RUNS/demo failed"
    say "replay reproduces every logged update; run folder on the host: $RUNS/demo"
}

t0=$(clock)
case ${1:-all} in
    setup) setup ;;
    base) setup; base ;;
    image) setup; base; image ;;
    fly) setup; fly ;;
    all) setup; base; t1=$(clock); image; t2=$(clock); fly; t3=$(clock)
         say "ok: setup+base $((t1 - t0)) s, image $((t2 - t1)) s, flight and checks $((t3 - t2)) s" ;;
    *) die "usage: $0 [all|setup|base|image|fly]" ;;
esac
