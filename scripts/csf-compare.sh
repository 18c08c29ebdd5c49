#!/usr/bin/env bash
# Compare `orchard ground` with the authors' CSF (PyPI package cloth-simulation-filter) on one
# cloud, with the same parameters. Sets up a Python virtual environment on first use.
#
# usage: scripts/csf-compare.sh CLOUD.las [--unit-m U] [--resolution M] [--rigidness N]
#            [--class-threshold M] [--iterations N] [--no-slope-smooth] [--refine-threshold M]
#            [--truth-in-input | --truth-labels labels.bin] [--diagnose] [--repeat N] [--json F]
#   --truth-in-input: the cloud's classification is the truth (2 = ground); both are scored.
#   --truth-labels FILE: labels.bin of `orchard synth` is the truth; both are scored.
#   --refine-threshold M: orchard's ground refinement (0 = off, the paper's CSF).
#   --diagnose: errors by truth class and by height above the cloth.
#   --repeat N: time the same job on both sides (read, filter, labels), best of N.
# See scripts/csf_compare.py for what is timed.
# env: CSF_VENV (default target/csf-venv), ORCHARD (default: build target/release/orchard)
set -euo pipefail
cd "$(dirname "$0")/.."
cloud=${1:?usage: scripts/csf-compare.sh CLOUD.las [options]}
shift
venv=${CSF_VENV:-target/csf-venv}
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet cloth-simulation-filter laspy numpy
fi
if [ -z "${ORCHARD:-}" ]; then
    cargo build --release --quiet
    ORCHARD=target/release/orchard
fi
# The package prints its progress on stdout, one "[0] ..." line at a time.
"$venv/bin/python" scripts/csf_compare.py --cloud "$cloud" --orchard "$ORCHARD" "$@" 2>&1 \
    | grep -v '^\['
