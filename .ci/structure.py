#!/usr/bin/env python3
"""Structure checks of src/ that CI runs (Python 3 standard library only).

1. Long functions: no non-test function of 100 lines or more. A function runs from its `fn` line to the `}` at
   the indent of that line, the body opening at the first line from the `fn` line on that ends in `{` (so a
   signature over several lines counts from its `fn` line); a file is read up to its first `#[cfg(test)]`, and
   files that are only compiled for tests (`#[cfg(test)] mod x;`) are skipped.
2. Module import cycles: the graph of src/'s files, with an edge a -> b when a's non-test code names b by a
   `crate::` path (in a `use` or inline) or a `super::` path; a path goes to the deepest module file it names
   (`crate::dsp::kurtogram::X` -> dsp/kurtogram.rs, `crate::dsp::X` -> dsp/mod.rs). A module's own `mod` and
   `pub use` of its children are not edges, so re-exports make no cycles.

Usage: python3 .ci/structure.py [SRC_DIR]   (default: the src/ of this checkout; exit 1 listing what fails)
       python3 .ci/structure.py --self-test (plants a long function and a cycle in a temporary tree)
"""
import os
import re
import sys
import tempfile

LIMIT = 100
FN_LINE = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?((const|async|unsafe|extern(\s+\"[^\"]*\")?)\s+)*fn\s+(\w+)")
CFG_TEST = re.compile(r"^\s*#\[cfg\(test\)\]")
TEST_MOD = re.compile(r"^\s*#\[cfg\(test\)\]\s*(pub(\([^)]*\))?\s+)?mod\s+(\w+)\s*;")
MOD_DECL = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?mod\s+(\w+)\s*;")
PATH = re.compile(r"\b(crate|super)((?:\s*::\s*(?:super|\w+))+)")
CHAR = re.compile(r"b?'(?:\\[^']{1,10}|[^\\'])'")
RAW = re.compile(r"b?r(#*)\"")
USE = re.compile(r"\buse\s+((?:crate|super)\s*::[^;]*);", re.S)


def rust_files(src):
    for root, dirs, files in os.walk(src):
        dirs.sort()
        for name in sorted(files):
            if name.endswith(".rs"):
                path = os.path.join(root, name)
                yield os.path.relpath(path, src).replace(os.sep, "/"), path


def read_lines(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        return f.read().split("\n")


def module_of(rel):
    """`dsp/envelope.rs` -> ["dsp", "envelope"]; `dsp/mod.rs` -> ["dsp"]; `lib.rs` -> []."""
    parts = rel[:-3].split("/")
    if parts[-1] in ("mod", "lib", "main") and (parts[-1] == "mod" or len(parts) == 1):
        parts = parts[:-1]
    return parts


def test_only_files(src):
    """Files declared as `#[cfg(test)] mod x;` (on one line or on the line after the attribute)."""
    skipped = set()
    for rel, path in rust_files(src):
        lines = read_lines(path)
        here = os.path.dirname(rel)
        # A child of `a/mod.rs` or `lib.rs` lives in `a/`; a child of `a/b.rs` lives in `a/b/`.
        base = here if os.path.basename(rel) in ("mod.rs", "lib.rs", "main.rs") else rel[:-3]
        for i, line in enumerate(lines):
            m = TEST_MOD.match(line)
            if not m and CFG_TEST.match(line) and i + 1 < len(lines):
                m = MOD_DECL.match(lines[i + 1])
            if m:
                name = m.group(m.lastindex)
                for candidate in (f"{name}.rs", f"{name}/mod.rs"):
                    skipped.add(os.path.join(base, candidate).replace(os.sep, "/").lstrip("/"))
    return skipped


def non_test_lines(lines):
    """The lines before the first `#[cfg(test)]`."""
    for i, line in enumerate(lines):
        if CFG_TEST.match(line):
            return lines[:i]
    return lines


def long_functions(src, limit=LIMIT):
    """[(file, line, name, length)] of non-test functions of `limit` lines or more."""
    skipped = test_only_files(src)
    found = []
    for rel, path in rust_files(src):
        if rel in skipped:
            continue
        lines = non_test_lines(read_lines(path))
        for i, line in enumerate(lines):
            m = FN_LINE.match(line)
            if not m or line.rstrip().endswith(";"):
                continue
            indent = len(line) - len(line.lstrip())
            opened = next((j for j in range(i, len(lines)) if lines[j].rstrip().endswith("{")), None)
            if opened is None or any(lines[k].rstrip().endswith(";") for k in range(i, opened)):
                continue  # a declaration without a body (trait method, extern)
            end = next(
                (j for j in range(opened + 1, len(lines))
                 if lines[j].strip() == "}" and len(lines[j]) - len(lines[j].lstrip()) == indent),
                None,
            )
            if end is not None and end - i + 1 >= limit:
                found.append((rel, i + 1, m.group(6), end - i + 1))
    return found


def strip_comments(text):
    """Rust source without comments (line, doc and block comments) and without string literals' contents."""
    out, i, n = [], 0, len(text)
    while i < n:
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("/*", i):
            depth, i = 1, i + 2
            while i < n and depth:
                if text.startswith("/*", i):
                    depth, i = depth + 1, i + 2
                elif text.startswith("*/", i):
                    depth, i = depth - 1, i + 2
                else:
                    i += 1
        elif CHAR.match(text, i):
            i = CHAR.match(text, i).end()
        elif RAW.match(text, i):
            hashes = RAW.match(text, i).group(1)
            j = text.find('"' + hashes, RAW.match(text, i).end())
            out.append('""')
            i = n if j < 0 else j + 1 + len(hashes)
        elif text[i] == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append('""')
            i = j + 1
        else:
            out.append(text[i])
            i += 1
    return "".join(out)


def expand_use(tree):
    """`crate::a::{b, c::{d, e}}` -> ["crate::a::b", "crate::a::c::d", "crate::a::c::e"]."""
    tree = re.sub(r"\s+", "", tree)
    if "{" not in tree:
        return [tree]
    head, rest = tree.split("{", 1)
    body, depth, parts, current = rest[:-1], 0, [], ""
    for ch in body:
        if ch == "," and depth == 0:
            parts.append(current)
            current = ""
            continue
        depth += ch == "{"
        depth -= ch == "}"
        current += ch
    parts.append(current)
    return [p for part in parts if part for p in expand_use(head + part)]


def resolve(module, path, modules):
    """The module file a `crate::`/`super::` path names, or None for a path outside src/'s modules."""
    segments = [s for s in re.split(r"::", path) if s and s not in ("self", "*")]
    segments = [re.sub(r"\s+as\s+\w+$", "", s) for s in segments]
    if segments[0] == "crate":
        at, rest = [], segments[1:]
    else:
        at, rest = list(module), segments
        while rest and rest[0] == "super":
            if not at:
                return None
            at, rest = at[:-1], rest[1:]
    best = modules.get(tuple(at))
    for k in range(1, len(rest) + 1):
        target = modules.get(tuple(at + rest[:k]))
        if target is None:
            break
        best = target
    return best


def import_graph(src):
    """{file: set(files it imports)} over src/'s non-test module files."""
    skipped = test_only_files(src)
    files = {rel: path for rel, path in rust_files(src) if rel not in skipped}
    modules = {tuple(module_of(rel)): rel for rel in files if rel != "main.rs"}
    graph = {}
    for rel, path in files.items():
        code = strip_comments("\n".join(non_test_lines(read_lines(path))))
        module = module_of(rel) if rel != "main.rs" else []
        paths = [p for tree in USE.findall(code) for p in expand_use(tree)]
        paths += [m.group(0) for m in PATH.finditer(USE.sub(" ", code))]
        targets = {resolve(module, re.sub(r"\s+", "", p), modules) for p in paths}
        graph[rel] = {t for t in targets if t and t != rel}
    return graph


def cycles(graph):
    """Strongly connected components of more than one file (Tarjan), each as one cycle through all of them."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(cycle_through(graph, sorted(component)))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def cycle_through(graph, component):
    """One closed path from the component's first file back to it, inside the component (breadth first)."""
    start, members = component[0], set(component)
    previous, queue = {start: None}, [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v] & members):
            if w == start:
                path = [v]
                while previous[path[-1]] is not None:
                    path.append(previous[path[-1]])
                return list(reversed(path)) + [start]
            if w not in previous:
                previous[w] = v
                queue.append(w)
    return component + [start]


def check(src):
    """The report lines of every failure; empty when src/ passes."""
    report = []
    long = long_functions(src)
    if long:
        report.append(f"{len(long)} non-test function(s) of {LIMIT} lines or more (split them):")
        report += [f"  {rel}:{line} fn {name}: {length} lines" for rel, line, name, length in long]
    loops = cycles(import_graph(src))
    if loops:
        report.append(f"{len(loops)} module import cycle(s) (make the modules depend one way):")
        report += ["  " + " -> ".join(loop) for loop in loops]
    return report


def self_test():
    """The checks find a planted long function and a planted cycle, and nothing in their look-alikes."""
    def body(n):
        return "\n".join(f"    let x{i} = {i};" for i in range(n))

    files = {
        "lib.rs": "pub mod a;\npub mod b;\npub mod c;\npub mod d;\n#[cfg(test)]\nmod e;\n",
        # a -> b -> a by `use crate::` and `super::`. c -> d/mod.rs and d/inner.rs -> c make no cycle (a module's
        # `mod` lines are no edges); comments, strings and test code import nothing.
        "a.rs": "use crate::b::{Thing, other::{One, Two}};\n"
        + f"pub fn planted(\n    x: u32,\n) -> u32 {{\n{body(LIMIT - 4)}\n}}\n",
        "b.rs": "/// super::c in a comment is no import\n"
        + "pub fn f() { let _ = ('\"', r#\"crate::c\"#); super::a::planted(1); }\n",
        "c.rs": "use crate::d::Re;\n" + f"pub fn short() {{\n{body(LIMIT - 3)}\n}}\n"
        + f"#[cfg(test)]\nmod tests {{\n    use crate::a;\n    fn long() {{\n{body(LIMIT)}\n    }}\n}}\n",
        "d/mod.rs": "mod inner;\npub struct Re;\npub fn g() { let _ = \"crate::c\"; }\n",
        "d/inner.rs": "use super::super::c;\n",
        "e.rs": f"fn test_only() {{\n{body(LIMIT)}\n}}\nuse crate::a;\n",
    }
    with tempfile.TemporaryDirectory() as tmp:
        for rel, text in files.items():
            os.makedirs(os.path.dirname(os.path.join(tmp, rel)), exist_ok=True)
            with open(os.path.join(tmp, rel), "w") as f:
                f.write(text)
        long = long_functions(tmp)
        assert long == [("a.rs", 2, "planted", LIMIT)], long
        graph = import_graph(tmp)
        assert graph["a.rs"] == {"b.rs"} and graph["b.rs"] == {"a.rs"}, graph
        assert graph["c.rs"] == {"d/mod.rs"} and graph["d/inner.rs"] == {"c.rs"}, graph
        assert graph["d/mod.rs"] == set() and "e.rs" not in graph, graph
        assert cycles(graph) == [["a.rs", "b.rs", "a.rs"]], cycles(graph)
        report = check(tmp)
        assert report[1].startswith("  a.rs:2 fn planted: 100 lines"), report
        assert report[-1] == "  a.rs -> b.rs -> a.rs", report
    print("structure.py self-test: a planted 100-line function and a planted a.rs <-> b.rs cycle are found")


def main():
    if sys.argv[1:] == ["--self-test"]:
        self_test()
        return 0
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    src = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "src")
    report = check(src)
    if report:
        print("\n".join(report))
        return 1
    print(f"structure: no function of {LIMIT} lines or more and no import cycle in {src}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
