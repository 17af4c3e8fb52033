#!/usr/bin/env bash
# Mutation testing (mutmut 3, configured in pyproject.toml [tool.mutmut]) of the core's
# critical modules: eq. 25's COT (library and stream), the UVG law, the impact map
# (BipedModel.heelstrike), the leg relabelling and the hybrid guards. On demand, not in
# CI: a full run takes a while on two cores; run one module at a time if it is too slow.
#
#   tools/mutation.sh                 # every module
#   tools/mutation.sh cot events      # some of: cot cot_stream uvg impact relabel events
#
# Prints killed/total per module; survivors are listed by `mutmut results`, shown with
# `mutmut show NAME`. The equivalent ones are explained in tools/MUTATION.md.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
mutmut=$root/.venv/bin/mutmut
[ -x "$mutmut" ] || { echo "mutation.sh: $mutmut not found (install requirements.txt)" >&2; exit 2; }

declare -A GLOB=(
    [cot]='uvg_ros.metrics.cot.*'
    [cot_stream]='uvg_ros.metrics.cot_stream.*'
    [uvg]='uvg_ros.control.uvg.*'
    [impact]='uvg_ros.model.equations.xǁBipedModelǁheelstrike__mutmut_*'
    [relabel]='uvg_ros.model.relabel.*'
    [events]='uvg_ros.sim.events.*'
)
ORDER=(cot cot_stream uvg impact relabel events)
modules=("$@")
[ ${#modules[@]} -gt 0 ] || modules=("${ORDER[@]}")
for m in "${modules[@]}"; do
    [ -n "${GLOB[$m]:-}" ] || { echo "mutation.sh: unknown module '$m' (one of: ${ORDER[*]})" >&2; exit 2; }
done

# The mutated copy must be what the tests import (not this tree nor the venv's install),
# and generated C for mutated expressions goes to a cache of its own.
export PYTHONPATH=$root/mutants
export UVG_ROS_CACHE=${UVG_ROS_CACHE:-$HOME/.cache/uvg_ros}/mutation

globs=()
for m in "${modules[@]}"; do globs+=("${GLOB[$m]}"); done
echo "mutmut run ${globs[*]}"
nice -n 10 "$mutmut" run --max-children 2 "${globs[@]}"

# killed/total per module from mutmut's own verdicts
"$mutmut" results --all true 2>/dev/null | "$root/.venv/bin/python" -c '
import fnmatch, sys
globs = dict(arg.split("=", 1) for arg in sys.argv[1:])
counts = {m: [0, 0] for m in globs}
for line in sys.stdin:
    name, _, status = line.strip().rpartition(": ")
    for m, pattern in globs.items():
        if fnmatch.fnmatchcase(name, pattern):
            counts[m][1] += 1
            counts[m][0] += status in ("killed", "timeout")
for m, (killed, total) in counts.items():
    if total:
        print(f"{m:12s} {killed:4d}/{total:<4d} killed ({100 * killed / total:.1f} %)")
' $(for m in "${modules[@]}"; do printf '%s=%s ' "$m" "${GLOB[$m]}"; done)
