#!/usr/bin/env python3
"""Checks that lib/hdrslam's modules include one way (docs/architecture.md "Layers").

A module may include its own headers and those of modules of a lower rank, never one of the same or a higher
rank: that keeps the dependency graph a stack, so each module builds and tests against the ones below it
alone. Usage:
  check_layers.py LIB_HDRSLAM_DIR   exit 1 and one line per offending include, FILE:LINE first
  check_layers.py --self-test       runs the check on a made-up tree with known violations
"""
import pathlib
import re
import sys
import tempfile

# Rank per module directory. Modules of one rank do not include each other (sim and slam; capture, eval and
# export). A new module directory needs a rank here, or the check fails.
RANKS = {
    "util": 0,
    "geometry": 1,
    "io": 2,
    "radiometry": 3,
    "sim": 4, "slam": 4,
    "capture": 5, "eval": 5, "export": 5,
}

# #include "hdrslam/<module>/..." or <hdrslam/<module>/...>; hdrslam/version.h (generated, no module) passes.
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]hdrslam/([^/">]+)/([^">]+)[">]')


def Violations(root):
    """Returns 'FILE:LINE: message' for every include against the ranks under root (lib/hdrslam)."""
    root = pathlib.Path(root)
    found = []
    for path in sorted(p for p in root.rglob("*") if p.suffix in (".h", ".cc") and p.is_file()):
        relative = path.relative_to(root)
        if len(relative.parts) < 2:
            continue  # no module (nothing lives there today)
        module = relative.parts[0]
        if module not in RANKS:
            found.append(f"{path}:1: module '{module}' has no rank in {pathlib.Path(__file__).name}")
            continue
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            match = INCLUDE.match(line)
            if not match or match.group(1) == module:
                continue
            target = match.group(1)
            if target not in RANKS:
                found.append(f"{path}:{number}: includes hdrslam/{target}/{match.group(2)}, "
                             f"a module without a rank")
            elif RANKS[target] >= RANKS[module]:
                found.append(f"{path}:{number}: {module} (rank {RANKS[module]}) includes "
                             f"hdrslam/{target}/{match.group(2)} (rank {RANKS[target]}); includes must "
                             f"point to a lower rank")
    return found


def SelfTest():
    """The check on a tree with one allowed include of each kind and each kind of violation."""
    files = {
        "util/a.h": '#include "hdrslam/util/b.h"\n',                     # same module: fine
        "geometry/a.cc": '#include "hdrslam/util/a.h"\n',                # lower rank: fine
        "capture/a.cc": '#include <hdrslam/slam/a.h>\n#include "hdrslam/version.h"\n',  # fine
        "slam/kernels/a.h": '#include "hdrslam/slam/a.h"\n',             # same module, sub-folder: fine
        "io/bad.h": '// #include "hdrslam/slam/a.h" (a comment)\n#include "hdrslam/radiometry/response.h"\n',
        "slam/bad.cc": '#include "hdrslam/io/a.h"\n  #  include <hdrslam/sim/scene.h>\n',
        "eval/bad.cc": '#include "hdrslam/export/a.h"\n',
        "util/bad.h": '#include "hdrslam/nowhere/a.h"\n',
        "newmodule/a.h": '#include "hdrslam/util/a.h"\n',
    }
    expected = ["eval/bad.cc:1:", "io/bad.h:2:", "newmodule/a.h:1:", "slam/bad.cc:2:", "util/bad.h:1:"]
    with tempfile.TemporaryDirectory() as directory:
        for name, text in files.items():
            path = pathlib.Path(directory, name)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        found = Violations(directory)
        got = sorted(line[len(directory) + 1:].split(" ")[0] for line in found)
    for line in found:
        print(line)
    if got != expected:
        print(f"self-test FAILED: expected violations {expected}, got {got}")
        return 1
    print(f"self-test passed: {len(expected)} violations found, as expected")
    return 0


def main(argv):
    if argv[1:] == ["--self-test"]:
        return SelfTest()
    if len(argv) != 2 or not pathlib.Path(argv[1]).is_dir():
        print(__doc__)
        return 2
    found = Violations(argv[1])
    for line in found:
        print(line)
    if found:
        print(f"{len(found)} include(s) against the layers; ranks: "
              + ", ".join(f"{module} {rank}" for module, rank in RANKS.items()))
        return 1
    print("layers ok: every include points to the same module or a lower rank")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
