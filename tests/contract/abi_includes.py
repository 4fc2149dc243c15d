#!/usr/bin/env python3
"""A plugin sees only the plugin ABI: no file under the given folders includes an
engine header (reglab/engine/...: pipeline, data, sequence, study). Those belong
to libreglab, which a plugin does not link; the headers directly under reglab/
(and the kit's reglab/support/) are what a plugin includes.

usage: abi_includes.py FOLDER...   exit 0 when clean, 1 listing each file:line."""
import pathlib
import re
import sys

ENGINE = re.compile(r'^\s*#\s*include\s*[<"]reglab/engine/')


def main(folders):
    found = []
    checked = 0
    for folder in folders:
        for path in sorted(pathlib.Path(folder).rglob("*")):
            if path.suffix not in (".hpp", ".cpp", ".h", ".cc"):
                continue
            checked += 1
            for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                if ENGINE.match(line):
                    found.append(f"{path}:{n}: {line.strip()}")
    if checked == 0:
        print("abi_includes: no source files under " + " ".join(folders), file=sys.stderr)
        return 2
    for f in found:
        print(f + "  (a plugin includes only reglab/*.hpp and reglab/support/*.hpp)")
    print(f"abi_includes: {checked} files, {len(found)} engine includes")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
