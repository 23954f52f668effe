#!/usr/bin/env python3
"""Import cycles between the modules of a crate's src/ (non-test code, comments skipped).

    scripts/module-cycles.py bridge/src sitl-plant/src ...

A module is a file (foo.rs or foo/mod.rs); an edge is a `crate::a::b` or `super::x` path in
its code, resolved to the deepest module that exists (a path to an item of the crate root
counts as an edge to the root). A parent's own paths into its children (`child::x`, the
module declarations and re-exports) are not edges unless `--strict` is given; with it, a
child that uses its parent's types shows as a cycle. Exit status 1 when a cycle exists.
"""
import os
import re
import sys


def modules(src):
    mods = {}
    for dp, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs"):
                continue
            p = os.path.join(dp, f)
            rel = os.path.relpath(p, src)[:-3]
            parts = rel.split(os.sep)
            if parts[-1] == "mod":
                parts = parts[:-1]
            if parts in (["lib"], ["main"]):
                parts = []
            text = open(p).read()
            cut = text.find("#[cfg(test)]")
            if cut >= 0:
                text = text[:cut]
            text = "\n".join(l for l in text.splitlines() if not l.strip().startswith("//"))
            mods[tuple(parts)] = text
    return mods


def resolve(mods, path):
    while path and path not in mods:
        path = path[:-1]
    return path


def edges(mods):
    out = {m: set() for m in mods}
    for m, text in mods.items():
        for hit in re.findall(r"crate((?:::\w+)+)", text):
            t = resolve(mods, tuple(hit.split("::")[1:]))
            out[m].add(t)
        for hit in re.findall(r"(?<![:\w])((?:super::)+)(\w+)", text):
            ups = hit[0].count("super::")
            base = m[: len(m) - ups] if ups <= len(m) else ()
            out[m].add(resolve(mods, base + (hit[1],)))
        # Braced groups: `use super::{a, b}` and `use crate::{a, b}`.
        for hit in re.findall(r"use ((?:super::)+|crate::)\{([^}]*)\}", text):
            base = () if hit[0] == "crate::" else m[: len(m) - hit[0].count("super::")]
            for name in re.findall(r"\b(\w+)", hit[1]):
                out[m].add(resolve(mods, base + (name,)))
        # Paths through a child module (`child::Item`, `pub use child::...`): counted with
        # --strict only, where a child using its parent's types then shows as a cycle.
        for c in () if not STRICT else (k for k in mods if len(k) == len(m) + 1 and k[: len(m)] == m):
            if re.search(r"(?<![:\w])" + c[-1] + r"::", text):
                out[m].add(c)
    for m in out:
        out[m] = {t for t in out[m] if t != m}
    return out


def cycles(g):
    found, color, stack = [], {}, []

    def dfs(u):
        color[u] = 1
        stack.append(u)
        for v in sorted(g[u]):
            if color.get(v) == 1:
                found.append(stack[stack.index(v):] + [v])
            elif not color.get(v):
                dfs(v)
        stack.pop()
        color[u] = 2

    for m in sorted(g):
        if not color.get(m):
            dfs(m)
    return found


STRICT = "--strict" in sys.argv
status = 0
for src in [a for a in sys.argv[1:] if a != "--strict"]:
    g = edges(modules(src))
    c = cycles(g)
    name = lambda m: "::".join(m) or "crate"
    if c:
        status = 1
        for cyc in c:
            print(f"{src}: cycle " + " -> ".join(name(m) for m in cyc))
    else:
        print(f"{src}: {len(g)} modules, no import cycle")
sys.exit(status)
