#!/usr/bin/env bash
# CI: build the cpgquad wheel, install it in fresh virtual environments outside the source tree,
# and check, from a working directory outside the source tree too, that what a user of the wheel
# needs works. First the base install alone (no extras, no torch): gym.make("CPGQuad-v0"), a whole
# episode and a short benchmark, with the extras' packages absent and a figure and `import agents`
# naming their extras. Then cpgquad[all] (torch's CPU build first): the shipped gait tables,
# mappings and training config, and a shipped policy (load_pretrained("trot")), all imported from
# that environment's site-packages;
# then the commands a wheel user has instead of scripts/: a video (python -m cpg_env.viz.video), a tiny
# training run with TensorBoard logs (python -m agents.train), the console scripts cpgquad-video
# and cpgquad-train (their exit codes), and the cpgquad command (its subcommands, --version, and a
# tiny benchmark: 1 gait, 1 seed, 1 s episodes).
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
import configparser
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
for pattern in ("cpg_env/assets/*.xml", "cpg_env/configs/*.yaml", "agents/configs/*.yaml", "agents/pretrained/**/*",
                "cpg_env/**/*", "agents/**/*"):
    expected = package_files(pattern)
    if not expected:
        problems.append(f"the source tree has no {pattern} (the check looks in the wrong place?)")
    missing = sorted(expected - names)
    if missing:
        problems.append(f"{pattern}: {len(missing)} of {len(expected)} files missing from the wheel: {missing}")
for required in ("cpg_env/configs/gaits.yaml", "cpg_env/configs/mapping.yaml", "agents/configs/ppo_residual.yaml",
                 "agents/pretrained/trot/model.zip"):
    if required not in names:
        problems.append(f"{required} is not in the wheel")
# the console scripts (pyproject's [project.scripts])
entry_points = [name for name in names if name.endswith(".dist-info/entry_points.txt")]
if len(entry_points) != 1:
    problems.append(f"expected one .dist-info/entry_points.txt in the wheel, found {entry_points}")
else:
    parser = configparser.ConfigParser()
    parser.read_string(zipfile.ZipFile(wheel).read(entry_points[0]).decode())
    scripts = dict(parser["console_scripts"]) if parser.has_section("console_scripts") else {}
    for script, target in (("cpgquad-train", "agents.train:main"), ("cpgquad-video", "cpg_env.viz.video:main"),
                           ("cpgquad", "cpg_env.cli:main")):
        if scripts.get(script) != target:
            problems.append(f"{entry_points[0]}: console script {script} is {scripts.get(script)!r}, not {target!r}")
    # cpgquad's subcommands: cpg_env reaches the agents' commands through this group only
    commands = dict(parser["cpgquad.commands"]) if parser.has_section("cpgquad.commands") else {}
    missing_commands = sorted({"benchmark", "evaluate", "sweep", "train", "tune", "video"} - set(commands))
    if missing_commands:
        problems.append(f"{entry_points[0]}: the group cpgquad.commands lacks {missing_commands}")
tops = {name.split("/")[0] for name in names}
stray = sorted(top for top in tops if top not in ("cpg_env", "agents") and not top.endswith(".dist-info"))
if stray:
    problems.append(f"the wheel installs top-level entries outside the packages: {stray}")
for problem in problems:
    print(f"wheel check: {problem}", file=sys.stderr)
sys.exit(1 if problems else 0)
EOF
echo "wheel check: the wheel holds every file of cpg_env/ and agents/ (assets/*.xml, configs/*.yaml, pretrained/** among them), the console scripts cpgquad, cpgquad-train, cpgquad-video and cpgquad's commands"

mkdir "$WORK/elsewhere"

# 3. The base install: the wheel alone, no extras, in a clean venv (a small install: no torch). The
# env and a whole episode work there, the extras' packages are absent, and what needs one names it.
"$PYTHON" -m venv "$WORK/base-venv"
BPY="$WORK/base-venv/bin/python"
"$BPY" -m pip install --quiet "$WHEEL" >"$WORK/base-install.log" 2>&1 ||
    { cat "$WORK/base-install.log" >&2; fail "could not install $(basename "$WHEEL") (no extras) into a clean venv"; }
echo "wheel check: installed without extras into a clean venv ($((SECONDS - START)) s)"
cat >"$WORK/use_base.py" <<'EOF'
import importlib.util
import sys
import sysconfig
from pathlib import Path

site = Path(sysconfig.get_paths()["purelib"]).resolve()


def check(ok: bool, message: str) -> None:
    if not ok:
        print(f"wheel check (base install): {message}", file=sys.stderr)
        sys.exit(1)


# the extras' packages are not installed (so the run below shows the env needs none of them)
extras_packages = ("torch", "stable_baselines3", "tensorboard", "tqdm", "matplotlib", "imageio", "rerun", "tyro",
                   "ray", "rl_zoo3")
present = [name for name in extras_packages if importlib.util.find_spec(name) is not None]
check(not present, f"the base install brought packages of the extras: {present}")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import cpg_env  # noqa: E402

check(Path(cpg_env.__file__).resolve().is_relative_to(site), f"cpg_env comes from {cpg_env.__file__}")
env = gym.make("CPGQuad-v0")
obs, info = env.reset(seed=0)
zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
steps, terminated, truncated = 0, False, False
while not (terminated or truncated):
    obs, reward, terminated, truncated, info = env.step(zero)
    steps += 1
    check(np.all(np.isfinite(obs)) and np.isfinite(reward), f"non-finite observation or reward at step {steps}")
env.close()
check(truncated and steps == 1000, f"the episode ended after {steps} steps (terminated={terminated})")

from cpg_env.lab.baselines import CPGBaseline  # noqa: E402
from cpg_env.lab.benchmark import run_benchmark  # noqa: E402
from cpg_env.viz.plots import gait_diagram  # noqa: E402

result = run_benchmark([CPGBaseline()], ["trot"], [0], episode_s=2.0)
speed = result.rows[0]["mean_speed_m_s"]
check(speed > 0.1, f"the benchmark's trot went {speed} m/s")
try:
    gait_diagram({"cpg": result.episodes[("cpg", "trot")]}, "trot")
    check(False, "gait_diagram drew a figure without matplotlib")
except ModuleNotFoundError as error:
    check('pip install "cpgquad[viz]"' in str(error), f"a figure without matplotlib said: {error}")
try:
    import agents  # noqa: F401

    check(False, "import agents worked without torch")
except ModuleNotFoundError as error:
    check('pip install "cpgquad[rl]"' in str(error), f"import agents without torch said: {error}")
print(f"wheel check (base install): gym.make('CPGQuad-v0'): one episode with zero actions, {steps} steps; "
      f"the benchmark's trot {speed:.2f} m/s; a figure and import agents name their extras")
EOF
(cd "$WORK/elsewhere" && "$BPY" -I "$WORK/use_base.py") ||
    fail "the wheel without extras does not run the env from outside the source tree (see above)"
echo "wheel check: the base install runs the env ($((SECONDS - START)) s)"

# 4. A clean venv outside the source tree with every extra: torch's CPU build first, then
# cpgquad[all] from the wheel.
"$PYTHON" -m venv "$WORK/venv"
VPY="$WORK/venv/bin/python"
"$VPY" -m pip install --quiet "$TORCH_PIN" >"$WORK/install.log" 2>&1 ||
    { cat "$WORK/install.log" >&2; fail "could not install $TORCH_PIN into the clean venv"; }
"$VPY" -m pip install --quiet "$WHEEL[all]" >>"$WORK/install.log" 2>&1 ||
    { cat "$WORK/install.log" >&2; fail "could not install $(basename "$WHEEL")[all] into the clean venv"; }
echo "wheel check: installed with [all] into a clean venv ($((SECONDS - START)) s)"

# 5. Use it from a folder outside the source tree, in isolated mode (no PYTHONPATH, no user site,
# neither the working directory nor the script's folder on sys.path).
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
from agents.config import DEFAULT_CONFIG, resolve_config  # noqa: E402
from cpg_env.core.gaits import GAITS_FILE  # noqa: E402
from cpg_env.core.mapping import MAPPING_FILE  # noqa: E402

for what, file in (("cpg_env", cpg_env.__file__), ("agents", agents.__file__), ("the gait table", GAITS_FILE),
                   ("the mapping file", MAPPING_FILE), ("the training config", DEFAULT_CONFIG)):
    path = Path(file).resolve()
    check(path.is_relative_to(site), f"{what} comes from {path}, not from the clean venv's {site}")
    check(not path.is_relative_to(src), f"{what} comes from the source tree: {path}")
check(resolve_config(DEFAULT_CONFIG, gait="trot").env.gait == "trot", f"{DEFAULT_CONFIG} did not resolve for trot")

import numpy as np  # noqa: E402

# (a whole zero-action episode is the base venv's check above; this venv adds the agents)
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
echo "wheel check: the library works from the clean venv ($((SECONDS - START)) s)"

# 6. The commands that stand in for scripts/ (not in the wheel), run from outside the tree: a short
# CPG video with its footfall diagram, and a tiny training run (1 s episodes, 64-step rollouts, 256
# env steps) whose TensorBoard events and progress.csv must hold the reward terms and the gait verdict.
(cd "$WORK/elsewhere" && "$VPY" -I -m cpg_env.viz.video --gaits trot --episode-s 1 --width 96 --height 72 \
    --out "$WORK/elsewhere/videos") >"$WORK/video.log" 2>&1 ||
    { cat "$WORK/video.log" >&2; fail "python -m cpg_env.viz.video failed (log above)"; }
[[ -s "$WORK/elsewhere/videos/video_trot.mp4" ]] ||
    { cat "$WORK/video.log" >&2; fail "python -m cpg_env.viz.video wrote no (or an empty) videos/video_trot.mp4"; }
echo "wheel check: python -m cpg_env.viz.video: video_trot.mp4, $(wc -c <"$WORK/elsewhere/videos/video_trot.mp4") bytes ($((SECONDS - START)) s)"

cat >"$WORK/tiny.yaml" <<'EOF'
defaults:
  env: {n_envs: 1, vec_env: dummy, time_limit_s: 1.0}
  ppo: {n_steps: 64, batch_size: 64, n_epochs: 1}
  train: {total_timesteps: 128, checkpoint_every_steps: 256, log_every_steps: 64, progress_bar: false, tensorboard: true}
EOF
(cd "$WORK/elsewhere" && "$VPY" -I -m agents.train --config "$WORK/tiny.yaml" --gait trot --total-timesteps 256 \
    --n-envs 1 --run-root "$WORK/elsewhere/runs") >"$WORK/train.log" 2>&1 ||
    { cat "$WORK/train.log" >&2; fail "python -m agents.train failed (log above)"; }
"$VPY" -I - "$WORK/elsewhere/runs" <<'EOF' || { cat "$WORK/train.log" >&2; fail "the tiny training run is incomplete (see above)"; }
import csv
import sys
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

runs = sorted(Path(sys.argv[1]).iterdir())
problems = [] if len(runs) == 1 else [f"expected one run folder in {sys.argv[1]}, found {[r.name for r in runs]}"]
keys = ("reward/forward", "rollout/entrained_rate")
for run in runs:
    checkpoints = sorted(p.name for p in (run / "checkpoints").glob("step_*") if (p / "model.zip").is_file())
    if "step_000000256" not in checkpoints:
        problems.append(f"{run.name}: no checkpoints/step_000000256/model.zip (checkpoints: {checkpoints})")
    events = sorted((run / "tensorboard").glob("events.out.tfevents.*"))
    if not events:
        problems.append(f"{run.name}: no TensorBoard event file in tensorboard/")
    scalars = set()
    for event in events:
        accumulator = EventAccumulator(str(event))
        accumulator.Reload()
        scalars |= set(accumulator.Tags()["scalars"])
    with open(run / "progress.csv", newline="") as file:
        columns = next(csv.reader(file), [])
    for key in keys:
        if key not in scalars:
            problems.append(f"{run.name}: TensorBoard has no {key} (it has {sorted(scalars)})")
        if key not in columns:
            problems.append(f"{run.name}: progress.csv has no {key} column")
    if not problems:
        print(f"wheel check: python -m agents.train: {run.name}: {', '.join(checkpoints)}; "
              f"TensorBoard and progress.csv have {', '.join(keys)}")
for problem in problems:
    print(f"wheel check: {problem}", file=sys.stderr)
sys.exit(1 if problems else 0)
EOF

# the console scripts are installed and pass main()'s exit code on (2: a usage or config error)
for script in cpgquad-video cpgquad-train; do
    [[ -x "$WORK/venv/bin/$script" ]] || fail "the wheel installed no $script into $WORK/venv/bin"
done
rc=0
(cd "$WORK/elsewhere" && "$WORK/venv/bin/cpgquad-video" --gaits no_such_gait) >"$WORK/scripts.log" 2>&1 || rc=$?
((rc == 2)) || { cat "$WORK/scripts.log" >&2; fail "cpgquad-video --gaits no_such_gait exited $rc, not 2"; }
rc=0
(cd "$WORK/elsewhere" && "$WORK/venv/bin/cpgquad-train" --config no_such.yaml) >"$WORK/scripts.log" 2>&1 || rc=$?
((rc == 2)) || { cat "$WORK/scripts.log" >&2; fail "cpgquad-train --config no_such.yaml exited $rc, not 2"; }
echo "wheel check: cpgquad-video and cpgquad-train are installed and exit 2 on a bad argument"

# the cpgquad command: its version is the wheel's, its help lists the commands the packages registered,
# a tiny benchmark writes its outputs, and an unknown command exits 2
[[ -x "$WORK/venv/bin/cpgquad" ]] || fail "the wheel installed no cpgquad into $WORK/venv/bin"
expected_version="$(basename "$WHEEL" | cut -d- -f2)"
version="$(cd "$WORK/elsewhere" && "$WORK/venv/bin/cpgquad" --version)" || fail "cpgquad --version failed"
[[ "$version" == "cpgquad $expected_version" ]] || fail "cpgquad --version said '$version', not 'cpgquad $expected_version'"
(cd "$WORK/elsewhere" && "$WORK/venv/bin/cpgquad" --help) >"$WORK/cli.log" 2>&1 ||
    { cat "$WORK/cli.log" >&2; fail "cpgquad --help failed (log above)"; }
for command in benchmark evaluate sweep train tune video; do
    grep -q "^  $command " "$WORK/cli.log" || { cat "$WORK/cli.log" >&2; fail "cpgquad --help does not list $command"; }
done
(cd "$WORK/elsewhere" && "$WORK/venv/bin/cpgquad" benchmark --quick --gaits trot --seeds 1 --episode-s 1 \
    --out "$WORK/elsewhere/bench") >"$WORK/cli.log" 2>&1 ||
    { cat "$WORK/cli.log" >&2; fail "cpgquad benchmark failed (log above)"; }
for output in benchmark.csv benchmark.md gait_trot.png speed.png cost_of_transport.png; do
    [[ -s "$WORK/elsewhere/bench/$output" ]] || { cat "$WORK/cli.log" >&2; fail "cpgquad benchmark wrote no $output"; }
done
rows="$(($(wc -l <"$WORK/elsewhere/bench/benchmark.csv") - 1))"
((rows == 2)) || fail "cpgquad benchmark: expected 2 rows (sine, cpg) in benchmark.csv, found $rows"
rc=0
(cd "$WORK/elsewhere" && "$WORK/venv/bin/cpgquad" no_such_command) >"$WORK/cli.log" 2>&1 || rc=$?
((rc == 2)) || { cat "$WORK/cli.log" >&2; fail "cpgquad no_such_command exited $rc, not 2"; }
echo "wheel check: cpgquad $expected_version: --help lists its commands, a tiny benchmark wrote its outputs, an unknown command exits 2 ($((SECONDS - START)) s)"
echo "wheel check: passed ($((SECONDS - START)) s)"
