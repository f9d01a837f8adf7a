"""Exit 1 unless two default-run JSON documents give every verdict the same status."""

import json
import sys


def statuses(path):
    with open(path, encoding="utf-8") as fh:
        doc = json.load(fh)
    return {(c["id"], c.get("scenario"), c.get("variant")): c["status"] for c in doc["checks"]}


a, b = statuses(sys.argv[1]), statuses(sys.argv[2])
differ = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
for k in differ:
    print(f"{'/'.join(x for x in k if x)}: {a.get(k)} ({sys.argv[1]}) vs {b.get(k)} ({sys.argv[2]})")
print(f"{len(a)} verdicts, {len(differ)} with different statuses")
sys.exit(1 if differ or not a else 0)
