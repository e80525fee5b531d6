#!/usr/bin/env bash
# Size limits: no .h/.cc/.py file under sim tuning studies cli python util above 450 lines, and no
# C++ function body above 100 lines (from the line of its opening brace to that of its closing one).
#
# Today's excess is recorded in scripts/size-debt.txt, one item a line with its current length:
#   cli/report_command.cc 1080                 (a file)
#   cli/report_command.cc:RunReport 140        (a function of that file)
# Fails only if an item not in the list is above a limit, or a listed item grew beyond its recorded
# length; notes the listed items that shrank, are now within the limits or are gone (edit the list).
# Usage: check-sizes.sh [--write-debt] [SRC]   (--write-debt rewrites the list from the code as it is)
#
# The function parser is pragmatic: comments, string/char literals (raw strings too) and
# preprocessor lines are blanked, then every `{` is classified from the text since the previous
# `;`, `{` or `}`: a namespace or extern "C" block, a class/struct/union body (its inline member
# functions are measured too, named Class::member), or a function body (the text holds `(...)`, and
# no `=` outside parentheses, so lambdas assigned at namespace level and initialisers are not
# functions). Braces of a constructor's member initialisers (`: a_{1}, b_{2} {`) are skipped.
# Overloads of one name in one file are told apart by order of appearance: Name, Name#2, ...
set -euo pipefail
write=0
if [ "${1:-}" = "--write-debt" ]; then write=1; shift; fi
cd "${1:-$(dirname "$0")/..}"
exec python3 - "$write" <<'PY'
import os
import re
import sys

FILE_LIMIT = 450
FUNCTION_LIMIT = 100
DIRS = ["sim", "tuning", "studies", "cli", "python", "util"]
DEBT = "scripts/size-debt.txt"
write = sys.argv[1] == "1"


def blank(text):
    """Comments, literals and preprocessor lines replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(text)
    line_start = True
    while i < n:
        c = text[i]
        if c == "\n":
            out.append(c)
            i += 1
            line_start = True
            continue
        if line_start and c in " \t":
            out.append(c)
            i += 1
            continue
        if line_start and c == "#":  # a directive, with its continuation lines
            while i < n and text[i] != "\n":
                if text[i] == "\\" and i + 1 < n and text[i + 1] == "\n":
                    out.append(" \n")
                    i += 2
                    continue
                out.append(" ")
                i += 1
            continue
        line_start = False
        if text.startswith("//", i):
            while i < n and text[i] != "\n":
                out.append(" ")
                i += 1
            continue
        if text.startswith("/*", i):
            end = text.find("*/", i + 2)
            end = n if end < 0 else end + 2
            out.append(re.sub(r"[^\n]", " ", text[i:end]))
            i = end
            continue
        if c == '"':
            # a raw string: R"delim( ... )delim", with an optional L/u/U/u8 prefix before R
            m = re.search(r"(?:^|[^\w])(?:L|u8|u|U)?R$", text[max(0, i - 4):i])
            if m:
                paren = text.find("(", i)
                delim = text[i + 1:paren]
                end = text.find(")" + delim + '"', paren)
                end = n if end < 0 else end + len(delim) + 2
            else:
                end = i + 1
                while end < n and text[end] not in '"\n':
                    end += 2 if text[end] == "\\" else 1
                end = min(end + 1, n)
            out.append('"' + re.sub(r"[^\n]", " ", text[i + 1:end - 1]) + '"')
            i = end
            continue
        if c == "'":
            # a digit separator (1'000'000, 0xFF'FF) when the token before it starts with a digit
            m = re.search(r"[\w.]*$", text[max(0, i - 64):i])
            if m.group(0)[:1].isdigit():
                out.append(c)
                i += 1
                continue
            end = i + 1
            while end < n and text[end] not in "'\n":
                end += 2 if text[end] == "\\" else 1
            end = min(end + 1, n)
            out.append("'" + " " * (end - i - 2) + "'")
            i = end
            continue
        out.append(c)
        i += 1
    return "".join(out)


def strip_template(header):
    """The header without a leading `template <...>` (nested angle brackets allowed)."""
    while True:
        m = re.match(r"\s*template\s*<", header)
        if not m:
            return header
        depth, j = 1, m.end()
        while j < len(header) and depth:
            depth += {"<": 1, ">": -1}.get(header[j], 0)
            j += 1
        header = header[j:]


def top_level(header):
    """The header with everything inside parentheses removed."""
    out, depth = [], 0
    for c in header:
        if c == "(":
            depth += 1
        elif c == ")":
            depth = max(depth - 1, 0)
        elif depth == 0:
            out.append(c)
    return "".join(out)


def function_name(header):
    m = re.search(r"((?:[\w~]+\s*::\s*)*)operator\s*(\(\s*\)|\[\s*\]|new\b|delete\b|[^\s(]+)", header)
    if m:
        return re.sub(r"\s+", "", m.group(1) + "operator" + m.group(2))
    angle = 0
    for j, c in enumerate(header):
        if c == "<":
            angle += 1
        elif c == ">":
            angle = max(angle - 1, 0)
        elif c == "(" and angle == 0:
            before = re.sub(r"<[^<>()]*>\s*::", "::", header[:j].rstrip())
            m = re.search(r"~?[\w]+(?:\s*::\s*~?[\w]+)*$", before)
            return re.sub(r"\s+", "", m.group(0)) if m else "?"
    return "?"


def classify(header):
    """('ns'|'class'|'func'|'init'|'other', name) for the `{` that ends this header."""
    h = re.sub(r"\b(?:public|private|protected)\s*:(?!:)", " ", header)
    h = re.sub(r"\[\[.*?\]\]", " ", h)
    h = strip_template(h).strip()
    if re.search(r"\bnamespace\b", h) or re.match(r'extern\s*"', h):
        return "ns", ""
    m = re.match(r"(?:class|struct|union)\b(?:\s+alignas\s*\([^)]*\))?\s*(\w*)", h)
    if m:
        return "class", m.group(1)
    if re.match(r"enum\b", h) or "(" not in h:
        return "other", ""
    top = re.sub(r"\boperator\s*[^\s(]+", " ", top_level(h))
    if re.search(r"(?<![=<>!])=(?!=)", top):
        return "other", ""
    # a member's brace initialiser inside a constructor's initialiser list: `Foo() : a_{` or
    # `Foo() : a_{1}, b_{`: after `) :`, the text before the `{` ends with a name, not `)` or `}`
    if re.search(r"\)\s*(?:noexcept\s*)?:(?!:)", h) and re.search(r"[\w>]$", h) \
            and not re.search(r"\b(?:const|override|final|noexcept|mutable|try)$", h):
        return "init", ""
    return "func", function_name(h)


def functions(text):
    """(name, first line, last line) of every function body found."""
    code = blank(text)
    stack = []  # [kind, name, line of the `{`]
    header = []
    found = []
    line = 1
    for c in code:
        if c == "\n":
            line += 1
        outer = all(k in ("ns", "class") for k, _, _ in stack)
        if c == "{":
            if outer:
                kind, name = classify("".join(header))
                if kind == "class":
                    name = name or "?"
                if kind == "init":
                    header.append("{")
                else:
                    header = []
                stack.append([kind, name, line])
            else:
                stack.append(["other", "", line])
        elif c == "}":
            if not stack:
                continue
            kind, name, start = stack.pop()
            if kind == "func":
                classes = [n for k, n, _ in stack if k == "class"]
                found.append(("::".join(classes + [name]), start, line))
            if kind == "init":
                header.append("}")
            elif all(k in ("ns", "class") for k, _, _ in stack):
                header = []
        elif outer:
            if c == ";":
                header = []
            else:
                header.append(c)
    return found


def measure():
    """{item: length} of every file and function above its limit."""
    over = {}
    for top in DIRS:
        for root, dirs, files in os.walk(top):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for f in sorted(files):
                if not f.endswith((".h", ".cc", ".py")):
                    continue
                path = os.path.join(root, f)
                with open(path, encoding="utf-8", errors="replace") as fh:
                    text = fh.read()
                lines = text.count("\n") + (0 if text.endswith("\n") or not text else 1)
                if lines > FILE_LIMIT:
                    over[path] = lines
                if f.endswith(".py"):
                    continue
                seen = {}
                for name, first, last in functions(text):
                    seen[name] = seen.get(name, 0) + 1
                    key = name if seen[name] == 1 else "%s#%d" % (name, seen[name])
                    length = last - first + 1
                    if length > FUNCTION_LIMIT:
                        over["%s:%s" % (path, key)] = length
    return over


over = measure()
if write:
    with open(DEBT, "w") as fh:
        fh.write("# Size debt: items above the limits of scripts/check-sizes.sh (files above %d lines,\n"
                 "# functions above %d), each with its length when recorded; it may only shrink.\n"
                 "# Regenerate with: bash scripts/check-sizes.sh --write-debt\n" % (FILE_LIMIT, FUNCTION_LIMIT))
        for item in sorted(over, key=lambda k: (k.split(":")[0], ":" in k, k)):
            fh.write("%s %d\n" % (item, over[item]))
    print("check-sizes: wrote %s (%d items)" % (DEBT, len(over)))
    sys.exit(0)

debt = {}
if os.path.exists(DEBT):
    with open(DEBT) as fh:
        for number, raw in enumerate(fh, 1):
            raw = raw.split("#", 1)[0].strip() if raw.lstrip().startswith("#") else raw.strip()
            if not raw:
                continue
            parts = raw.rsplit(None, 1)
            if len(parts) != 2 or not parts[1].isdigit():
                print("%s:%d: not `item length`: %s" % (DEBT, number, raw))
                sys.exit(1)
            debt[parts[0]] = int(parts[1])

bad = 0
for item in sorted(over):
    limit = FUNCTION_LIMIT if ":" in item else FILE_LIMIT
    what = "function" if ":" in item else "file"
    if item not in debt:
        print("%s: %s is %d lines, above %d (and not in %s)" % (item, what, over[item], limit, DEBT))
        bad = 1
    elif over[item] > debt[item]:
        print("%s: %s grew to %d lines, above its recorded %d (limit %d)" % (item, what, over[item], debt[item], limit))
        bad = 1
    elif over[item] < debt[item]:
        print("note: %s shrank to %d lines (recorded %d): lower it in %s" % (item, over[item], debt[item], DEBT))
for item in sorted(debt):
    if item not in over:
        path = item.split(":")[0]
        state = "is now within the limit" if os.path.exists(path) else "is gone"
        print("note: %s %s: remove from size-debt.txt" % (item, state))
if bad:
    sys.exit(1)
print("sizes: no file above %d lines, no function above %d, beyond the %d items of %s"
      % (FILE_LIMIT, FUNCTION_LIMIT, len(debt), DEBT))
PY
