#!/usr/bin/env python3
"""Checks that the library is a tree of layers, without circles.

1. Layers: every `crate::NAME` path in src/NAME.rs or src/NAME/**.rs is a use
   of top-level module NAME; a use of a module whose layer is above the user's
   is an error (the same layer is fine).
2. No circle between top-level modules: the graph "module A uses module B"
   (any `crate::B` path in A's files) must have no cycle, so two modules of one
   layer cannot use each other either.
3. No circle between files: every `crate::a::b::c` or `super::x` path is
   resolved to the file that defines it (the longest prefix that is a file);
   the graph of files must have no cycle. A file's use of a module it lies
   in, or that lies in it (`super::Item` from a child, a parent's
   `pub use child::…`), is the one exception: Rust's module tree puts a
   child's shared types in its parent, and that edge is the tree itself, not
   a circle.

Paths are read from the code as text: comments are skipped, a use group
gives each of its members (nested, or broken over lines), and `super::`
counts from the file's module, also inside an inline `mod` (a simplification:
a test module's `use super::*` names its own file either way).

The command line's files (src/main.rs, src/cli/) are the top layer of the
binary; `crate::` there is the binary's own crate, so rules 2 and 3 apply to
them among themselves and rule 1 does not. Exits 1 listing the offences.

    scripts/check-layers.py
"""
import re
import sys
from pathlib import Path

# Lowest first. A module may use its own layer and every layer below it.
LAYERS = [
    ["error", "limits"],
    ["cycle", "vehicle", "io"],
    ["plot"],
    ["powertrain", "model"],
    ["sim"],
    ["strategy"],
    ["solver", "analysis"],
    ["convex"],
    ["run"],
    ["report"],
    ["results", "bench", "suite", "score"],
    ["study"],
]
LEVEL = {m: i for i, layer in enumerate(LAYERS) for m in layer}
BINARY = {"main", "cli"}

# A path, and whether it opens a use group (`crate::a::{`): a group's prefix
# is not a use of its own, its members are.
PATH_RE = re.compile(r"\b(crate|super)((?:::[A-Za-z_][A-Za-z0-9_]*)+)(::\{)?")
GROUP_RE = re.compile(r"\b(crate|super)((?:::[A-Za-z_][A-Za-z0-9_]*)*)::\{")


def module_path(path, src):
    """src/a/b.rs → ("a", "b"); src/a/mod.rs → ("a",); src/lib.rs → ()."""
    rel = path.relative_to(src).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "mod" or (len(parts) == 1 and parts[0] in ("lib", "main")):
        parts = parts[:-1]
    return tuple(parts)


def code_text(path):
    """The file's text without comments and doc comments (blanked, so that
    every offset keeps its line)."""
    lines = []
    for line in path.read_text().splitlines():
        if line.lstrip().startswith("//"):
            line = ""
        elif "\"" not in line:
            line = line.split("//")[0]
        lines.append(line)
    return "\n".join(lines)


def segments(path):
    """`a::b::self` → ["a", "b"]."""
    return [s.strip() for s in path.split("::") if s.strip() not in ("", "self")]


def group_members(body):
    """The paths of a use group's body (`b, c::d as e, f::{g, h}`)."""
    out, depth, start = [], 0, 0
    for i, ch in enumerate(body + ","):
        depth += {"{": 1, "}": -1}.get(ch, 0)
        if ch != "," or depth:
            continue
        member, start = body[start:i].strip(), i + 1
        if "{" in member:
            head, inner = member.split("{", 1)
            out += [segments(head) + m for m in group_members(inner[: inner.rindex("}")])]
        elif member:
            out.append(segments(member.split(" as ")[0]))
    return out


def references(text):
    """Every `crate::…` and `super::…` path of a file's code, as (line, root,
    [segments]); a use group, on one line or several (as rustfmt breaks long
    ones), gives one path per member."""
    def line(offset):
        return text.count("\n", 0, offset) + 1

    out = []
    for m in GROUP_RE.finditer(text):
        depth, end = 1, m.end()
        while depth and end < len(text):
            depth += {"{": 1, "}": -1}.get(text[end], 0)
            end += 1
        base, body = segments(m.group(2)), text[m.end() : end - 1]
        out += [(line(m.start()), m.group(1), base + segs) for segs in group_members(body)]
    for m in PATH_RE.finditer(text):
        if not m.group(3):
            out.append((line(m.start()), m.group(1), segments(m.group(2))))
    return out


def main():
    src = Path(__file__).resolve().parent.parent / "src"
    files = sorted(src.rglob("*.rs"))
    mods = {module_path(p, src): p for p in files}
    bad = []
    top_edges = {}
    file_edges = {p: set() for p in files}
    for path in files:
        me = module_path(path, src)
        is_root_file = path.name in ("lib.rs", "main.rs")
        user = "main" if path.name == "main.rs" else (me[0] if me else "lib")
        crate = "bin" if user in BINARY else "lib"
        if crate == "lib" and user != "lib" and user not in LEVEL:
            bad.append(f"{path}: module `{user}` has no layer in scripts/check-layers.py")
            continue
        text = code_text(path)
        lines = text.splitlines()
        for n, root, segs in references(text):
            if root == "crate":
                target = segs
            else:
                # `super` from a/b.rs (module a::b) is a; from a/mod.rs (a) it is the root.
                base = list(me[:-1])
                k = 0
                while k < len(segs) and segs[k] == "super":
                    base = base[:-1]
                    k += 1
                target = base + segs[k:]
            if not target:
                continue
            if crate == "bin" and target[0] not in BINARY:
                continue
            # The file that defines the path: its longest module prefix.
            hit = None
            for j in range(len(target), 0, -1):
                m = tuple(target[:j])
                if m in mods and (crate == "bin") == (m[0] in BINARY):
                    hit = m
                    break
            used_top = target[0]
            if crate == "lib" and user != "lib" and root == "crate":
                if used_top in LEVEL and LEVEL[used_top] > LEVEL[user]:
                    bad.append(f"{path.relative_to(src.parent)}:{n}: `{user}` uses higher `{used_top}`: {lines[n - 1].strip()}")
                if used_top in LEVEL and used_top != user:
                    top_edges.setdefault(user, {}).setdefault(used_top, f"{path.relative_to(src.parent)}:{n}")
            if hit is None or is_root_file:
                continue
            other = mods[hit]
            if other == path:
                continue
            # A child's use of an ancestor module, or a module's use of its
            # own descendants, is the module tree itself.
            if me[: len(hit)] == hit or hit[: len(me)] == me:
                continue
            file_edges[path].add(other)

    def cycles(nodes, edges):
        """Strongly connected components of more than one node (Tarjan)."""
        index, low, on, stack, out = {}, {}, set(), [], []
        counter = [0]

        def visit(v):
            index[v] = low[v] = counter[0]
            counter[0] += 1
            stack.append(v)
            on.add(v)
            for w in sorted(edges.get(v, ())):
                if w not in index:
                    visit(w)
                    low[v] = min(low[v], low[w])
                elif w in on:
                    low[v] = min(low[v], index[w])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))

        sys.setrecursionlimit(10000)
        for v in sorted(nodes):
            if v not in index:
                visit(v)
        return out

    for comp in cycles(top_edges.keys(), {k: set(v) for k, v in top_edges.items()}):
        where = "; ".join(
            f"{a} → {b} ({top_edges[a][b]})" for a in comp for b in comp if b in top_edges.get(a, {})
        )
        bad.append(f"circle between modules {', '.join(comp)}: {where}")
    for comp in cycles(file_edges.keys(), file_edges):
        names = [str(p.relative_to(src.parent)) for p in comp]
        bad.append(f"circle between files: {', '.join(names)}")
    if bad:
        print("\n".join(bad))
        sys.exit(1)
    n_edges = sum(len(v) for v in file_edges.values())
    print(
        f"layers ok: {len(files)} files, no module uses a higher layer; "
        f"no circle between the {len(top_edges)} modules that use others nor between files ({n_edges} uses)"
    )


if __name__ == "__main__":
    main()
