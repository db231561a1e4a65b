#!/usr/bin/env python3
"""The function-length check (check_function_length.py) fails when it should and names what it
finds: run on a small source tree made from function_length_fixture.cpp (one 90-line function,
braces in literals, comments and preprocessor lines around it) and on variants written here, and
pinned against universal-ctags, an independent parser, over the project's own sources: every
function ctags finds ends where the checker says it ends.

usage: test_check_function_length.py <ctags> <source dir>
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
CHECKER = os.path.join(HERE, "check_function_length.py")
FIXTURE = os.path.join(HERE, "function_length_fixture.cpp")
CTAGS = None
TOP = None

sys.path.insert(0, HERE)
import check_function_length  # noqa: E402


def run_checker(top, *extra):
    result = subprocess.run([sys.executable, CHECKER, top, *extra], capture_output=True, text=True)
    return result.returncode, result.stdout + result.stderr


def fixture_lines():
    with open(FIXTURE, encoding="utf-8") as f:
        return f.read().split("\n")


def signature_and_length(lines, signature):
    """The 1-based line of the signature and the count of lines up to the `}` at column 0 that
    closes it: what the checker must report, counted here by the fixture's layout alone."""
    start = next(k for k, text in enumerate(lines) if text.startswith(signature)) + 1
    close = next(k for k in range(start, len(lines)) if lines[k] == "}") + 1
    return start, close - start - 1


def filler(count, indent="  "):
    return [f"{indent}total += {k};" for k in range(count)]


class CheckerOnFixture(unittest.TestCase):

    def setUp(self):
        self.top = tempfile.mkdtemp(prefix="function-length-")
        os.makedirs(os.path.join(self.top, "clients", "fixture"))
        os.makedirs(os.path.join(self.top, "service"))
        self.path = os.path.join(self.top, "clients", "fixture", "fixture.cpp")

    def tearDown(self):
        shutil.rmtree(self.top)

    def write(self, lines, path=None):
        with open(path or self.path, "w", encoding="utf-8") as f:
            f.write("\n".join(lines))

    def test_a_long_function_without_a_reason_fails_naming_file_line_and_name(self):
        lines = fixture_lines()
        start, length = signature_and_length(lines, "void long_without_reason(")
        self.assertEqual(length, 90)
        self.write(lines)
        code, out = run_checker(self.top)
        self.assertEqual(code, 1, out)
        self.assertIn(f"clients/fixture/fixture.cpp:{start}: long_without_reason: 90 lines (more than 80)", out)
        # Only the long one: the constructor with brace initialisers and the short function pass.
        self.assertEqual(len(re.findall(r"without a `// Long", out)), 1, out)
        self.assertIn("1 sources, 3 functions", out)

    def test_a_reason_above_the_signature_passes(self):
        lines = fixture_lines()
        start, _ = signature_and_length(lines, "void long_without_reason(")
        lines[start - 1:start - 1] = ["// Writes the fixture's text.",
                                      "// Long: a table of ninety rows, one line each, read top to bottom."]
        self.write(lines)
        code, out = run_checker(self.top, "--list")
        self.assertEqual(code, 0, out)
        self.assertIn(f"clients/fixture/fixture.cpp:{start + 2}: long_without_reason: 90 lines, with a reason", out)

    def test_a_reason_on_the_first_body_line_passes(self):
        lines = fixture_lines()
        start, _ = signature_and_length(lines, "void long_without_reason(")
        lines.insert(start, "  // Long: a table of ninety rows, one line each.")
        self.write(lines)
        code, out = run_checker(self.top)
        self.assertEqual(code, 0, out)

    def test_a_reason_must_say_something_and_stand_directly_above(self):
        lines = fixture_lines()
        start, _ = signature_and_length(lines, "void long_without_reason(")
        self.write(lines[:start - 1] + ["// Long:"] + lines[start - 1:])
        self.assertEqual(run_checker(self.top)[0], 1)
        self.write(lines[:start - 1] + ["// Long: a table.", ""] + lines[start - 1:])
        self.assertEqual(run_checker(self.top)[0], 1)

    def test_the_limit_is_eighty_body_lines(self):
        for count, expected in ((80, 0), (81, 1)):
            self.write(["int sum() {", "  int total = 0;"] + filler(count - 2) + ["  return total;", "}", ""])
            code, out = run_checker(self.top)
            self.assertEqual(code, expected, out)
        self.assertIn("clients/fixture/fixture.cpp:1: sum: 81 lines", out)

    def test_members_constructors_operators_and_lambdas_are_functions(self):
        self.write([
            "namespace a {", "class Plant {", " public:", "  Plant(int n)", "      : n_{n},", "        m_(n) {",
            *filler(81, "    "), "  }", "  int operator()(int x) const {", *filler(81, "    "), "  }",
            "  template <class T>", "  T scaled(T x) const noexcept {", *filler(81, "    "), "  }", "", " private:",
            "  int n_, m_;", "};", "", "int Plant::run() {", "  auto step = [&](int k) -> int {",
            *filler(81, "    "), "  };", "  return step(1);", "}", "}  // namespace a", ""
        ])
        code, out = run_checker(self.top)
        self.assertEqual(code, 1, out)
        for name, line in (("Plant", 4), ("operator()", 89), ("scaled", 172), ("Plant::run", 261),
                           ("lambda in Plant::run", 262)):
            self.assertIn(f"clients/fixture/fixture.cpp:{line}: {name}: ", out)
        self.assertIn("5 functions", out)
        self.assertIn("5 long without a reason", out)  # Plant::run too: 84 lines, the lambda's 81 in them

    def test_an_allow_list_entry_passes_and_a_stale_one_fails(self):
        self.write(fixture_lines())
        allow = os.path.join(self.top, "allow.txt")
        with open(allow, "w", encoding="utf-8") as f:
            f.write("# transition\nclients/fixture/fixture.cpp long_without_reason  # someone else's\n")
        code, out = run_checker(self.top, "--allow", allow)
        self.assertEqual(code, 0, out)
        self.assertIn("allowed for now", out)
        with open(allow, "a", encoding="utf-8") as f:
            f.write("clients/fixture/fixture.cpp short_function  # not long\n")
        code, out = run_checker(self.top, "--allow", allow)
        self.assertEqual(code, 1, out)
        self.assertIn(f"{allow}:3: clients/fixture/fixture.cpp short_function: not a long function", out)


class CheckerAgreesWithCtags(unittest.TestCase):

    def test_every_function_ctags_finds_ends_where_the_checker_says(self):
        result = subprocess.run([
            CTAGS, "-x", "--_xformat=%F %n %e %N", "--kinds-c++=f", "--kinds-c=f", "--fields=+ne", "--languages=C,C++",
            "-R", "service", "clients"
        ],
                                cwd=TOP,
                                capture_output=True,
                                text=True,
                                check=True)
        ends = {}
        for path in check_function_length.sources(TOP):
            rel = os.path.relpath(path, TOP)
            with open(path, encoding="utf-8") as f:
                ends[rel] = {close for _, _, _, close in check_function_length.functions(f.read())}
        compared = 0
        for row in result.stdout.splitlines():
            rel, _, end, name = row.split(None, 3)
            if not end.isdigit():
                continue
            compared += 1
            self.assertIn(int(end), ends.get(rel, set()), f"{rel}: ctags' {name} ends at {end}")
        self.assertGreater(compared, 500, result.stdout[:2000])


if __name__ == "__main__":
    CTAGS, TOP = sys.argv[1], sys.argv[2]
    unittest.main(argv=sys.argv[:1], verbosity=2)
