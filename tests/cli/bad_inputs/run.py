#!/usr/bin/env python3
"""Runs reglab's bad-input catalogue (generate.py) and checks each outcome.

For every case: the exit code is the expected one (2 for bad input); stderr
holds exactly one `reglab: error:` line, it names the culprit (the file or the
argument), contains the case's expected text, and a `fix:` line follows it;
nothing else is printed on stderr (no stack trace, no `reglab: failed`).
Cases with a documented other outcome check that instead (exit 1: one
`reglab: failed:` line with the expected text). Every case also bounds the
command's CPU time and peak memory (wait4); the measurements go to
OUT_DIR/AREA/measured.json.

usage: run.py REGLAB OUT_DIR [AREA]   (exit 0 when every case passes)
"""
import json
import os
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import generate  # noqa: E402


class Finished:
    """A finished command: exit code, output, and what it cost (CPU seconds,
    user + system, and peak resident memory, from wait4)."""

    def __init__(self, returncode, stdout, stderr, wall_s, cpu_s, rss_mb):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr
        self.wall_s, self.cpu_s, self.rss_mb = wall_s, cpu_s, rss_mb


def run_measured(args, env, timeout_s):
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.monotonic()
        p = subprocess.Popen(args, stdout=out, stderr=err, env=env)
        while True:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() - t0 > timeout_s:
                p.kill()
                os.wait4(p.pid, 0)
                return None
            time.sleep(0.005)
        wall = time.monotonic() - t0
        p.returncode = os.waitstatus_to_exitcode(status)  # reaped here: keep Popen from waiting again
        out.seek(0)
        err.seek(0)
        return Finished(p.returncode, out.read(), err.read(), wall, usage.ru_utime + usage.ru_stime,
                        usage.ru_maxrss / 1024.0)


def check_case(reglab, case, measured):
    # only the build tree's plugins, not the user's environment
    env = {k: v for k, v in os.environ.items() if k != "REGLAB_PLUGIN_PATH"}
    p = run_measured([reglab] + case["args"], env, 120)
    if p is None:
        return ["did not finish within 120 s"]
    measured.append({"area": case["area"], "name": case["name"], "exit": p.returncode, "wall_s": round(p.wall_s, 3),
                     "cpu_s": round(p.cpu_s, 3), "rss_mb": round(p.rss_mb, 1), "finding": case.get("finding")})
    err = p.stderr.decode("utf-8", "replace")
    problems = []
    if p.returncode != case["exit"]:
        problems.append(f"exit {p.returncode}, expected {case['exit']}")
    if p.cpu_s > case.get("cpu_s", 5.0):
        problems.append(f"took {p.cpu_s:.2f} s of CPU, the bound is {case.get('cpu_s', 5.0)} s")
    if p.rss_mb > case.get("rss_mb", 300):
        problems.append(f"peaked at {p.rss_mb:.0f} MB, the bound is {case.get('rss_mb', 300)} MB")
    for text in case.get("lacks", []):
        if text in err:
            problems.append(f"stderr holds '{text}'")
    if case["exit"] == 1:
        # a runtime failure ends in one line `reglab: failed: ...` on stderr, whatever
        # the command printed before (run's result with its verdict and reason)
        failed = [l for l in err.splitlines() if l.startswith("reglab: failed:")]
        if len(failed) != 1:
            problems.append(f"{len(failed)} 'reglab: failed:' lines on stderr, expected 1")
        output = err + p.stdout.decode("utf-8", "replace")
        for text in case["contains"]:
            if text not in output:
                problems.append(f"the output lacks '{text}'")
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
    measured = []
    for case in cases:
        problems = check_case(reglab, case, measured)
        status = "ok  " if not problems else "FAIL"
        cost = f" ({measured[-1]['cpu_s']:.2f} s CPU, {measured[-1]['rss_mb']:.0f} MB)" if measured and \
            measured[-1]["name"] == case["name"] else ""
        print(f"{status} [{case['area']}] {case['name']}{cost}")
        for pr in problems:
            print(f"       {pr}")
        failed += bool(problems)
    with open(os.path.join(out, area or "all", "measured.json"), "w") as f:
        json.dump(measured, f, indent=1)
    if measured:
        worst_cpu = max(measured, key=lambda m: m["cpu_s"])
        worst_rss = max(measured, key=lambda m: m["rss_mb"])
        print(f"most CPU: {worst_cpu['cpu_s']:.2f} s ({worst_cpu['name']}); most memory: "
              f"{worst_rss['rss_mb']:.0f} MB ({worst_rss['name']})")
    print(f"{len(cases) - failed}/{len(cases)} cases pass")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
