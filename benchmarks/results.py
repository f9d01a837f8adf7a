"""A benchmark's result as JSON in ``benchmarks/results/NAME.json``: what was timed, the date,
the machine (processor, cores, system, Python), its load average when the run ended (other
work slows every figure) and the figures ({label: value} in ``unit``); and, where a benchmark
splits a figure into parts, the breakdown ({what: {part: value}}, each with its unit in its name).
The docs build draws its plots from these committed files and never runs a benchmark."""

import datetime
import json
import os
import platform
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def machine() -> str:
    """The machine in one line: processor, number of cores, system, Python."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def write_result(name: str, what: str, figures: dict, unit: str = "time [s]",
                 breakdown: dict | None = None) -> Path:
    """Write (replace) the result of benchmark ``name`` and return its path. ``breakdown``:
    {what: {part: value}}, kept beside the figures (the docs draw the figures only)."""
    RESULTS.mkdir(exist_ok=True)
    doc = {"benchmark": name, "what": what, "date": datetime.date.today().isoformat(),
           "machine": machine(), "load_average": round(os.getloadavg()[0], 2), "command": " ".join(["benchmarks/" + Path(sys.argv[0]).name,
                                                      *sys.argv[1:]]),
           "unit": unit, "figures": {k: float(v) for k, v in figures.items()}}
    if breakdown:
        doc["breakdown"] = {what: {k: float(v) for k, v in parts.items()}
                            for what, parts in breakdown.items()}
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {path.relative_to(RESULTS.parent.parent)}")
    return path
