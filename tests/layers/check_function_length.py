#!/usr/bin/env python3
"""No function of the service or the clients is longer than 80 lines without a reason
(docs/design.md section 8). Lists every function body in service/ and clients/ (C and C++:
functions, member functions, constructors, lambdas) longer than the limit and fails unless the
function carries a comment line starting with `// Long:` and giving the reason, in the comment
block directly above its signature or on its first body line. An allow-list file may name
functions (path and name) that are long without a reason for now; an entry that no longer names a
long function fails too, so the list only shrinks.

The scanner reads the sources as clang-format writes them (.clang-format at the top of the
repository) but does not rely on indentation: it lexes them (comments, string, character and
raw-string literals, preprocessor lines skipped) and matches braces, classifying each `{` by the
tokens before it: a function's signature (a name, a balanced parameter list, then qualifiers, a
trailing return type or a constructor's initialiser list), a lambda's introducer, a namespace or a
class, or anything else (a block, an initialiser).

usage: check_function_length.py <source dir> [--allow FILE] [--max N] [--list]
"""
import argparse
import os
import re
import sys

import check_format  # the same walk over the sources as the format check

ROOTS = ("service", "clients")
LONG_REASON = re.compile(r"^\s*//\s*Long:\s*\S")

IDENT = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")
NUMBER = re.compile(r"\.?[0-9](?:[eEpP][+-]|'[0-9A-Za-z_]|[0-9A-Za-z_.])*")
RAW_STRING = re.compile(r'(?:u8|u|U|L)?R"([^()\\ \t\n]{0,16})\(')
STRING_PREFIXES = ("u8", "u", "U", "L")
PUNCT2 = ("::", "->", "&&", "||", "==", "!=", "<=", ">=", "<<", "+=", "-=", "*=", "/=", "|=", "&=", "++", "--")
# Words that may stand before a parenthesis without naming a function.
NOT_A_NAME = {"decltype", "alignas", "alignof", "sizeof", "noexcept", "requires", "__attribute__", "static_assert",
              "if", "for", "while", "switch", "catch", "return", "throw", "new", "delete", "typeid"}
# What may follow a function's parameter list before its body.
QUALIFIERS = {"const", "volatile", "noexcept", "override", "final", "try", "&", "&&", "throw"}
LAMBDA_SPECIFIERS = {"mutable", "constexpr", "consteval", "noexcept", "static"}
# After these a `[` opens a lambda, not a subscript.
BEFORE_LAMBDA = {"return", "co_return", "co_yield", "throw", "case", "else", "do"}


class Token:
    __slots__ = ("text", "kind", "line")

    def __init__(self, text, kind, line):
        self.text, self.kind, self.line = text, kind, line

    def __repr__(self):
        return f"{self.text}@{self.line}"


def lex(text):
    """The tokens of a C or C++ source: identifiers, numbers, literals (one token each) and
    punctuation, each with its line; comments and preprocessor lines are dropped."""
    tokens = []
    i, n, line = 0, len(text), 1
    at_line_start = True
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            i += 1
            at_line_start = True
            continue
        if c in " \t\r\f\v":
            i += 1
            continue
        if c == "#" and at_line_start:
            # A preprocessor directive, with its backslash continuations.
            while i < n and text[i] != "\n":
                if text[i] == "\\" and i + 1 < n and text[i + 1] == "\n":
                    line += 1
                    i += 1
                i += 1
            continue
        at_line_start = False
        if text.startswith("//", i):
            while i < n and text[i] != "\n":
                i += 1
            continue
        if text.startswith("/*", i):
            end = text.find("*/", i + 2)
            end = n if end < 0 else end + 2
            line += text.count("\n", i, end)
            i = end
            continue
        raw = RAW_STRING.match(text, i)
        if raw and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            close = ")" + raw.group(1) + '"'
            end = text.find(close, raw.end())
            end = n if end < 0 else end + len(close)
            tokens.append(Token('"raw"', "string", line))
            line += text.count("\n", i, end)
            i = end
            continue
        if c in "\"'":
            start_line = line
            j = i + 1
            while j < n and text[j] != c:
                if text[j] == "\\":
                    j += 1
                elif text[j] == "\n":
                    break  # unterminated on its line: stop here rather than swallow the file
                j += 1
            tokens.append(Token(c + c, "string" if c == '"' else "char", start_line))
            i = j + 1
            continue
        m = IDENT.match(text, i)
        if m:
            word = m.group(0)
            if word in STRING_PREFIXES and m.end() < n and text[m.end()] in "\"'":
                i = m.end()  # the literal's prefix: the literal follows as one token
                continue
            tokens.append(Token(word, "ident", line))
            i = m.end()
            continue
        m = NUMBER.match(text, i)
        if m:
            tokens.append(Token(m.group(0), "number", line))
            i = m.end()
            continue
        two = text[i:i + 2]
        if two in PUNCT2:
            tokens.append(Token(two, "punct", line))
            i += 2
            continue
        tokens.append(Token(c, "punct", line))
        i += 1
    return tokens


def matching(tokens, start, open_text, close_text):
    """Index of the token closing the bracket opened at start, or None when it does not close."""
    depth = 0
    for k in range(start, len(tokens)):
        t = tokens[k].text
        if t == open_text:
            depth += 1
        elif t == close_text:
            depth -= 1
            if depth == 0:
                return k
    return None


def strip_prefix(head):
    """The head without leading access specifiers, template parameter lists and attributes."""
    k = 0
    while k < len(head):
        t = head[k].text
        if t in ("public", "private", "protected") and k + 1 < len(head) and head[k + 1].text == ":":
            k += 2
        elif t == "template" and k + 1 < len(head) and head[k + 1].text == "<":
            end = matching_angle(head, k + 1)
            if end is None:
                break
            k = end + 1
        elif t == "[" and k + 1 < len(head) and head[k + 1].text == "[":
            end = matching(head, k, "[", "]")
            if end is None:
                break
            k = end + 1
        else:
            break
    return head[k:]


def strip_access(head):
    """The head without a leading access specifier (`public:`): the signature starts after it."""
    k = 0
    while k + 1 < len(head) and head[k].text in ("public", "private", "protected") and head[k + 1].text == ":":
        k += 2
    return head[k:]


def matching_angle(tokens, start):
    """Closing `>` of a template parameter or argument list (parentheses nest inside it)."""
    depth, paren = 0, 0
    for k in range(start, len(tokens)):
        t = tokens[k].text
        if t in ("(", "["):
            paren += 1
        elif t in (")", "]"):
            paren -= 1
        elif paren == 0 and t == "<":
            depth += 1
        elif paren == 0 and t == ">":
            depth -= 1
            if depth == 0:
                return k
        elif paren == 0 and t == ">>":
            depth -= 2
            if depth <= 0:
                return k
    return None


def lambda_start(head):
    """Index of the `[` that opens a lambda whose introducer ends the head, or None."""
    for k in range(len(head) - 1, -1, -1):
        if head[k].text != "[":
            continue
        prev = head[k - 1] if k > 0 else None
        if prev is not None and prev.text not in BEFORE_LAMBDA and (prev.kind in ("ident", "number", "string", "char")
                                                                     or prev.text in (")", "]", "[")):
            continue  # a subscript or an attribute, not a lambda
        end = matching(head, k, "[", "]")
        if end is None:
            continue
        j = end + 1
        if j < len(head) and head[j].text == "(":
            close = matching(head, j, "(", ")")
            if close is None:
                continue
            j = close + 1
        while j < len(head) and head[j].text in LAMBDA_SPECIFIERS:
            j += 1
            if j < len(head) and head[j - 1].text == "noexcept" and head[j].text == "(":
                close = matching(head, j, "(", ")")
                if close is None:
                    break
                j = close + 1
        if j < len(head) and head[j].text == "->":
            j = len(head)  # the trailing return type runs to the body
        if j == len(head):
            return k
    return None


def depth0(head, predicate):
    """Indices of the head's tokens outside any bracket that satisfy predicate."""
    out, depth = [], 0
    for k, t in enumerate(head):
        if t.text in ("(", "[", "{"):
            if depth == 0 and predicate(k, t):
                out.append(k)
            depth += 1
        elif t.text in (")", "]", "}"):
            depth -= 1
        elif depth == 0 and predicate(k, t):
            out.append(k)
    return out


def function_signature(head):
    """(name, in an initialiser list) when the head is a function's signature, else None."""
    head = strip_prefix(head)
    if not head:
        return None
    # A parameter list: the first parenthesis outside brackets after a name (or an operator).
    params = None
    operator_name = None
    for k in depth0(head, lambda k, t: t.text in ("(", "operator")):
        if head[k].text == "operator":
            j = k + 1
            if j + 1 < len(head) and head[j].text == "(" and head[j + 1].text == ")":
                j += 2  # operator()
            while j < len(head) and head[j].text != "(":
                j += 1
            if j == len(head):
                return None
            operator_name = "operator" + "".join(t.text for t in head[k + 1:j])
            params = j
            break
        prev = head[k - 1] if k > 0 else None
        if prev is not None and prev.kind == "ident" and prev.text not in NOT_A_NAME:
            params = k
            break
        return None  # a parenthesis that is not a parameter list: an expression or a cast
    if params is None:
        return None
    close = matching(head, params, "(", ")")
    if close is None:
        return None
    if any(t.text == "=" for t in (head[k] for k in depth0(head[:params], lambda k, t: True))):
        if operator_name is None:
            return None  # `T x = f(...)`: an initialiser
    j = close + 1
    in_initialiser_list = False
    while j < len(head):
        t = head[j].text
        if t in QUALIFIERS or t == "__attribute__":
            j += 1
            if j < len(head) and head[j].text == "(":
                end = matching(head, j, "(", ")")
                if end is None:
                    return None
                j = end + 1
        elif t == "->":
            j = len(head)  # a trailing return type runs to the body (or to the initialiser list)
        elif t == ":":
            in_initialiser_list = True
            break
        else:
            return None
    if operator_name is not None:
        k = max(k for k in range(params) if head[k].text == "operator")
        if k >= 2 and head[k - 1].text == "::":
            return qualified_name(head, k - 2) + "::" + operator_name, in_initialiser_list
        return operator_name, in_initialiser_list
    return qualified_name(head, params - 1), in_initialiser_list


def qualified_name(head, end):
    """The qualified name (`ns::Class::name`, `Class::~Class`, `Table<T>::get`) whose last token
    is head[end]; the return type before it is not part of it."""
    parts = []
    k = end
    while k >= 0:
        if head[k].text == ">":  # template arguments of a component
            depth = 0
            while k >= 0:
                depth += {">": 1, ">>": 2, "<": -1}.get(head[k].text, 0)
                k -= 1
                if depth <= 0:
                    break
        if k < 0 or head[k].kind != "ident":
            break
        component = head[k].text
        k -= 1
        if k >= 0 and head[k].text == "~":
            component = "~" + component
            k -= 1
        parts.insert(0, component)
        if k >= 0 and head[k].text == "::":
            k -= 1
            continue
        break
    return "::".join(parts)


class Frame:
    __slots__ = ("kind", "name", "start_line", "open_line", "saved_head")

    def __init__(self, kind, name, start_line, open_line, saved_head):
        self.kind, self.name, self.start_line, self.open_line = kind, name, start_line, open_line
        self.saved_head = saved_head


def ends_block(head):
    """A `{` after these opens a statement block (if, for, else, try, a case label ...)."""
    if not head:
        return True
    last = head[-1].text
    return last in (")", "else", "do", "try", ":", ";")


def functions(text):
    """(name, start line, open line, close line) of every function and lambda body of a source."""
    tokens = lex(text)
    found = []
    stack = [Frame("scope", "", 1, 1, [])]
    head = []
    paren = 0
    i = 0
    while i < len(tokens):
        t = tokens[i]
        if t.text == "{":
            top = stack[-1]
            enclosing = next((f.name for f in reversed(stack) if f.kind in ("function", "lambda")), "")
            lam = lambda_start(head)
            if lam is not None:
                name = "lambda in " + enclosing if enclosing else "lambda"
                stack.append(Frame("lambda", name, head[lam].line, t.line, head + [Token("{}", "punct", t.line)]))
                head, paren = [], 0
                i += 1
                continue
            bare = strip_prefix(head)
            first = bare[0].text if bare else ""
            if top.kind == "scope":
                signature = function_signature(head)
                if signature is not None:
                    name, in_initialiser_list = signature
                    last = head[-1]
                    if in_initialiser_list and (last.kind == "ident" or last.text == ">"):
                        # A member's brace initialiser in a constructor's initialiser list.
                        end = matching(tokens, i, "{", "}")
                        if end is None:
                            break
                        head = head + tokens[i:end + 1]
                        i = end + 1
                        continue
                    start = head[len(head) - len(strip_access(head))].line
                    stack.append(Frame("function", name, start, t.line, []))
                elif first in ("namespace", "extern", "class", "struct", "union", "enum"):
                    stack.append(Frame("scope", "", t.line, t.line, []))
                else:
                    stack.append(Frame("init", "", t.line, t.line, head + [Token("{}", "punct", t.line)]))
            elif first in ("class", "struct", "union") and not any(x.text in ("=", "(") for x in bare):
                stack.append(Frame("scope", "", t.line, t.line, []))  # a local class: its members are scanned
            elif ends_block(head):
                stack.append(Frame("block", "", t.line, t.line, []))
            else:
                stack.append(Frame("init", "", t.line, t.line, head + [Token("{}", "punct", t.line)]))
            head, paren = [], 0
        elif t.text == "}":
            if len(stack) == 1:
                head, paren = [], 0  # an unbalanced brace (a macro's half): ignore it
                i += 1
                continue
            frame = stack.pop()
            if frame.kind in ("function", "lambda"):
                found.append((frame.name, frame.start_line, frame.open_line, t.line))
            if frame.kind in ("lambda", "init"):
                head, paren = frame.saved_head, 0
            else:
                head, paren = [], 0
        elif t.text == ";" and paren == 0:
            head = []
        else:
            if t.text == "(":
                paren += 1
            elif t.text == ")":
                paren = max(0, paren - 1)
            head.append(t)
        i += 1
    return found


def has_reason(lines, start_line, open_line):
    """A `// Long: <reason>` line in the comment block directly above the signature (lines are
    numbered from 1) or in the one that begins the body."""
    k = start_line - 2
    while k >= 0 and lines[k].lstrip().startswith("//"):
        if LONG_REASON.match(lines[k]):
            return True
        k -= 1
    k = open_line
    while k < len(lines) and lines[k].lstrip().startswith("//"):
        if LONG_REASON.match(lines[k]):
            return True
        k += 1
    return False


def sources(top):
    return check_format.sources(top, ROOTS)


def read_allow_list(path):
    """{(path, name): line} from lines `path name...  # why` (blank and # lines skipped)."""
    allowed = {}
    with open(path, encoding="utf-8") as f:
        for number, raw in enumerate(f, 1):
            text = raw.split(" #", 1)[0].strip()
            if not text or text.startswith("#"):
                continue
            parts = text.split(None, 1)
            if len(parts) != 2:
                raise SystemExit(f"{path}:{number}: expected `<path> <function name>  # reason`, got: {raw.strip()}")
            allowed[(parts[0], parts[1].strip())] = number
    return allowed


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("top", help="the source directory (service/ and clients/ are scanned)")
    parser.add_argument("--allow", help="functions long without a reason for now: `path name  # why` lines")
    parser.add_argument("--max", type=int, default=80, help="longest body allowed without a reason (lines)")
    parser.add_argument("--list", action="store_true", help="also list the long functions that give a reason")
    args = parser.parse_args()
    allowed = read_allow_list(args.allow) if args.allow else {}
    used = set()
    count = files = bad = reasoned = 0
    for path in sources(args.top):
        files += 1
        rel = os.path.relpath(path, args.top)
        with open(path, encoding="utf-8") as f:
            text = f.read()
        lines = text.split("\n")
        for name, start, open_line, close in functions(text):
            count += 1
            length = close - open_line - 1  # the body's lines between its braces
            if length <= args.max:
                continue
            if has_reason(lines, start, open_line):
                reasoned += 1
                if args.list:
                    print(f"{rel}:{start}: {name}: {length} lines, with a reason")
                continue
            if (rel, name) in allowed:
                used.add((rel, name))
                print(f"{rel}:{start}: {name}: {length} lines, allowed for now ({args.allow}:{allowed[(rel, name)]})")
                continue
            bad += 1
            print(f"{rel}:{start}: {name}: {length} lines (more than {args.max}) without a `// Long: <reason>` comment")
    stale = sorted(set(allowed) - used)
    for rel, name in stale:
        print(f"{args.allow}:{allowed[(rel, name)]}: {rel} {name}: not a long function without a reason (any more): "
              "remove the entry")
    if files == 0:
        print("no sources found below", args.top)
        return 1
    print(f"{files} sources, {count} functions, {reasoned} long with a reason, {len(used)} allowed for now, "
          f"{bad} long without a reason, {len(stale)} stale allow-list entries")
    return 1 if bad or stale else 0


if __name__ == "__main__":
    sys.exit(main())
