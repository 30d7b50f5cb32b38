"""Sum the test suite's compile log (tests/conftest.py, TURBOELECTRIC_TEST_COMPILE_LOG).

    TURBOELECTRIC_TEST_COMPILE_LOG=/tmp/clog make test
    python tools/compile_log.py /tmp/clog

prints the seconds of XLA compilation per test file and per test, and the programs compiled
more than once in the session (the same name compiled again is a variant: another shape,
static argument or closed-over constant), the candidates for sharing one program.
"""

from __future__ import annotations

import collections
import sys
from pathlib import Path


def read(folder: Path) -> list[tuple[str, str, str, str, float]]:
    rows = []
    for log in sorted(folder.glob("*.tsv")):
        for line in log.read_text().splitlines():
            test, kind, program, seconds = line.split("\t")
            rows.append((log.stem, test, kind, program, float(seconds)))
    return rows


def main(folder: str, top: int = 30) -> None:
    rows = read(Path(folder))
    compiles = [r for r in rows if r[2] == "compile"]
    print(f"{len(compiles)} compilations, {sum(r[4] for r in compiles):.0f} s; "
          f"{sum(r[2] == 'load' for r in rows)} cache loads, "
          f"{sum(r[4] for r in rows if r[2] == 'load'):.0f} s")
    by_file = collections.Counter()
    by_test = collections.Counter()
    for _, test, _, _, seconds in compiles:
        by_file[test.split("::")[0]] += seconds
        by_test[test] += seconds
    print("\nper file [s]")
    for name, seconds in by_file.most_common(top):
        print(f"{seconds:8.1f}  {name}")
    print("\nper test [s]")
    for name, seconds in by_test.most_common(top):
        print(f"{seconds:8.1f}  {name}")
    programs = collections.defaultdict(list)
    for worker, test, _, program, seconds in compiles:
        programs[program].append((seconds, worker, test))
    print("\nprograms compiled more than once, over 2 s in all [s: count, the tests]")
    repeated = sorted(
        ((sum(s for s, _, _ in v), name, v) for name, v in programs.items() if len(v) > 1),
        reverse=True,
    )
    for total, name, v in repeated:
        if total < 2.0:
            break
        print(f"{total:8.1f}  {name}: {len(v)}")
        for seconds, worker, test in sorted(v, reverse=True)[:8]:
            print(f"          {seconds:6.1f} {worker} {test}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
