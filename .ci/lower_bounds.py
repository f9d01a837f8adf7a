"""The declared lower bounds of pyproject.toml as pip constraints, for CI's lowest-versions jobs.

    python .ci/lower_bounds.py GROUP DIR [PYPROJECT]

writes DIR/constraints.txt (every requirement of GROUP pinned at its lower bound, ``name==X``
for ``name>=X``) and DIR/requirements.txt (what the job installs besides the project itself).
GROUP is

- ``runtime``: the project's dependencies and the test tools (the ``test`` extra without the
  ``reference`` extra it includes), at their lower bounds; installs ``-e .`` and the test tools.
- ``reference``: the independent references of the tests (the ``reference`` extra: python-control
  and the solvers it calls), at their lower bounds; installs ``-e .[test]``, the rest at the
  newest versions (slycot's lowest wheel needs numpy 2, so the two sets cannot share one
  environment with numpy's own lower bound).

A requirement without a ``>=`` lower bound is an error (exit 1): a bound that is not declared
cannot be tested. Bad usage exits 2. PYPROJECT: another pyproject.toml than the project's.
"""

import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_REQUIREMENT = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(\[[^\]]*\])?\s*(.*?)\s*(;.*)?$")


def lower_bound(requirement):
    """(name, version) of ``requirement``'s ``>=`` bound; ValueError where it has none."""
    m = _REQUIREMENT.match(requirement)
    if not m:
        raise ValueError(f"cannot read the requirement {requirement!r}")
    name, spec = m.group(1), m.group(3)
    bounds = [s.strip()[2:].strip() for s in spec.split(",") if s.strip().startswith(">=")]
    if len(bounds) != 1 or not bounds[0]:
        raise ValueError(f"{requirement!r} declares no lower bound (>=)")
    return name, bounds[0]


def groups(project):
    """{"runtime": [...], "reference": [...]} requirement strings of a ``[project]`` table; the
    test extra's self-reference (``<name>[reference]``) is left out of the test tools."""
    name = project["name"]
    extras = project.get("optional-dependencies", {})
    tools = [r for r in extras.get("test", []) if not r.replace(" ", "").startswith(f"{name}[")]
    return {"runtime": list(project.get("dependencies", [])) + tools,
            "reference": list(extras.get("reference", [])), "tools": tools}


def constraints(requirements):
    """The pip constraint lines pinning each requirement at its lower bound."""
    lines = []
    for requirement in requirements:
        name, version = lower_bound(requirement)
        lines.append(f"{name}=={version}")
    return lines


def main(argv):
    if len(argv) not in (2, 3) or argv[0] not in ("runtime", "reference"):
        print("usage: lower_bounds.py runtime|reference DIR [PYPROJECT]", file=sys.stderr)
        return 2
    group, out = argv[:2]
    source = Path(argv[2]) if len(argv) == 3 else ROOT / "pyproject.toml"
    project = tomllib.loads(source.read_text(encoding="utf-8"))["project"]
    chosen = groups(project)
    try:
        pins = constraints(chosen[group])
    except ValueError as exc:
        print(f"lower_bounds: {exc}", file=sys.stderr)
        return 1
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "constraints.txt").write_text("\n".join(pins) + "\n", encoding="utf-8")
    wanted = chosen["tools"] if group == "runtime" else []
    (folder / "requirements.txt").write_text("".join(f"{r}\n" for r in wanted), encoding="utf-8")
    print(f"lower_bounds: {len(pins)} {group} pins -> {folder / 'constraints.txt'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
