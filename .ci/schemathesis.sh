#!/usr/bin/env bash
# Property-based API test: starts `spall serve` on a loopback port with the default model and an admin token, then
# runs schemathesis against openapi.yaml and the running server. Fails on any 5xx, undocumented status code, wrong
# content type or response that does not fit its schema. Bounded: examples per operation and a time budget.
#
# Settings (environment): SPALL_BIN (a built binary; default: cargo build --release), SPALL_SCHEMATHESIS_MODEL (the
# default model; default models/default.spall), SCHEMATHESIS_VENV (default target/schemathesis-venv),
# SCHEMATHESIS_MAX_EXAMPLES (default 30), SCHEMATHESIS_MAX_TIME_S (default 120).
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"

model="${SPALL_SCHEMATHESIS_MODEL:-models/default.spall}"
if [ ! -f "$model" ]; then
  echo "schemathesis.sh: no default model at $model (set SPALL_SCHEMATHESIS_MODEL to a .spall file)" >&2
  exit 1
fi

if [ -n "${SPALL_BIN:-}" ]; then
  bin="$SPALL_BIN"
else
  echo "== cargo build --release (spall)"
  cargo build --release --locked --bin spall
  bin="target/release/spall"
fi

venv="${SCHEMATHESIS_VENV:-$root/target/schemathesis-venv}"
if ! "$venv/bin/schemathesis" --version 2>/dev/null | grep -q '4\.32\.5'; then
  echo "== installing schemathesis 4.32.5 into $venv"
  python3 -m venv --clear "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check 'schemathesis==4.32.5'
fi

token="schemathesis-$(od -An -N8 -tx8 /dev/urandom | tr -d ' \n')"
# Small limits keep generated bodies cheap; one job at a time and a short queue bound the background work that
# generated training-set and commission requests start.
. .ci/serve.sh
SPALL_ADMIN_TOKEN="$token" start_service schemathesis.sh "$bin" "$model" --max-running-jobs 1 --max-queued-jobs 4

# A seeded machine with a healthy recording, so the machine routes (the ids in openapi.yaml's examples) are really
# exercised - upload checks, promotion, commission - and not only refused as unknown.
echo "== seeding machine cwru-de with tests/fixtures/cwru/normal_0_97.mat (first half)"
python3 - "$base" "$token" "$root/tests/fixtures/cwru/normal_0_97.mat" <<'PY'
import json, sys, urllib.request
base, token, healthy = sys.argv[1:4]
def put(path, body, content_type):
    request = urllib.request.Request(base + path, data=body, method="PUT")
    request.add_header("Authorization", "Bearer " + token)
    request.add_header("Content-Type", content_type)
    with urllib.request.urlopen(request, timeout=60) as response:
        assert response.status in (200, 201), response.status
machine = {"id": "cwru-de", "bearing": "6205-cwru-de", "speeds_rpm": [1797, 1772, 1750, 1730], "sample_rate_hz": 12000}
put("/v1/admin/machines/cwru-de", json.dumps(machine).encode(), "application/json")
with open(healthy, "rb") as f:
    put("/v1/admin/machines/cwru-de/recordings/first-half?sample_rate_hz=48000&channel=X097_DE_time&end_s=2",
        f.read(), "application/octet-stream")
PY

echo "== schemathesis"
status=0
# From the scratch folder, so schemathesis's own cache folder never lands in the checkout. One worker: hypothesis
# parses Python source (ast.parse) while it generates, and CPython 3.11's AST constructor keeps its recursion
# counter in state the threads share (python/cpython#106905), so two worker threads can fail a run with
# "SystemError: AST constructor recursion depth mismatch", a tool error that says nothing about the service.
(cd "$work" && "$venv/bin/schemathesis" run "$root/openapi.yaml" \
  --url "$base" \
  --checks not_a_server_error,status_code_conformance,content_type_conformance,response_schema_conformance \
  --header "Authorization: Bearer $token" \
  --max-examples "${SCHEMATHESIS_MAX_EXAMPLES:-30}" \
  --max-time "${SCHEMATHESIS_MAX_TIME_S:-120}" \
  --request-timeout 20 \
  --workers 1 \
  --seed 1 \
  --no-color \
  --output-truncate true \
  --continue-on-failure) || status=$?

if [ "$status" -ne 0 ]; then
  echo "schemathesis.sh: failures (exit $status); last server log lines:" >&2
  tail -n 40 "$work/server.log" >&2
fi
exit "$status"
