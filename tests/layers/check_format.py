#!/usr/bin/env python3
"""Every C and C++ source of the project is as clang-format (the repository's .clang-format)
writes it. Fails naming each file that is not, with the first lines that differ; the fix is
`clang-format -i <file>` (docs/testing.md).

usage: check_format.py <clang-format> <source dir>
"""
import difflib
import os
import subprocess
import sys

ROOTS = ("service", "clients", "tests")
ENDINGS = (".cpp", ".hpp", ".h", ".c")


def sources(top, roots=ROOTS):
    """Every C and C++ source below the roots of top, in a stable order."""
    for root in roots:
        for folder, dirs, files in os.walk(os.path.join(top, root)):
            dirs[:] = sorted(d for d in dirs if not d.startswith("."))
            for name in sorted(files):
                if name.endswith(ENDINGS):
                    yield os.path.join(folder, name)


def main():
    clang_format, top = sys.argv[1], sys.argv[2]
    style = "--style=file:" + os.path.join(top, ".clang-format")
    bad = 0
    count = 0
    for path in sources(top):
        count += 1
        with open(path, encoding="utf-8") as f:
            text = f.read()
        formatted = subprocess.run([clang_format, style, path], check=True, capture_output=True,
                                   text=True).stdout
        if formatted == text:
            continue
        bad += 1
        rel = os.path.relpath(path, top)
        diff = difflib.unified_diff(text.splitlines(), formatted.splitlines(), rel, rel + " (formatted)",
                                    lineterm="", n=0)
        print("\n".join(list(diff)[:12]))
    if count == 0:
        print("no sources found below", top)
        return 1
    print(f"{count} sources, {bad} not formatted")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
