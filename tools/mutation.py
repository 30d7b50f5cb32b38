"""Mutation testing of the model layers with cosmic-ray, on a sample of mutants per folder.

    python tools/mutation.py run [--per-folder N] [--budget-min M] [--folders gas,maps]
    python tools/mutation.py report

`run` clones the committed HEAD into out/mutation/tree and mutates only that clone: cosmic-ray
rewrites a module in place while its tests run, and a stop at the wrong moment must never leave
a mutant in the developer's own tree. The clone's `src` goes first on PYTHONPATH, ahead of the
editable install. Mutant generation, the in-place mutation and the test run are cosmic-ray's
(`cosmic-ray init`, `cosmic_ray.mutating.mutate_and_test`); this driver only picks which
mutants run and in what order, and keeps to a time budget.

Which mutants. The folder's mutants from the operators in KEPT_OPERATORS (the ones that model
a plausible slip in a physics code: a sign, a product for a quotient, an exponent, a
comparison, a constant, a boolean, a loop that never runs), put in a seeded random order (each
mutant's place is a hash of the recorded seed and its module, operator and occurrence); `--per-folder N` runs the first N of that order. A larger N later runs only
the ones not yet run, and the kills recorded in benchmarks/results/mutation.json are reused
for every mutant whose module is byte-for-byte unchanged (its SHA-256 is in the record), so
the sample grows across sessions; a recorded survivor runs again unless it is judged
equivalent. Bitwise, shift, modulo and floor-division replacements are
left out: on floats they raise at once, a kill that says nothing about the tests.

Which tests. Each folder has the test files that exercise it (FOLDERS), fastest first, run
with -x so a killed mutant stops at its first failure. A mutant that runs past its folder's
timeout counts as killed (cosmic-ray's rule: a test run that does not finish fails) and is
listed as such.

A surviving mutant is either a gap in the tests or equivalent (it cannot change any result);
the judgement of each equivalent one is in tools/mutation_equivalent.toml with its reason.
score = killed / (killed + survived) with the equivalent ones left out of both.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "out" / "mutation"
TREE = WORK / "tree"
RESULT = ROOT / "benchmarks" / "results" / "mutation.json"
EQUIVALENT = ROOT / "tools" / "mutation_equivalent.toml"
SEED = 20261221

# every folder's dataclasses are frozen (a policy the package keeps everywhere)
IMMUTABLE = "tests/test_immutability.py"
# (test files, fastest first; extra pytest arguments; timeout per mutant [s])
FOLDERS: dict[str, tuple[list[str], list[str], float]] = {
    "gas": (["tests/test_gas_thermo.py", "tests/test_atmosphere.py", IMMUTABLE], [], 90.0),
    "maps": (
        [
            "tests/test_maps.py",
            "tests/test_sources.py::test_stall_margin_at_a_map_node_is_the_one_computed_by_hand",
            IMMUTABLE,
        ],
        [],
        120.0,
    ),
    "components": (
        ["tests/test_components.py", "tests/test_gtf.py", "tests/test_sources.py", IMMUTABLE],
        [],
        300.0,
    ),
    "electrical": (
        [
            "tests/test_network.py",
            "tests/test_powerflow.py",
            "tests/test_drive.py",
            "tests/test_motulator.py",
            IMMUTABLE,
        ],
        [],
        300.0,
    ),
    "systems": (
        [
            "tests/test_tailfan.py",
            "tests/test_gtf.py",
            "tests/test_sources.py",
            "tests/test_starc.py",
            "tests/test_transient.py",
            IMMUTABLE,
        ],
        [],
        700.0,
    ),
    # The closed-loop and design tests marked slow each design the whole controller (minutes);
    # the fast ones check the schedules, gains, limits and the loop's pieces directly.
    "control": (
        [
            "tests/test_limits.py",
            "tests/test_schedules.py",
            "tests/test_gain_design.py",
            "tests/test_accel_design.py",
            "tests/test_tuning.py",
            "tests/test_closed_loop.py",
            "tests/test_closed_loop_traceable.py",
            IMMUTABLE,
        ],
        ["-m", "not slow"],
        500.0,
    ),
}

# With --second-stage, a mutant that survives its folder's quick tests meets these slow ones
# as well (they design the whole controller, minutes each, so only survivors pay for them).
SECOND_STAGE: dict[str, tuple[list[str], list[str], float]] = {
    "control": (["tests/test_closed_loop.py"], ["-m", "slow"], 1500.0),
}

# The test files that go first for a mutant of these modules (the folder's others follow):
# most kills come from the module's own tests, and -x stops there.
FIRST: dict[str, list[str]] = {
    "atmosphere.py": ["tests/test_atmosphere.py"],
    "network.py": ["tests/test_network.py", "tests/test_powerflow.py"],
    "powerflow.py": ["tests/test_powerflow.py"],
    "machines.py": ["tests/test_drive.py", "tests/test_motulator.py"],
    "converters.py": ["tests/test_drive.py", "tests/test_motulator.py"],
    "drive_control.py": ["tests/test_drive.py", "tests/test_motulator.py"],
    "detailed.py": ["tests/test_drive.py", "tests/test_motulator.py"],
    "tailfan.py": ["tests/test_tailfan.py"],
    "tailfan_design.py": ["tests/test_tailfan.py"],
    "tailfan_parameters.py": ["tests/test_tailfan.py"],
    "starc_abl.py": ["tests/test_starc.py"],
    "gtf_dynamics.py": ["tests/test_sources.py", "tests/test_transient.py"],
    "parameters.py": ["tests/test_sources.py"],
    "system_file.py": ["tests/test_system_file.py"],
    "spec.py": ["tests/test_system_file.py"],
    "defaults.py": ["tests/test_system_file.py"],
    "gain_design.py": ["tests/test_gain_design.py"],
    "pi_loop.py": ["tests/test_gain_design.py"],
    "loop_analysis.py": ["tests/test_gain_design.py"],
    "tailfan_linear.py": ["tests/test_gain_design.py"],
    "schedules.py": ["tests/test_schedules.py"],
    "schedule_points.py": ["tests/test_schedules.py"],
    "schedule_floors.py": ["tests/test_schedules.py"],
    "schedule_rules.py": ["tests/test_schedules.py"],
    "accel_design.py": ["tests/test_accel_design.py"],
    "accel_schedule.py": ["tests/test_accel_design.py"],
    "closed_loop.py": ["tests/test_closed_loop.py", "tests/test_closed_loop_traceable.py"],
    "closed_loop_step.py": ["tests/test_closed_loop.py", "tests/test_closed_loop_traceable.py"],
    "closed_loop_runs.py": ["tests/test_closed_loop.py", "tests/test_closed_loop_traceable.py"],
    "closed_loop_records.py": ["tests/test_closed_loop.py", "tests/test_closed_loop_traceable.py"],
    "fadec.py": ["tests/test_closed_loop.py", "tests/test_closed_loop_traceable.py"],
    "limits.py": ["tests/test_limits.py"],
    "tuning.py": ["tests/test_tuning.py"],
    "controller_tables.py": ["tests/test_tuning.py"],
}

KEPT_OPERATORS = re.compile(
    r"core/("
    r"ReplaceBinaryOperator_(Add|Sub|Mul|Div|Pow)_(Add|Sub|Mul|Div|Pow)"
    r"|ReplaceComparisonOperator_(Lt|LtE|Gt|GtE|Eq|NotEq)_(Lt|LtE|Gt|GtE|Eq|NotEq)"
    r"|ReplaceUnaryOperator_USub_UAdd|ReplaceUnaryOperator_UAdd_USub"
    r"|NumberReplacer|ReplaceTrueWithFalse|ReplaceFalseWithTrue|ReplaceAndWithOr"
    r"|ReplaceOrWithAnd|AddNot|ZeroIterationForLoop|ReplaceBreakWithContinue"
    r"|ReplaceContinueWithBreak"
    r")$"
)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _clone(tree: Path, marker: Path, head: str) -> bool:
    """`tree` a clone of `head` (ours alone, under WORK): kept and cleaned when it is one
    already (a stopped run may have left a mutant in it), else made afresh. True if made."""
    if tree.exists() and marker.exists() and marker.read_text() == head:
        subprocess.run(["git", "checkout", "-q", "--", "."], cwd=tree, check=True)
        return False
    if tree.exists():
        subprocess.run(["rm", "-rf", str(tree)], check=True)
    WORK.mkdir(parents=True, exist_ok=True)
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(ROOT), str(tree)], check=True)
    subprocess.run(["git", "checkout", "-q", head], cwd=tree, check=True)
    marker.write_text(head)
    return True


def _clone_head() -> str:
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout.strip()
    if _clone(TREE, WORK / "tree.commit", head):
        for db in WORK.glob("*.sqlite"):  # the sessions of another commit's clone
            db.unlink()
    return head


def _worker_tree(index: int, head: str) -> Path:
    """Worker `index`'s own clone of HEAD (worker 0 works in TREE)."""
    if index == 0:
        return TREE
    tree = WORK / f"tree-{index}"
    _clone(tree, WORK / f"tree-{index}.commit", head)
    return tree


def _session(folder: str) -> Path:
    """cosmic-ray's session for one folder: every mutant of every operator, made by `init`."""
    config = WORK / f"{folder}.toml"
    command = " ".join(_command(folder))
    config.write_text(
        "[cosmic-ray]\n"
        f'module-path = "src/turboelectric/{folder}"\n'
        f"timeout = {_timeout(folder)}\n"
        "excluded-modules = []\n"
        f'test-command = "{command}"\n'
        '[cosmic-ray.distributor]\nname = "local"\n'
    )
    db = WORK / f"{folder}.sqlite"
    if not db.exists():
        subprocess.run(
            [str(Path(sys.executable).parent / "cosmic-ray"), "init", str(config), str(db)],
            cwd=TREE,
            check=True,
        )
    return db


def _key(mutation) -> tuple[str, str, int]:
    return (str(mutation.module_path), mutation.operator_name, int(mutation.occurrence))


def _ordered(items: list) -> list:
    kept = [w for w in items if KEPT_OPERATORS.match(w.mutations[0].operator_name)]
    # Each mutant's place comes from a hash of the seed and its own identity, not from a
    # shuffle of the whole list, so a change to one module leaves the others' order alone.
    def place(w):
        return hashlib.sha256(f"{SEED}:{':'.join(map(str, _key(w.mutations[0])))}".encode()).hexdigest()

    return sorted(kept, key=place)


def _previous() -> dict:
    if not RESULT.exists():
        return {}
    data = json.loads(RESULT.read_text())
    return {
        (r["module"], r["operator"], r["occurrence"], r["module_sha256"]): r
        for r in data.get("mutants", [])
    }


def run(per_folder: int, budget_min: float, folders: list[str], workers: int = 1, second_stage: bool = False) -> None:
    """Clone, make the sessions, and run the sample in `workers` processes side by side,
    each in a clone of its own and taking every workers-th mutant of each folder's
    sample; they share the sessions (SQLite takes their writes one at a time)."""
    head = _clone_head()
    for folder in folders:
        _session(folder)
    started = time.monotonic()
    if workers == 1:
        counted = _work(0, 1, head, per_folder, budget_min, folders, second_stage)
    else:
        argv = [sys.executable, str(Path(__file__).resolve()), "worker", "--work", str(WORK), "--out", str(RESULT),
                "--workers", str(workers),
                "--per-folder", str(per_folder), "--budget-min", str(budget_min), "--folders", ",".join(folders)]
        argv += ["--second-stage"] if second_stage else []
        children = [subprocess.Popen(argv + ["--index", str(k)]) for k in range(workers)]
        codes = [c.wait() for c in children]
        if any(codes):
            raise SystemExit(f"a worker failed (exit statuses {codes})")
        counted = {"run": 0, "reused": 0, "stopped_by_budget": False}
        for k in range(workers):
            w = json.loads((WORK / f"worker-{k}.json").read_text())
            counted = {key: counted[key] + w[key] if key != "stopped_by_budget" else counted[key] or w[key]
                       for key in counted}
    (WORK / "last_run.json").write_text(json.dumps({
        "wall_s": round(time.monotonic() - started, 1), "workers": workers, "mutants_run": counted["run"],
        "mutants_reused": counted["reused"], "per_folder": per_folder, "budget_min": budget_min,
        "stopped_by_budget": counted["stopped_by_budget"], "second_stage": second_stage}))


def _work(index: int, workers: int, head: str, per_folder: int, budget_min: float, folders: list[str],
          second_stage: bool = False) -> dict:
    from cosmic_ray.mutating import mutate_and_test
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome, WorkResult

    tree = _worker_tree(index, head)
    os.chdir(tree)
    os.environ["PYTHONPATH"] = str(tree / "src")
    # One compile cache for every mutant: programs a mutant does not change load instead of
    # compiling again; the ones it changes hash differently and compile afresh.
    os.environ["TURBOELECTRIC_TEST_JAX_CACHE"] = str(WORK / "jax-cache")
    (WORK / "jax-cache").mkdir(exist_ok=True)
    previous = _previous()
    deadline = time.monotonic() + 60.0 * budget_min
    counted = {"run": 0, "reused": 0, "stopped_by_budget": False}

    queues = {}
    for folder in folders:
        with use_db(str(WORK / f"{folder}.sqlite"), WorkDB.Mode.open) as db:
            done = {r[0] for r in db.results}
            sample = _ordered(list(db.work_items))[:per_folder]
            queues[folder] = [w for i, w in enumerate(sample) if i % workers == index and w.job_id not in done]

    # The folder that has had the least test time goes next: a budget that runs out leaves
    # every folder the same share of it, so a folder with quick tests gets a larger sample.
    spent = dict.fromkeys(folders, 0.0)
    while any(queues.values()):
        folder = min((f for f in folders if queues[f]), key=spent.__getitem__)
        if time.monotonic() > deadline:
            print(f"worker {index}: budget spent; run again to go on", flush=True)
            counted["stopped_by_budget"] = True
            break
        item = queues[folder].pop(0)
        mutation = item.mutations[0]
        module = Path(mutation.module_path)
        record = previous.get(
            (str(module), mutation.operator_name, int(mutation.occurrence), _sha256(module))
        )
        # A kill stays a kill while the module is unchanged (tests only get added), and so
        # does a survivor judged equivalent (no test can kill it); any other survivor runs
        # again, since a test added since may kill it now.
        if record is not None and record["outcome"] == "survived":
            record = None
        t0 = time.monotonic()
        if record is not None:
            result = WorkResult(
                worker_outcome=WorkerOutcome.NORMAL,
                test_outcome=TestOutcome(record["outcome_test"]),
                output="timeout" if record["outcome"] == "killed (timeout)" else "",
                diff=record["diff"],
            )
            took = record.get("test_s", 0.0)
            counted["reused"] += 1
        else:
            result = mutate_and_test(
                item.mutations, " ".join(_command(folder, module.name)), _timeout(folder)
            )
            if result.test_outcome == TestOutcome.SURVIVED and second_stage and folder in SECOND_STAGE:
                # a survivor of the quick tests meets the slow ones too
                tests, extra, timeout = SECOND_STAGE[folder]
                result = mutate_and_test(item.mutations, " ".join(_pytest(tests, extra)), timeout)
            took = time.monotonic() - t0
            counted["run"] += 1
        spent[folder] += took
        with use_db(str(WORK / f"{folder}.sqlite"), WorkDB.Mode.open) as db:
            db.set_result(item.job_id, result)
        with (WORK / "times.jsonl").open("a") as log:
            log.write(json.dumps({"job": item.job_id, "s": took}) + "\n")
        print(
            f"{folder:11s} {mutation.operator_name:45s} {module.name}:{mutation.start_pos[0]} "
            f"{result.test_outcome} {time.monotonic() - t0:.0f} s",
            flush=True,
        )
    (WORK / f"worker-{index}.json").write_text(json.dumps(counted))
    if subprocess.run(["git", "diff", "--quiet"], cwd=tree).returncode != 0:
        raise SystemExit(f"worker {index}: its clone is not clean after the run: a mutation was not undone")
    return counted


def _command(folder: str, module: str | None = None) -> list[str]:
    tests, extra, _ = FOLDERS[folder]
    first = [t for t in FIRST.get(module or "", []) if t in tests]
    return _pytest(first + [t for t in tests if t not in first], extra)


def _pytest(tests: list[str], extra: list[str]) -> list[str]:
    return [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider"] + [
        f"'{e}'" if " " in e else e for e in extra
    ] + tests


def _timeout(folder: str) -> float:
    return FOLDERS[folder][2]


def _last_second_stage() -> bool:
    last = WORK / "last_run.json"
    return last.exists() and json.loads(last.read_text()).get("second_stage", False)


def _wilson(k: int, n: int, z: float = 1.96) -> list[float]:
    if n == 0:
        return [0.0, 1.0]
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [max(0.0, centre - half), min(1.0, centre + half)]


def _equivalents() -> list[dict]:
    if not EQUIVALENT.exists():
        return []
    return tomllib.loads(EQUIVALENT.read_text()).get("mutant", [])


def _mutated_line(diff: str) -> str:
    plus = [ln[1:].strip() for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    return plus[0] if plus else ""


def report() -> None:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome

    equivalent = _equivalents()
    times = {}
    if (WORK / "times.jsonl").exists():
        for line in (WORK / "times.jsonl").read_text().splitlines():
            entry = json.loads(line)
            times[entry["job"]] = entry["s"]
    commit = (WORK / "tree.commit").read_text()
    summary: dict = {
        "tool": "cosmic-ray " + _version("cosmic-ray"),
        "commit": commit,
        "seed": SEED,
        "operators": KEPT_OPERATORS.pattern,
        "folders": {},
        "mutants": [],
    }
    total_s = 0.0
    for folder in FOLDERS:
        db_path = WORK / f"{folder}.sqlite"
        if not db_path.exists():
            continue
        with use_db(str(db_path), WorkDB.Mode.open) as db:
            items = {w.job_id: w for w in db.work_items}
            population = len(_ordered(list(items.values())))
            counts = {"killed": 0, "survived": 0, "equivalent": 0, "timeout": 0}
            survivors, equivalents = [], []
            for job_id, result in db.results:
                if result.test_outcome not in (TestOutcome.KILLED, TestOutcome.SURVIVED):
                    continue
                mutation = items[job_id].mutations[0]
                module = Path(mutation.module_path)
                line = _mutated_line(result.diff or "")
                entry = {
                    "folder": folder,
                    "module": str(module),
                    "line": mutation.start_pos[0],
                    "operator": mutation.operator_name,
                    "occurrence": int(mutation.occurrence),
                    "module_sha256": _sha256(TREE / module),
                    "outcome_test": str(result.test_outcome.value),
                    "mutated": line,
                    "diff": result.diff,
                    "test_s": round(times.get(job_id, 0.0), 1),
                }
                total_s += times.get(job_id, 0.0)
                if result.test_outcome == TestOutcome.KILLED:
                    counts["killed"] += 1
                    if result.output == "timeout":
                        counts["timeout"] += 1
                        entry["outcome"] = "killed (timeout)"
                    else:
                        entry["outcome"] = "killed"
                else:
                    judged = next(
                        (
                            e
                            for e in equivalent
                            if e["module"] == module.name and e["mutated"].strip() == line
                        ),
                        None,
                    )
                    if judged is not None:
                        counts["equivalent"] += 1
                        entry["outcome"] = "equivalent"
                        entry["reason"] = judged["reason"]
                        equivalents.append(entry)
                    else:
                        counts["survived"] += 1
                        entry["outcome"] = "survived"
                        survivors.append(entry)
                summary["mutants"].append(entry)
            judged_n = counts["killed"] + counts["survived"]
            summary["folders"][folder] = {
                "killed": counts["killed"],
                "survived": counts["survived"],
                "equivalent": [
                    {"where": f"{e['module']}:{e['line']} {e['mutated']}", "reason": e["reason"]}
                    for e in equivalents
                ],
                "killed_by_timeout": counts["timeout"],
                "score": counts["killed"] / judged_n if judged_n else None,
                "score_ci95": _wilson(counts["killed"], judged_n),
                "sampled": judged_n + counts["equivalent"],
                "population": population,
                "test_command": " ".join(_command(folder)).replace(sys.executable, "python"),
                "survivors_also_met": (" ".join(_pytest(*SECOND_STAGE[folder][:2])).replace(sys.executable, "python")
                                       if folder in SECOND_STAGE and _last_second_stage() else None),
                "timeout_s": _timeout(folder),
                "survivors": [f"{s['module']}:{s['line']} {s['mutated']}" for s in survivors],
                "test_s": round(sum(m["test_s"] for m in summary["mutants"] if m["folder"] == folder), 1),
            }
    killed = sum(f["killed"] for f in summary["folders"].values())
    survived = sum(f["survived"] for f in summary["folders"].values())
    summary["killed"] = killed
    summary["survived"] = survived
    summary["equivalent"] = [e for f in summary["folders"].values() for e in f["equivalent"]]
    summary["score"] = killed / (killed + survived) if killed + survived else None
    summary["test_wall_s"] = round(total_s, 1)
    if (WORK / "last_run.json").exists():
        summary["last_run"] = json.loads((WORK / "last_run.json").read_text())
    for entry in summary["mutants"]:
        entry.pop("output", None)
    tmp = RESULT.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary, indent=1) + "\n")
    tmp.replace(RESULT)
    for folder, f in summary["folders"].items():
        print(
            f"{folder:11s} killed {f['killed']:3d} survived {f['survived']:3d} equivalent "
            f"{len(f['equivalent']):3d} score {f['score'] if f['score'] is None else round(f['score'], 3)}"
            f" of {f['sampled']} sampled / {f['population']}"
        )


def _version(name: str) -> str:
    from importlib.metadata import version

    return version(name)


def main() -> None:
    global WORK, TREE, RESULT
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--work", type=Path, default=WORK, help="the clones and sessions (ours alone)")
    common.add_argument("--out", type=Path, default=RESULT, help="the results file (its kills are reused)")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", parents=[common])
    r.add_argument("--per-folder", type=int, default=30)
    r.add_argument("--budget-min", type=float, default=600.0)
    r.add_argument("--folders", default=",".join(FOLDERS))
    r.add_argument("--workers", type=int, default=1, help="processes side by side (one per core)")
    r.add_argument("--second-stage", action="store_true", help="survivors meet SECOND_STAGE's slow tests too")
    w = sub.add_parser("worker", parents=[common], help="one worker of a run (run starts them)")
    for a in ("--per-folder", "--workers", "--index"):
        w.add_argument(a, type=int, required=True)
    w.add_argument("--budget-min", type=float, required=True)
    w.add_argument("--folders", required=True)
    w.add_argument("--second-stage", action="store_true")
    sub.add_parser("report", parents=[common])
    args = parser.parse_args()
    WORK, RESULT = args.work.resolve(), args.out.resolve()
    TREE = WORK / "tree"
    if args.command in ("run", "worker"):
        folders = [f.strip() for f in args.folders.split(",") if f.strip()]
        unknown = sorted(set(folders) - set(FOLDERS))
        if unknown:
            raise SystemExit(f"--folders: {unknown} not in {sorted(FOLDERS)}")
        if not 1 <= args.workers <= 16:
            raise SystemExit(f"--workers {args.workers}: give 1 to 16")
    if args.command == "run":
        run(args.per_folder, args.budget_min, folders, args.workers, args.second_stage)
        report()
    elif args.command == "worker":
        head = (WORK / "tree.commit").read_text()
        _work(args.index, args.workers, head, args.per_folder, args.budget_min, folders, args.second_stage)
    else:
        report()


if __name__ == "__main__":
    main()
