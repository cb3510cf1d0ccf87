#!/usr/bin/env bash
# A throwaway S3-compatible server for the tests: moto's standalone server (`moto_server`,
# from PyPI's moto[server]), installed on first use into a virtual environment under
# target/test-tools, listening on a free loopback port.
#
#   scripts/test-s3.sh install                    installs it (CI calls this up front)
#   scripts/test-s3.sh start DIR BUCKET [WATCH_PID]   prints the endpoint URL
#
# `start` creates BUCKET and, with WATCH_PID, leaves a watchdog that stops the server once that
# process has exited. moto speaks the S3 REST protocol over real HTTP (SigV4-signed requests,
# ListObjectsV2, multipart uploads, batch deletes); the tests talk to it only through the
# object_store crate, as they would to AWS or MinIO.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

tools=${JETSPH_TEST_TOOLS:-$root/target/test-tools}
venv=$tools/moto-venv
moto_version=5.2.5

install() {
    if [ -f "$venv/.installed-$moto_version" ]; then
        return
    fi
    mkdir -p "$tools"
    # Test binaries start at once: one installs, the others wait for it.
    exec 9>"$tools/moto.lock"
    flock 9
    if [ ! -f "$venv/.installed-$moto_version" ]; then
        echo "installing moto[server]==$moto_version from PyPI into $venv" >&2
        rm -rf "$venv"
        python3 -m venv "$venv" >&2
        "$venv/bin/pip" install --quiet --disable-pip-version-check \
            "moto[server]==$moto_version" >&2
        touch "$venv/.installed-$moto_version"
    fi
    flock -u 9
}

command=${1:?usage: test-s3.sh install|start DIR BUCKET [WATCH_PID]}
case "$command" in
install)
    install
    ;;
start)
    dir=${2:?DIR}
    bucket=${3:?BUCKET}
    watch=${4:-}
    install
    mkdir -p "$dir"
    port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
    setsid "$venv/bin/moto_server" -H 127.0.0.1 -p "$port" </dev/null >"$dir/moto.log" 2>&1 &
    pid=$!
    echo "$pid" >"$dir/moto.pid"
    url="http://127.0.0.1:$port"
    for _ in $(seq 1 100); do
        if curl -fsS -o /dev/null "$url/moto-api/" 2>/dev/null; then
            break
        fi
        if ! kill -0 "$pid" 2>/dev/null; then
            cat "$dir/moto.log" >&2
            exit 1
        fi
        sleep 0.1
    done
    curl -fsS -o /dev/null -X PUT "$url/$bucket" || { cat "$dir/moto.log" >&2; exit 1; }
    if [ -n "$watch" ]; then
        setsid bash -c "while kill -0 $watch 2>/dev/null; do sleep 1; done; kill $pid" \
            </dev/null >/dev/null 2>&1 &
    fi
    echo "$url"
    ;;
*)
    echo "usage: test-s3.sh install|start DIR BUCKET [WATCH_PID]" >&2
    exit 2
    ;;
esac
