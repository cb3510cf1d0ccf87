#!/usr/bin/env bash
# The OpenAPI contract against a live server: schemathesis (from PyPI, installed here into a
# cached virtual environment when missing) generates requests from api/openapi.yaml, sends
# them to a real `jetsph serve` with a real token, and checks that no answer is a 5xx and that
# every answer (status, content type, headers, body) matches the spec, that routes refuse
# requests without the token, and that what was created can be read and what was deleted is
# gone. Bounded to a few minutes (SCHEMATHESIS_SECONDS, default 150, for the fuzzing phase).
# `scripts/check-api.sh install` installs schemathesis and stops there.
set -euo pipefail
cd "$(dirname "$0")/.."

VERSION=4.32.5
CACHE="${XDG_CACHE_HOME:-$HOME/.cache}/jetsph"
VENV="$CACHE/schemathesis-$VERSION"
# Run through the venv's interpreter (`python -m schemathesis.cli`), not the generated entry
# script, whose first line pins the folder the venv was made in.
if ! "$VENV/bin/python" -c "import schemathesis" 2>/dev/null; then
    echo "installing schemathesis $VERSION into $VENV"
    mkdir -p "$CACHE"
    rm -rf "$VENV"
    python3 -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "schemathesis==$VERSION"
fi
# `check-api.sh install` only installs (CI does it while the tests build).
if [ "${1:-}" = install ]; then
    exit 0
fi

# The binary `cargo test` builds (the test profile, with the features the tests unify), so
# that after the README's test command nothing is compiled again.
cargo test --workspace --locked --no-run
BIN=${CARGO_TARGET_DIR:-target}/debug/jetsph

DATA="$(mktemp -d)"
SERVER_PID=""
cleanup() {
    if [ -n "$SERVER_PID" ]; then
        kill "$SERVER_PID" 2>/dev/null || true
        wait "$SERVER_PID" 2>/dev/null || true
    fi
    rm -rf "$DATA"
}
trap cleanup EXIT

# A closed server (a token exists) whose jobs stay small: schemathesis queues whatever the
# spec allows, and the two CI cores also run it.
TOKEN="$("$BIN" token create --name schemathesis --scopes admin --data-dir "$DATA")"
env -u JETSPH_LOG "$BIN" serve --bind 127.0.0.1:0 --data-dir "$DATA" --workers 1 \
    --threads-per-job 1 --max-wall-seconds 2 --max-particles 20000 --max-queued-jobs 1000 \
    --min-free-bytes 0 --log warn >"$DATA/stdout" 2>"$DATA/server.log" &
SERVER_PID=$!
BASE=""
for _ in $(seq 1 300); do
    BASE="$(sed -n 's/^jetsph listening on \(http:[^ ]*\)$/\1/p' "$DATA/stdout")"
    [ -n "$BASE" ] && break
    if ! kill -0 "$SERVER_PID" 2>/dev/null; then
        cat "$DATA/server.log"
        echo "check-api: the server did not start" >&2
        exit 1
    fi
    sleep 0.1
done
if [ -z "$BASE" ]; then
    echo "check-api: the server did not say where it listens" >&2
    exit 1
fi
echo "check-api: schemathesis against $BASE"

status=0
# One schemathesis worker: with two, its coverage phase failed once inside Hypothesis itself
# (a FlakyFailure from a shared source cache, not from the server).
timeout 600 "$VENV/bin/python" -m schemathesis.cli --no-color run api/openapi.yaml \
    --url "$BASE" \
    --header "Authorization: Bearer $TOKEN" \
    --checks all \
    --exclude-checks positive_data_acceptance \
    --phases examples,coverage,fuzzing \
    --max-examples 25 \
    --max-time "${SCHEMATHESIS_SECONDS:-150}" \
    --request-timeout 30 \
    --seed 20260101 \
    --workers 1 \
    --suppress-health-check all \
    --generation-database none \
    --report junit --report-dir "$DATA/report" || status=$?
if grep -q "panicked" "$DATA/server.log"; then
    echo "check-api: the server panicked:" >&2
    grep -B2 -A5 "panicked" "$DATA/server.log" >&2
    status=1
fi
exit "$status"
