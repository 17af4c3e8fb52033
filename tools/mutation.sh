#!/usr/bin/env bash
# Mutation testing (mutmut 3, configured in pyproject.toml [tool.mutmut]) of the core's
# critical modules: eq. 25's COT (library and stream), the UVG law, the impact map
# (BipedModel.heelstrike), the leg relabelling, the hybrid guards and the recorder's
# write path (BagWriter, Recorder.on_message, qos_dict). On demand, not in
# CI: a full run takes a while on two cores; run one module at a time if it is too slow.
#
#   tools/mutation.sh                 # every module
#   tools/mutation.sh cot events      # some of: cot cot_stream uvg impact relabel events
#                                     #   recorder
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
    # the recorder's write path (several globs, space-separated)
    [recorder]='uvg_ros.ros.bag.writer.xǁBagWriterǁ* uvg_ros.ros.nodes.recorder.xǁRecorderǁon_message__mutmut_* uvg_ros.ros.nodes.recorder.x_qos_dict__mutmut_* uvg_ros.ros.nodes.recorder.x__ns__mutmut_*'
)
ORDER=(cot cot_stream uvg impact relabel events recorder)
modules=("$@")
[ ${#modules[@]} -gt 0 ] || modules=("${ORDER[@]}")
for m in "${modules[@]}"; do
    [ -n "${GLOB[$m]:-}" ] || { echo "mutation.sh: unknown module '$m' (one of: ${ORDER[*]})" >&2; exit 2; }
done

# The mutated copy must be what the tests import (not this tree nor the venv's install),
# and generated C for mutated expressions goes to a cache of its own. mutants/ must exist
# before mutmut starts: Python drops a PYTHONPATH entry that is not a directory at start-up
# for the whole process, and mutmut runs the tests in its own process, so on a first run
# (no mutants/ yet) they imported this tree and no test reached a mutant.
mkdir -p "$root/mutants"
export PYTHONPATH=$root/mutants
export UVG_ROS_CACHE=${UVG_ROS_CACHE:-$HOME/.cache/uvg_ros}/mutation

globs=()
for m in "${modules[@]}"; do read -ra more <<< "${GLOB[$m]}"; globs+=("${more[@]}"); done
echo "mutmut run ${globs[*]}"
nice -n 10 "$mutmut" run --max-children 2 "${globs[@]}"

# killed/total per module from mutmut's own verdicts (a timeout is a hung mutant: killed;
# "not checked" ones were not run yet)
verdicts=$(mktemp)
trap 'rm -f "$verdicts"' EXIT
"$mutmut" results --all true > "$verdicts" 2>/dev/null
patterns=()
for m in "${modules[@]}"; do patterns+=("$m=${GLOB[$m]}"); done
"$root/.venv/bin/python" - "$verdicts" "${patterns[@]}" <<'PY'
import fnmatch
import sys

globs = {m: pattern.split() for m, _, pattern in (arg.partition("=") for arg in sys.argv[2:])}
counts = {m: {"killed": 0, "run": 0, "pending": 0} for m in globs}
with open(sys.argv[1], encoding="utf-8") as verdicts:
    for line in verdicts:
        name, _, status = line.strip().rpartition(": ")
        for m, patterns in globs.items():
            if any(fnmatch.fnmatchcase(name, pattern) for pattern in patterns):
                if status == "not checked":
                    counts[m]["pending"] += 1
                    continue
                counts[m]["run"] += 1
                counts[m]["killed"] += status in ("killed", "timeout")
for m, c in counts.items():
    share = 100 * c["killed"] / c["run"] if c["run"] else float("nan")
    print(f"{m:11s} {c['killed']:4d}/{c['run']:<4d} killed ({share:.1f} %)"
          + (f", {c['pending']} not run" if c["pending"] else ""))
PY
