#!/usr/bin/env bash
# The CasADi peer of issue 7, end to end: export our instances and solutions, set up the peer's
# virtual environment (idempotent), solve every instance with CasADi, check and time it.
#
#   bash benches/peer/run.sh            # decomposed and full OCPs: all Table-3 cases, both
#                                       # formulations, k = 10, 20
#   bash benches/peer/run.sh "k=10"     # a filter on the run names
#                                       # ("decomposed one obstacle Direct k=20", "full no obstacle")
#
# Exit code non-zero when any check fails (compare.py).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="$root/target/peer"
venv="$here/.venv"

machine() {
    echo "date $(date -u +%Y-%m-%dT%H:%M:%SZ), nproc $(nproc), $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //'), load average $(cut -d' ' -f1-3 /proc/loadavg)"
}
echo "== machine: $(machine)"
echo "== 1/3 export instances (cargo bench -p nmpc-benches --bench peer_instances)"
rm -rf "$out"
mkdir -p "$out"
(cd "$root" && PEER_OUT="$out" cargo bench -p nmpc-benches --bench peer_instances -- "$@") | tee "$out/rust.md"

echo "== 2/3 virtual environment $venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
# Installs only when the pinned requirements changed since the last install.
stamp="$venv/.requirements.installed"
if ! cmp -s "$here/requirements.txt" "$stamp"; then
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
    cp "$here/requirements.txt" "$stamp"
fi

echo "== 3/3 compare (CasADi peer vs ours)"
"$venv/bin/python" "$here/compare.py" --dir "$out" --out "$out/table.md" --json "$out/peer.json"
echo "== done: $(machine)"
