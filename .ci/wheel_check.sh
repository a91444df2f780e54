#!/usr/bin/env bash
# CI: build the cpgquad wheel, install it in a fresh virtual environment outside the source tree,
# and check, from a working directory outside the source tree too, that what a user of the wheel
# needs works: gym.make("CPGQuad-v0") with the shipped gait tables and mappings, a whole episode,
# and a shipped policy (load_pretrained("trot")), all imported from that environment's site-packages.
#
#     .ci/wheel_check.sh [SOURCE_DIR]      # SOURCE_DIR: the project (default: this script's ..)
#
# PYTHON picks the interpreter that builds the wheel and makes the venv (default python3; from a
# venv, python -m venv makes one on its base interpreter, without the venv's packages).
# KEEP_WORK=1 keeps the temporary folder (the wheel, the venv, the logs). Exits non-zero, saying
# what failed, on any failure.
set -euo pipefail

SRC="$(cd "${1:-$(dirname "$0")/..}" && pwd)"
PYTHON="${PYTHON:-python3}"
TORCH_PIN="torch==2.13.0" # the CPU build these machines provide; before the wheel, or a CUDA build comes
WORK="$(mktemp -d "${TMPDIR:-/tmp}/cpgquad-wheel-check.XXXXXX")"
START=$SECONDS

fail() {
    echo "wheel check FAILED: $*" >&2
    exit 1
}
trap 'echo "wheel check FAILED (exit $?) at line $LINENO: $BASH_COMMAND" >&2' ERR
if [[ "${KEEP_WORK:-0}" == 1 ]]; then
    trap 'echo "wheel check: work folder kept at $WORK"' EXIT
else
    trap 'rm -rf "$WORK"' EXIT
fi
case "$WORK/" in "$SRC"/*) fail "the work folder $WORK is inside the source tree $SRC" ;; esac
[[ -f "$SRC/pyproject.toml" ]] || fail "$SRC has no pyproject.toml"

# 1. A copy of the source tree without build leftovers (a stale build/lib would go into the wheel)
# and without the environments and outputs that .gitignore leaves out.
echo "wheel check: building the wheel from $SRC"
"$PYTHON" - "$SRC" "$WORK/src" <<'EOF'
import shutil
import sys

ignored = (".git", ".venv", "venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
           ".ruff_cache", "runs", "results", ".whl", ".gl", "*.rrd", "*.mp4")
shutil.copytree(sys.argv[1], sys.argv[2], ignore=shutil.ignore_patterns(*ignored), symlinks=True)
EOF
"$PYTHON" -m pip wheel --quiet --no-deps -w "$WORK/dist" "$WORK/src" >"$WORK/build.log" 2>&1 ||
    { cat "$WORK/build.log" >&2; fail "pip wheel could not build the wheel (log above)"; }
shopt -s nullglob
wheels=("$WORK"/dist/cpgquad-*.whl)
shopt -u nullglob
((${#wheels[@]} == 1)) || fail "expected one cpgquad wheel in $WORK/dist, found: ${wheels[*]:-none}"
WHEEL="${wheels[0]}"
echo "wheel check: built $(basename "$WHEEL") ($((SECONDS - START)) s)"

# 2. The wheel holds every data file the packages read, and nothing from outside the packages.
"$PYTHON" -m zipfile -l "$WHEEL" >"$WORK/wheel_contents.txt"
"$PYTHON" - "$WHEEL" "$WORK/src" <<'EOF' || fail "the wheel's contents are incomplete (see above)"
import sys
import zipfile
from pathlib import Path

wheel, src = sys.argv[1], Path(sys.argv[2])
names = set(zipfile.ZipFile(wheel).namelist())
problems = []

def package_files(pattern):
    return {
        p.relative_to(src).as_posix()
        for p in src.glob(pattern)
        if p.is_file() and p.suffix != ".pyc"
        and not any(part == "__pycache__" or part.startswith(".") for part in p.relative_to(src).parts)
    }


# the data the packages read, then every file of the packages (modules and data alike)
for pattern in ("cpg_env/assets/*.xml", "cpg_env/configs/*.yaml", "agents/pretrained/**/*", "cpg_env/**/*", "agents/**/*"):
    expected = package_files(pattern)
    if not expected:
        problems.append(f"the source tree has no {pattern} (the check looks in the wrong place?)")
    missing = sorted(expected - names)
    if missing:
        problems.append(f"{pattern}: {len(missing)} of {len(expected)} files missing from the wheel: {missing}")
for required in ("cpg_env/configs/gaits.yaml", "cpg_env/configs/mapping.yaml", "agents/pretrained/trot/model.zip"):
    if required not in names:
        problems.append(f"{required} is not in the wheel")
tops = {name.split("/")[0] for name in names}
stray = sorted(top for top in tops if top not in ("cpg_env", "agents") and not top.endswith(".dist-info"))
if stray:
    problems.append(f"the wheel installs top-level entries outside the packages: {stray}")
for problem in problems:
    print(f"wheel check: {problem}", file=sys.stderr)
sys.exit(1 if problems else 0)
EOF
echo "wheel check: the wheel holds every file of cpg_env/ and agents/ (assets/*.xml, configs/*.yaml, pretrained/** among them)"

# 3. A clean venv outside the source tree: torch's CPU build first, then the wheel and its dependencies.
"$PYTHON" -m venv "$WORK/venv"
VPY="$WORK/venv/bin/python"
"$VPY" -m pip install --quiet "$TORCH_PIN" >"$WORK/install.log" 2>&1 ||
    { cat "$WORK/install.log" >&2; fail "could not install $TORCH_PIN into the clean venv"; }
"$VPY" -m pip install --quiet "$WHEEL" >>"$WORK/install.log" 2>&1 ||
    { cat "$WORK/install.log" >&2; fail "could not install $(basename "$WHEEL") into the clean venv"; }
echo "wheel check: installed into a clean venv ($((SECONDS - START)) s)"

# 4. Use it from a folder outside the source tree, in isolated mode (no PYTHONPATH, no user site,
# neither the working directory nor the script's folder on sys.path).
mkdir "$WORK/elsewhere"
cat >"$WORK/use_installed.py" <<'EOF'
import sys
import sysconfig
from pathlib import Path

src = Path(sys.argv[1]).resolve()
site = Path(sysconfig.get_paths()["purelib"]).resolve()


def check(ok: bool, message: str) -> None:
    if not ok:
        print(f"wheel check: {message}", file=sys.stderr)
        sys.exit(1)


import agents  # noqa: E402
import cpg_env  # noqa: E402
from cpg_env.gaits import GAITS_FILE  # noqa: E402
from cpg_env.mapping import MAPPING_FILE  # noqa: E402

for what, file in (("cpg_env", cpg_env.__file__), ("agents", agents.__file__), ("the gait table", GAITS_FILE),
                   ("the mapping file", MAPPING_FILE)):
    path = Path(file).resolve()
    check(path.is_relative_to(site), f"{what} comes from {path}, not from the clean venv's {site}")
    check(not path.is_relative_to(src), f"{what} comes from the source tree: {path}")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

env = gym.make("CPGQuad-v0")
obs, info = env.reset(seed=0)
zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
steps, terminated, truncated = 0, False, False
while not (terminated or truncated):
    obs, reward, terminated, truncated, info = env.step(zero)
    steps += 1
    check(np.all(np.isfinite(obs)) and np.isfinite(reward), f"non-finite observation or reward at step {steps}")
env.close()
print(f"wheel check: gym.make('CPGQuad-v0'): one episode with zero actions, {steps} steps "
      f"({'terminated' if terminated else 'truncated'})")

from agents.pretrained import load_pretrained  # noqa: E402

agent = load_pretrained("trot")
env = agent.make_env()
obs, info = env.reset(seed=0)
action, _ = agent.predict(obs, deterministic=True)
check(env.action_space.contains(np.asarray(action, dtype=env.action_space.dtype)), f"predict gave {action!r}")
total = 0.0
for step in range(1, 201):
    obs, reward, terminated, truncated, info = env.step(action)
    total += float(reward)
    check(np.all(np.isfinite(obs)) and np.isfinite(reward), f"non-finite observation or reward at step {step}")
    if terminated or truncated:
        break
    action, _ = agent.predict(obs, deterministic=True)
env.close()
print(f"wheel check: load_pretrained('trot'): {step} steps, return {total:.2f}")
EOF
(cd "$WORK/elsewhere" && "$VPY" -I "$WORK/use_installed.py" "$SRC") ||
    fail "the installed wheel does not work from outside the source tree (see above)"
echo "wheel check: passed ($((SECONDS - START)) s)"
