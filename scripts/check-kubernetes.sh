#!/usr/bin/env bash
# Checks the Kubernetes manifests under deploy/kubernetes against the API's schemas, offline:
# kubernetes-validate (PyPI) bundles the OpenAPI schemas of each Kubernetes release, so no
# cluster and no download of schemas is needed. --strict refuses unknown fields (a misspelt
# key is an error, not silently ignored). Installs it on first use into a virtual environment
# under target/test-tools.
set -euo pipefail
cd "$(dirname "$0")/.."
tools=${JETSPH_TEST_TOOLS:-$(pwd)/target/test-tools}
venv=$tools/k8s-venv
version=1.37.0
if [ ! -x "$venv/bin/kubernetes-validate" ]; then
    mkdir -p "$tools"
    echo "installing kubernetes-validate==$version from PyPI into $venv" >&2
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check "kubernetes-validate==$version"
fi
# The oldest Kubernetes still widely run, and the newest the validator knows.
for k8s in 1.30.0 1.37.0; do
    "$venv/bin/kubernetes-validate" --strict --quiet -k "$k8s" deploy/kubernetes/*.yaml
done
echo "deploy/kubernetes: valid for Kubernetes 1.30 and 1.37 ($(ls deploy/kubernetes/*.yaml | wc -l) files)"
