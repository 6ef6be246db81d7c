"""Mutation testing of the core (issue 27): how many small realistic bugs the tests catch.

    python scripts/mutation.py                      # every target below
    python scripts/mutation.py metrics lbs          # some of them
    python scripts/mutation.py --list               # the targets and their tests
    python scripts/mutation.py trainer --keep       # continue a stopped run
    python scripts/mutation.py trainer --recheck    # its survivors again, with today's tests

Each target is one module and the tests that own it. For each, the module is mutated by
`mutmut` (3.x; `pip install -c requirements.lock mutmut`) in a scratch copy of `src/`,
`tests/` and `pyproject.toml` (never in this checkout), restricted to those tests, and the
result is written to `docs/results/mutation/<target>.json`: killed / survived / timeout /
no-tests counts, the score (killed + timeout over the mutants that ran) and the diff of every
survivor, which docs/notes/mutation.md then kills (a new test) or justifies (an equivalent
mutant). Slow (minutes per module on one core), so it is a script, not part of CI.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Target:
    name: str
    module: str  # path under the repository root
    tests: tuple[str, ...]
    # CPU-time limit per mutant = (estimated test time + 5 s) x this x 2. The trainer's tests
    # take ~40 s, and its step-counter mutants loop forever: 15 would give each 22 min
    timeout_multiplier: float = 15.0


TARGETS = (
    Target("lbs", "src/h4d/body/lbs.py", ("tests/test_body_lbs.py",)),
    Target("rotations", "src/h4d/body/rotations.py", ("tests/test_body_lbs.py", "tests/test_body_rotations.py")),
    Target(
        "metrics",
        "src/h4d/eval/metrics.py",
        ("tests/test_eval_metrics.py", "tests/test_eval_metrics_reference.py", "tests/test_eval_metrics_mutants.py"),
    ),
    Target(
        "chamfer",
        "src/h4d/geometry/chamfer.py",
        ("tests/test_geometry_chamfer.py", "tests/test_eval_metrics_reference.py"),
    ),
    Target("lmm", "src/h4d/model/lmm.py", ("tests/test_lmm.py", "tests/test_lmm_mutants.py")),
    Target(
        "trainer",
        "src/h4d/train/trainer.py",
        ("tests/test_train_trainer_mutants.py", "tests/test_train_loop.py"),  # the fast one first: -x stops there
        timeout_multiplier=2.0,
    ),
    Target("checks", "src/h4d/cli/checks.py", ("tests/test_cli_boundaries.py", "tests/test_cli_checks.py")),
    Target(
        "landmark_fit",
        "src/h4d/model/landmark_fit.py",
        (
            "tests/test_model_landmark_fit.py",
            "tests/test_model_landmark_fit_mutants.py",
            "tests/test_model_landmark_encoder.py",
        ),
    ),
    Target(
        "frame_cache",
        "src/h4d/data/frame_cache.py",
        ("tests/test_data_frame_cache.py", "tests/test_data_frame_cache_mutants.py"),
    ),
    Target("recombine", "src/h4d/data/recombine.py", ("tests/test_data_recombine.py",)),
)

EXIT_STATES = (
    "killed",
    "survived",
    "timeout",
    "no tests",
    "suspicious",
    "skipped",
    "segfault",
    "check was interrupted by user",
    "not checked",
)


def prepare(target: Target, work: Path) -> Path:
    """A scratch copy with a [tool.mutmut] section for this target only."""
    root = work / target.name
    if root.exists():
        shutil.rmtree(root)
    root.mkdir(parents=True)
    shutil.copytree(REPO / "src", root / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    shutil.copytree(REPO / "tests", root / "tests", ignore=shutil.ignore_patterns("__pycache__"))
    tests = [t for t in target.tests if (REPO / t).is_file()]
    config = (REPO / "pyproject.toml").read_text()
    config += (
        "\n[tool.mutmut]\n"
        'source_paths = ["src"]\n'
        f'only_mutate = ["{target.module}"]\n'
        f"pytest_add_cli_args_test_selection = {json.dumps(tests)}\n"
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]\n'
        # CPU-time limit per mutant = (estimated test time + constant) x multiplier x 2: with 5 and
        # mutmut's 1 s, the LMM tests' untouched mutants (a tqdm label) ran out of CPU at ~10 s and
        # were counted as killed, so the limit leaves room for a module fixture and torch's import
        f"timeout_multiplier = {target.timeout_multiplier}\n"
        "timeout_constant = 5.0\n"
    )
    (root / "pyproject.toml").write_text(config)
    with open(root / "tests" / "conftest.py", "a") as conftest:  # mutmut runs the tests from its copy of tests/
        conftest.write(FORK_SAFE_CONFTEST)
    return root


# mutmut forks one child per mutant from a process that has already run the tests. tqdm's
# monitor thread holds tqdm's class lock for a moment every 10 s; a fork in that moment leaves
# the lock held for good in the child, whose next progress bar then waits forever (seen on the
# LMM's PCA: 0 CPU seconds, blocked on a futex). No monitor thread, and a fresh lock per child.
FORK_SAFE_CONFTEST = """

# scripts/mutation.py: tqdm's lock must not be inherited held from the parent (see there)
import tqdm as _tqdm

_tqdm.tqdm.monitor_interval = 0


def pytest_sessionstart(session):
    _tqdm.tqdm.set_lock(_tqdm.std.TRLock())
"""


def results(root: Path, mutmut: str) -> dict[str, str]:
    """{mutant name: state} from `mutmut results --all true`."""
    out = subprocess.run(
        [mutmut, "results", "--all", "true"], cwd=root, capture_output=True, text=True, check=True
    ).stdout
    states = {}
    for line in out.splitlines():
        match = re.match(r"\s+(\S+): (.+)$", line)
        if match and match.group(2) in EXIT_STATES:
            states[match.group(1)] = match.group(2)
    return states


def run_target(target: Target, work: Path, out: Path, mutmut: str, children: int, keep: bool = False) -> dict:
    root = work / target.name
    if not (keep and (root / "mutants").is_dir()):
        root = prepare(target, work)
    env = test_env()
    start = time.perf_counter()
    run = subprocess.run(
        [mutmut, "run", "--max-children", str(children)], cwd=root, env=env, capture_output=True, text=True
    )
    seconds = time.perf_counter() - start
    if run.returncode != 0:
        tail = (run.stdout + run.stderr)[-3000:]
        raise SystemExit(f"mutmut failed on {target.name} (exit {run.returncode}):\n{tail}")
    states = results(root, mutmut)
    counts = {state: sum(1 for s in states.values() if s == state) for state in EXIT_STATES}
    score = score_of(counts)
    survivors = {}
    for name, state in states.items():
        if state in ("survived", "no tests", "suspicious"):
            diff = subprocess.run([mutmut, "show", name], cwd=root, capture_output=True, text=True).stdout
            survivors[name] = {"state": state, "diff": diff}
    report = {
        "target": target.name,
        "module": target.module,
        "tests": list(target.tests),
        "mutants": len(states),
        "counts": {k: v for k, v in counts.items() if v},
        "score": round(score, 4),
        "seconds": round(seconds, 1),
        "mutmut": mutmut_version(mutmut),
        "survivors": survivors,
    }
    write_report(report, out / f"{target.name}.json")
    return report


def test_env(**extra: str) -> dict[str, str]:
    """One thread per test process, and the shared data where the checkout has it."""
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", **extra)
    shared = REPO.parent / "shared" / "data"
    if "H4D_SHARED_DATA" not in env and shared.is_dir():
        env["H4D_SHARED_DATA"] = str(shared)
    return env


def score_of(counts: dict[str, int]) -> float:
    """(killed + timeout) over the mutants that ran ("no tests", skipped, unchecked do not)."""
    ran = sum(v for k, v in counts.items() if k not in ("skipped", "no tests", "not checked"))
    return round((counts.get("killed", 0) + counts.get("timeout", 0)) / ran, 4) if ran else 0.0


def write_report(report: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(report, indent=1) + "\n")
    tmp.replace(path)


def recheck_target(
    target: Target,
    work: Path,
    out: Path,
    limit_s: float,
    children: int = 1,
    only: str | None = None,
    tests: list[str] | None = None,
    keyword: str | None = None,
) -> dict:
    """Test a finished run's survivors again with this checkout's tests (after tests were
    added for them): each survivor is switched on in the scratch copy's mutated code the way
    mutmut does it (MUTANT_UNDER_TEST) and the target's tests run on it until one fails.
    The current tests go into the copy mutmut runs from (mutants/tests), not the one it
    hashes, so its recorded results stay valid. Updates <target>.json: the counts, the score
    and the survivors, with the rechecked names listed. `only`: the survivors whose diff
    matches this regular expression; `tests`: other tests than the target's (e.g. one that
    runs the module in subprocesses, which mutmut cannot attribute to a function)."""
    root = work / target.name
    report_path = out / f"{target.name}.json"
    if not (root / "mutants").is_dir() or not report_path.is_file():
        raise SystemExit(f"{target.name}: no finished run to recheck ({root}/mutants, {report_path})")
    if (root / target.module).read_bytes() != (REPO / target.module).read_bytes():
        raise SystemExit(f"{target.name}: {target.module} changed since the run; run it again instead")
    report = json.loads(report_path.read_text())
    tests_dir = root / "mutants" / "tests"
    shutil.rmtree(tests_dir)
    shutil.copytree(REPO / "tests", tests_dir, ignore=shutil.ignore_patterns("__pycache__"))
    tests = [t for t in (tests or target.tests) if (REPO / t.split("::")[0]).is_file()]
    tests += ["-k", keyword] if keyword else []
    env = test_env(PYTHONPATH=str(root / "mutants" / "src"))

    def pytest_with(mutant: str, timeout: float | None = None) -> subprocess.CompletedProcess:
        command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
        return subprocess.run(
            command,
            cwd=root / "mutants",
            env={**env, "MUTANT_UNDER_TEST": mutant},
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    clean = pytest_with("")
    if clean.returncode != 0:
        raise SystemExit(f"{target.name}: the tests fail without a mutant:\n{(clean.stdout + clean.stderr)[-3000:]}")

    def verdict_of(name: str) -> str:
        try:
            run = pytest_with(name, limit_s)
        except subprocess.TimeoutExpired:
            return "timeout"
        verdict = {0: "survived", 1: "killed"}.get(run.returncode)
        if verdict is None:
            raise SystemExit(f"{name}: pytest exited {run.returncode}:\n{(run.stdout + run.stderr)[-3000:]}")
        return verdict

    names = [n for n, v in report["survivors"].items() if only is None or re.search(only, v["diff"])]
    record = {"tests": tests, "verdicts": {}}
    report.setdefault("rechecked", []).append(record)
    with ThreadPoolExecutor(max_workers=children) as pool:  # each survivor is its own pytest process
        for name, verdict in zip(names, pool.map(verdict_of, names)):
            print(f"{name}: {report['survivors'][name]['state']} -> {verdict}", flush=True)
            record["verdicts"][name] = verdict
            if verdict != "survived":
                counts = report["counts"]
                counts[report["survivors"].pop(name)["state"]] -= 1
                counts[verdict] = counts.get(verdict, 0) + 1
                report["counts"] = {k: v for k, v in counts.items() if v}
                report["score"] = score_of(counts)
            write_report(report, report_path)  # after every verdict: a stopped recheck keeps what it found
    return report


def mutmut_version(mutmut: str) -> str:
    return subprocess.run([mutmut, "--version"], capture_output=True, text=True).stdout.strip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("targets", nargs="*", help="target names (default: all)")
    parser.add_argument("--list", action="store_true", help="print the targets and their tests")
    parser.add_argument("--work", type=Path, default=Path("/tmp/h4d-mutation"), help="scratch folder")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "results" / "mutation")
    parser.add_argument("--children", type=int, default=1, help="mutants tested at once (default 1)")
    parser.add_argument(
        "--keep",
        action="store_true",
        help="continue a stopped run in its scratch copy (its mutants' results stand) instead of starting afresh",
    )
    parser.add_argument(
        "--recheck",
        action="store_true",
        help="test a finished run's survivors again with this checkout's tests and update its JSON",
    )
    parser.add_argument("--limit", type=float, default=600.0, help="seconds per survivor on --recheck (default 600)")
    parser.add_argument("--only", help="--recheck only the survivors whose diff matches this regular expression")
    parser.add_argument("--tests", nargs="+", help="--recheck with these tests instead of the target's")
    parser.add_argument("--keyword", help="--recheck only the tests pytest -k selects with this expression")
    args = parser.parse_args(argv)
    by_name = {t.name: t for t in TARGETS}
    if args.list:
        for t in TARGETS:
            print(f"{t.name:13s} {t.module:32s} {' '.join(t.tests)}")
        return 0
    unknown = [n for n in args.targets if n not in by_name]
    if unknown:
        parser.error(f"unknown targets {unknown}; choose from {sorted(by_name)}")
    mutmut = shutil.which("mutmut", path=str(Path(sys.executable).parent)) or shutil.which("mutmut")
    if mutmut is None:
        parser.error("mutmut is not installed (pip install -c requirements.lock mutmut)")
    for name in args.targets or list(by_name):
        if args.recheck:
            report = recheck_target(
                by_name[name], args.work, args.out, args.limit, args.children, args.only, args.tests, args.keyword
            )
            print(f"{name:13s} score {100 * report['score']:5.1f} % after the recheck  {report['counts']}", flush=True)
            continue
        report = run_target(by_name[name], args.work, args.out, mutmut, args.children, args.keep)
        print(
            f"{name:13s} {report['mutants']:4d} mutants  score {100 * report['score']:5.1f} %  "
            f"{report['counts']}  {report['seconds']:.0f} s",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
