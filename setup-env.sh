#!/usr/bin/env bash
# Creates .venv from the repository's files (idempotent). Sourced by run.sh and test.sh.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$here/.venv"
stamp="$venv/.installed"
want="$(cat "$here/pyproject.toml" "$here/requirements.lock" | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    echo "swingstrike: setting up $venv (pinned by requirements.lock) ..."
    python3 -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -c "$here/requirements.lock" -e "$here[dev]"
    # compile once now, so the first start of each process does not pay for it
    "$venv/bin/python" -m compileall -q "$here/swingstrike" "$here/procs" "$here/tools" > /dev/null || true
    # compile the numba kernels (tracker, simulated arm and camera) into their cache (~15 s), so no
    # process pays for it
    "$venv/bin/python" -c "from swingstrike.vision.kernels import warm_up; warm_up()"
    "$venv/bin/python" -c "from swingstrike.arm.kernels import warm_up; warm_up()"
    "$venv/bin/python" -c "from swingstrike.sim.render_kernels import warm_up; warm_up()"
    echo "$want" > "$stamp"
fi
