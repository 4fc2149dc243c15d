#!/usr/bin/env python3
"""Runs reglab's bad-input catalogue (generate.py) and checks each outcome.

For every case: the exit code is the expected one (2 for bad input); stderr
holds exactly one `reglab: error:` line, it names the culprit (the file or the
argument), contains the case's expected text, and a `fix:` line follows it;
nothing else is printed on stderr (no stack trace, no `reglab: failed`).
Cases with a documented other outcome check that instead.

usage: run.py REGLAB OUT_DIR [AREA]   (exit 0 when every case passes)
"""
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import generate  # noqa: E402


def check_case(reglab, case):
    # only the build tree's plugins, not the user's environment
    env = {k: v for k, v in os.environ.items() if k != "REGLAB_PLUGIN_PATH"}
    try:
        p = subprocess.run([reglab] + case["args"], capture_output=True, timeout=120, env=env)
    except subprocess.TimeoutExpired:
        return ["did not finish within 120 s"]
    err = p.stderr.decode("utf-8", "replace")
    problems = []
    if p.returncode != case["exit"]:
        problems.append(f"exit {p.returncode}, expected {case['exit']}")
    if case["exit"] == 2:
        lines = [l for l in err.splitlines() if l.strip()]
        errors = [l for l in lines if l.startswith("reglab: error:")]
        if len(errors) != 1:
            problems.append(f"{len(errors)} 'reglab: error:' lines, expected 1")
        fixes = [l for l in lines if l.strip().startswith("fix:")]
        if not fixes:
            problems.append("no 'fix:' line")
        warnings = [l for l in lines if l.startswith("[warning]")]
        if len(warnings) != case.get("warnings", 0):
            problems.append(f"{len(warnings)} warning lines, expected {case.get('warnings', 0)}: {warnings[:2]}")
        others = [l for l in lines if l not in errors and l not in fixes and l not in warnings]
        if others:
            problems.append(f"other output on stderr: {others[:3]}")
        if errors and fixes and lines.index(fixes[0]) < lines.index(errors[0]):
            problems.append("the fix comes before the error")
        message = errors[0] if errors else ""
        if case["names"] and case["names"] not in message:
            problems.append(f"the message does not name '{case['names']}'")
        for text in case["contains"]:
            if text not in err:
                problems.append(f"stderr lacks '{text}'")
    check = case.get("check")
    if check and "json_file" in check:
        try:
            with open(check["json_file"], encoding="utf-8") as f:
                result = json.load(f)
            if result.get("pipeline") != check["pipeline"]:
                problems.append(f"result.json pipeline is {result.get('pipeline')!r}")
            json.loads(p.stdout.decode("utf-8"))
        except (OSError, ValueError) as e:
            problems.append(f"result.json or stdout is not valid UTF-8 JSON: {e}")
    if problems:
        problems.append("stderr was: " + err.strip().replace("\n", " | ")[:400])
    return problems


def main():
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    reglab, out = sys.argv[1], sys.argv[2]
    area = sys.argv[3] if len(sys.argv) == 4 else None
    # each area in its own folder, so the areas can run as parallel ctests
    cases = [c for c in generate.generate(os.path.join(out, area or "all")) if area is None or c["area"] == area]
    if not cases:
        sys.exit(f"no cases in area {area}")
    failed = 0
    for case in cases:
        problems = check_case(reglab, case)
        status = "ok  " if not problems else "FAIL"
        print(f"{status} [{case['area']}] {case['name']}")
        for pr in problems:
            print(f"       {pr}")
        failed += bool(problems)
    print(f"{len(cases) - failed}/{len(cases)} cases pass")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
