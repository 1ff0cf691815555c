"""Are the plans bit-identical to a git revision's? The pipeline run side by side on the
same scenarios, seeds and algorithms with this tree's code and REV's code; prints, per
case, whether plan.json (without its timing fields) and every mission file match.

    .venv/bin/python bench/plan_identity.py [--base main] [--scenarios paper-case1,paper-case2]
        [--algorithms mp-cgwo,cgwo,gwo,mp-gwo,pso,de]

Use it around a refactor that must not change plans (docs/architecture.md); exit 1 when
any case differs. REV's code is taken with `git archive` into a temporary directory, and
each side runs in its own interpreter (the same Python) with its tree first on the path.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

RUN = r"""
import hashlib, json, sys
from pathlib import Path
from api.pipeline import TIMING_FIELDS, run_pipeline
from gcs_planner.scenario import load_scenario
root, out = Path(sys.argv[1]), {}
for case in sys.argv[2:]:
    name, alg = case.split(":")
    o = run_pipeline(load_scenario(root / "scenarios" / f"{name}.json"), algorithm=alg,
                     plot=False)
    doc = json.loads(o.files["plan.json"])
    for key in TIMING_FIELDS:
        doc.pop(key, None)
    out[case] = {"plan.json": hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest(),
                 **{k: hashlib.sha256(v).hexdigest() for k, v in o.files.items()
                    if k != "plan.json"}}
print(json.dumps(out))
"""


def digests(tree: Path, cases: list[str]) -> dict[str, dict[str, str]]:
    done = subprocess.run([sys.executable, "-c", RUN, str(tree), *cases], cwd=tree,
                          env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"},
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="main")
    parser.add_argument("--scenarios", default="paper-case1,paper-case2")
    parser.add_argument("--algorithms", default="mp-cgwo,cgwo,gwo,mp-gwo,pso,de")
    args = parser.parse_args()
    cases = [f"{s}:{a}" for s in args.scenarios.split(",") for a in args.algorithms.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "archive", args.base], cwd=ROOT, capture_output=True,
                                 check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        base = digests(Path(tmp), cases)
    mine = digests(ROOT, cases)
    differ = 0
    for case in cases:
        files = sorted(set(base[case]) | set(mine[case]))
        bad = [f for f in files if base[case].get(f) != mine[case].get(f)]
        differ += bool(bad)
        print(f"{case:24s} {'identical' if not bad else 'DIFFERS: ' + ', '.join(bad)}"
              f" ({len(files)} files)")
    print(f"{len(cases) - differ} of {len(cases)} cases bit-identical to {args.base}")
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
