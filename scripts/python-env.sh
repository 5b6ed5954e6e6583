#!/usr/bin/env bash
# Creates the Python virtual environment the end-to-end tests use (real pymavlink, MAVSDK,
# MAVProxy and eclipse-zenoh clients) and installs the pinned requirements into it.
# Idempotent: an existing venv is reused and only refreshed when the requirements changed.
#
#   scripts/python-env.sh            # creates/updates ./.venv
#   VENV=/some/dir scripts/python-env.sh
#
# Prints the venv path on its last line.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${VENV:-$root/.venv}"
req="$root/tests/python/requirements.txt"
python="${PYTHON:-python3}"

if [[ ! -x "$venv/bin/python" ]]; then
    echo "creating venv at $venv" >&2
    "$python" -m venv "$venv"
fi

stamp="$venv/.requirements.sha256"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [[ ! -f "$stamp" ]] || [[ "$(cat "$stamp")" != "$want" ]]; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip >&2
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2
    echo "$want" >"$stamp"
fi
echo "$venv"
