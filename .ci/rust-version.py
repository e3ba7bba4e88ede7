#!/usr/bin/env python3
"""Checks the declared rust-version: no dependency of the workspace asks a newer Rust than the
crates declare (there is one toolchain on a CI machine, so this is read from the manifests,
by `cargo metadata`). Exit 1 with the offenders."""
import json
import subprocess
import sys


def version(v):
    return tuple(int(x) for x in v.split(".")) + (0,) * (3 - len(v.split(".")))


meta = json.loads(subprocess.run(
    ["cargo", "metadata", "--format-version", "1", "--locked"],
    check=True, capture_output=True, text=True).stdout)
members = set(meta["workspace_members"])
ours = {p["name"]: p["rust_version"] for p in meta["packages"] if p["id"] in members}
if any(v is None for v in ours.values()):
    sys.exit(f"a workspace crate declares no rust-version: {ours}")
floor = min(version(v) for v in ours.values())
used = {n["id"] for n in meta["resolve"]["nodes"]}
late = [(p["name"], p["version"], p["rust_version"]) for p in meta["packages"]
        if p["id"] in used and p["id"] not in members and p.get("rust_version")
        and version(p["rust_version"]) > floor]
if late:
    sys.exit(f"dependencies need a newer Rust than the declared {ours}: {late}")
print(f"rust-version {sorted(set(ours.values()))}: every dependency fits")
