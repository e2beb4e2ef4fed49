"""Long profile of the scene fuzzer (issue 9): ``python tools/fuzz.py --examples 2000``.

Runs the properties of tests/scene/test_fuzz_scene.py on many more examples than CI does and reports
the case count, the exit codes seen, the slowest example (a hang would show here, and one over
``--hang-seconds`` counts as a hang) and the first failure, shrunk by hypothesis.
Exit code 0 when every example held, 1 otherwise.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--examples", type=int, default=2000)
    p.add_argument("--hang-seconds", type=float, default=30.0, help="an example slower than this is a hang")
    p.add_argument("--seed", type=int, default=None, help="hypothesis seed (default: random)")
    args = p.parse_args(argv)

    import test_fuzz_scene as F
    from hypothesis import HealthCheck, given, seed, settings

    times: list[float] = []
    hangs = []

    @settings(max_examples=args.examples, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(F.scene_texts())
    def prop(text_dup) -> None:
        text, dup = text_dup
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as d:
            F.check_one(text, dup, Path(d))
        dt = time.perf_counter() - t0
        times.append(dt)
        if dt > args.hang_seconds:
            hangs.append(text)

    if args.seed is not None:
        prop = seed(args.seed)(prop)
    t0 = time.perf_counter()
    failure = None
    try:
        prop()
    except Exception as exc:  # noqa: BLE001 (the shrunk counterexample, whatever it raised)
        failure = exc
    wall = time.perf_counter() - t0
    guard = F.STATS.pop("guard", 0)
    n = sum(F.STATS.values())
    codes = ", ".join(f"exit {k}: {v}" for k, v in sorted(F.STATS.items(), key=lambda kv: str(kv[0])))
    codes += f"; exit 2 from run.py's last guard (a gap in the schema's ranges): {guard}"
    print(f"fuzz: {n} cases in {wall:.0f} s ({codes}); slowest {max(times, default=0):.2f} s; "
          f"hangs (> {args.hang_seconds:g} s): {len(hangs)}")
    if failure is not None:
        print(f"FAILED: {type(failure).__name__}: {str(failure)[:3000]}")
        return 1
    return 1 if hangs else 0


if __name__ == "__main__":
    sys.exit(main())
