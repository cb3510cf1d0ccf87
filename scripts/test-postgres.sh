#!/usr/bin/env bash
# A throwaway PostgreSQL for the tests, from Debian's packages (postgresql-15 or any version
# under /usr/lib/postgresql): no service, no port, nothing outside DIR.
#
#   scripts/test-postgres.sh start DIR [WATCH_PID]   prints the server's URL
#   scripts/test-postgres.sh stop DIR
#
# `start` makes a cluster in DIR (trust authentication, fsync off: it is thrown away), starts it
# listening only on a Unix socket in DIR, and prints `postgres://USER@localhost/postgres?host=DIR`.
# With WATCH_PID it also leaves a watchdog that stops the server once that process has exited,
# so a test binary that dies cannot leave a server behind. As root (CI, containers) the server
# runs as the `postgres` user, since PostgreSQL refuses to run as root. If no PostgreSQL is
# installed and apt-get is at hand as root, it installs Debian's `postgresql` package first.
set -euo pipefail

command=${1:?usage: test-postgres.sh start|stop DIR [WATCH_PID]}
dir=${2:?usage: test-postgres.sh start|stop DIR [WATCH_PID]}
watch=${3:-}

find_bin() {
    local found
    found=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1 || true)
    if [ -z "$found" ] && command -v pg_ctl >/dev/null 2>&1; then
        found=$(dirname "$(command -v pg_ctl)")
    fi
    echo "$found"
}

bin=$(find_bin)
if [ -z "$bin" ] && [ "$command" = start ]; then
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
        echo "installing PostgreSQL: Debian package postgresql" >&2
        apt-get update -qq >&2
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends postgresql >&2
        bin=$(find_bin)
    fi
fi
if [ -z "$bin" ]; then
    echo "error: no PostgreSQL server binaries (install Debian's postgresql package)" >&2
    exit 1
fi

if [ "$(id -u)" = 0 ]; then
    user=postgres
    as_user() { runuser -u postgres -- "$@"; }
else
    user=$(id -un)
    as_user() { "$@"; }
fi

case "$command" in
start)
    mkdir -p "$dir"
    dir=$(cd "$dir" && pwd)
    [ "$(id -u)" = 0 ] && chown postgres "$dir"
    as_user "$bin/initdb" -D "$dir/data" -U "$user" --auth=trust --encoding=UTF8 \
        --no-sync >"$dir/initdb.log" 2>&1 || { cat "$dir/initdb.log" >&2; exit 1; }
    as_user "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 \
        -o "-c listen_addresses='' -c unix_socket_directories='$dir' -c fsync=off \
            -c synchronous_commit=off -c full_page_writes=off -c max_connections=200" \
        start >/dev/null 2>&1 || { cat "$dir/server.log" >&2; exit 1; }
    if [ -n "$watch" ]; then
        # The watchdog: detached, with no terminal or pipe of the caller's held open.
        setsid bash -c "while kill -0 $watch 2>/dev/null; do sleep 1; done; \
            $(declare -f as_user); as_user '$bin/pg_ctl' -D '$dir/data' -m immediate stop" \
            </dev/null >/dev/null 2>&1 &
    fi
    echo "postgres://$user@localhost/postgres?host=$dir"
    ;;
stop)
    as_user "$bin/pg_ctl" -D "$dir/data" -m fast stop >/dev/null 2>&1 || true
    ;;
*)
    echo "usage: test-postgres.sh start|stop DIR [WATCH_PID]" >&2
    exit 2
    ;;
esac
