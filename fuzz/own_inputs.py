#!/usr/bin/env python3
"""Prints the inputs of an AFL++ run that descend from the repository's own seeds only.

usage: own_inputs.py QUEUE FILE...

AFL names every queue entry, crash and hang after the queue entries it was made from
(`src:N` or `src:N+M`); the original seeds carry `orig:NAME`. An input whose lineage reaches a
seed named `shared-*` (a file of ../shared/data, which scripts/fuzz.sh feeds to the fuzzer but
never copies into the repository) is left out, and so is one whose lineage cannot be followed.
"""
import os
import re
import sys

queue, files = sys.argv[1], sys.argv[2:]
by_id = {}
for name in os.listdir(queue):
    m = re.match(r"id:(\d+)", name)
    if m:
        by_id[int(m.group(1))] = name
memo = {}


def shared(i):
    """Whether queue entry i descends from a shared seed (or its lineage is broken)."""
    if i not in memo:
        memo[i] = True  # a cycle or a missing parent counts as shared
        name = by_id.get(i, "")
        if "orig:" in name:
            memo[i] = "orig:shared-" in name
        else:
            memo[i] = parents_shared(name)
    return memo[i]


def parents_shared(name):
    """Whether any parent named in `src:` of `name` descends from a shared seed."""
    m = re.search(r"src:([\d+]+)", name)
    return m is None or any(shared(int(p)) for p in m.group(1).split("+"))


for f in files:
    name = os.path.basename(f)
    if "orig:" in name:
        own = "orig:shared-" not in name
    else:
        own = not parents_shared(name)
    if own:
        print(f)
