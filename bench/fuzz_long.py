"""A longer fuzz run of the core (the properties of test/test_fuzz_timeline.py: random command
streams against a DOP853 integration, bad input leaving the timeline unchanged, huge values, the
segment follower, the segment decoder): random inputs for ``--minutes`` (or ``--examples`` per
property), round robin, through hypothesis's ``fuzz_one_input`` (random bytes → one example, no
shrinking). Prints per property the examples run, the failures and the time; the first failure
of each property is printed with its traceback and the input bytes (hex) to reproduce it:
``test_x.hypothesis.fuzz_one_input(bytes.fromhex(...))``. Exit status 1 if anything failed.

    .venv/bin/python bench/fuzz_long.py [--minutes 3] [--examples N] [--seed S]
"""
from __future__ import annotations

import argparse
import random
import sys
import time
import traceback
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("fuzz_long", deadline=None, database=None,
                          suppress_health_check=list(HealthCheck))
settings.load_profile("fuzz_long")

import test_fuzz_timeline as props  # noqa: E402

PROPERTIES = [
    props.test_random_command_streams_equal_the_integration_and_bad_input_changes_nothing,
    props.test_huge_finite_values_are_rejected_or_give_finite_outputs,
    props.test_follower_lost_bad_and_new_servo_segments,
    props.test_decode_segment_of_malformed_messages_raises_input_error_only,
    props.test_decoded_segments_either_fail_or_follow_with_finite_outputs,
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=3.0, help="total time budget (default 3)")
    ap.add_argument("--examples", type=int, default=0, help="examples per property instead of a time budget")
    ap.add_argument("--seed", type=int, default=None, help="random seed of the input bytes")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore", RuntimeWarning)   # overflow inside np.where branches of huge accepted values
    rng = random.Random(a.seed)
    runs = {p.__name__: 0 for p in PROPERTIES}        # inputs that made a valid example
    fails = {p.__name__: 0 for p in PROPERTIES}
    spent = {p.__name__: 0.0 for p in PROPERTIES}
    first = {}
    t_end = time.monotonic() + a.minutes * 60.0
    while True:
        if a.examples and all(runs[p.__name__] >= a.examples for p in PROPERTIES):
            break
        if not a.examples and time.monotonic() >= t_end:
            break
        for p in PROPERTIES:
            name = p.__name__
            if a.examples and runs[name] >= a.examples:
                continue
            buf = rng.randbytes(rng.choice([64, 256, 1024, 4096]))
            t0 = time.perf_counter()
            try:
                valid = p.hypothesis.fuzz_one_input(buf) is not None   # None: the bytes ran out (no example)
            except Exception:
                valid = True
                fails[name] += 1
                first.setdefault(name, (buf.hex(), traceback.format_exc()))
            spent[name] += time.perf_counter() - t0
            runs[name] += valid
    print(f"{'property':<86} {'examples':>9} {'failures':>9} {'time [s]':>9}")
    for p in PROPERTIES:
        n = p.__name__
        print(f"{n:<86} {runs[n]:>9} {fails[n]:>9} {spent[n]:>9.1f}")
    print(f"{'total':<86} {sum(runs.values()):>9} {sum(fails.values()):>9} {sum(spent.values()):>9.1f}")
    for n, (buf, tb) in first.items():
        print(f"\n== first failure of {n}; input bytes:\n{buf}\n{tb}")
    return 1 if any(fails.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
