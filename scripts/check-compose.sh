#!/usr/bin/env bash
# Checks docker-compose.yml with the Compose CLI's `config -q`, which parses and validates the
# file without a Docker engine. Uses `docker compose` (v2) or `docker-compose` when either is
# installed; otherwise installs Debian's `docker-compose` package (Compose 1.29, which reads
# the Compose Specification) with apt-get.
set -euo pipefail
cd "$(dirname "$0")/.."

if docker compose version >/dev/null 2>&1; then
    compose=(docker compose)
elif command -v docker-compose >/dev/null 2>&1; then
    compose=(docker-compose)
else
    if ! command -v apt-get >/dev/null 2>&1 || [ "$(id -u)" != 0 ]; then
        echo "error: no Compose CLI, and no apt-get as root to install Debian's docker-compose" >&2
        exit 1
    fi
    echo "installing the Compose CLI: Debian package docker-compose" >&2
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends docker-compose >/dev/null
    compose=(docker-compose)
fi

"${compose[@]}" version | sed -n 1p  # sed reads it all: head could SIGPIPE it
"${compose[@]}" -f docker-compose.yml config -q
# The cluster profile's services too (PostgreSQL, MinIO, one API, two workers).
"${compose[@]}" -f docker-compose.yml --profile cluster config -q
services=$("${compose[@]}" -f docker-compose.yml --profile cluster config --services | sort | tr '\n' ' ')
for wanted in jetsph jetsph-api jetsph-worker-1 jetsph-worker-2 minio postgres; do
    case " $services " in
    *" $wanted "*) ;;
    *) echo "error: the cluster profile has no service $wanted (it has: $services)" >&2; exit 1 ;;
    esac
done
echo "docker-compose.yml: valid (default service, and the cluster profile: $services)"
