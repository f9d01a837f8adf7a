"""Every shell command of the README, run as written, in order, on a fresh copy of the repository
with a fresh ``.venv`` (made by the README's own ``make run``); where the README shows output,
every line it shows must be a line of the real output, and the exit code must be the one it
states (``# exit N`` on the command line; 0 otherwise).

The commands share the suite's cache folder: an entry is keyed by every file of the packages
(the copy's are the suite's) and checked against its seal, so an entry the suite built is the
one the copy would build; each entry is built from nothing at least once by the suite itself
(a new tree has new keys), and tests/test_cache_trust.py builds them in empty folders.

Conventions the README follows (and this parser reads):
- in ```sh blocks every line is a command (``\\`` continues it); a following line that starts
  with ``#`` is output the command prints;
- in ```text blocks a line starting with ``$ `` is a command, the lines after it its output;
- a command containing ``# not run by the README test`` is skipped (the reason follows);
- output lines ``...``, lines containing ``...`` and ``wall time`` lines (speed of the machine)
  are not compared.
"""

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP = "# not run by the README test"
ACTIVATE = ". .venv/bin/activate"


@dataclass
class Command:
    text: str
    expected: list = field(default_factory=list)
    exit_code: int = 0
    line: int = 0

    @property
    def skipped(self):
        return SKIP in self.text


def _exit_code(text):
    match = re.search(r"#\s*exit (\d+)", text)
    return int(match.group(1)) if match else 0


def commands(readme_text):
    """The README's commands, in order, with the output lines it shows for each."""
    out, lang, pending = [], None, None
    lines = readme_text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            lang = None if lang is not None else (line[3:].strip() or "text")
            pending = None
            i += 1
            continue
        if lang == "sh":
            if line.startswith("#"):
                if pending is not None:
                    pending.expected.append(line[1:].strip())
            elif line.strip():
                start = i
                while line.endswith("\\"):
                    i += 1
                    line = line[:-1] + " " + lines[i].strip()
                pending = Command(line, exit_code=_exit_code(line), line=start + 1)
                out.append(pending)
        elif lang == "text":
            if line.startswith("$ "):
                pending = Command(line[2:], exit_code=_exit_code(line), line=i + 1)
                out.append(pending)
            elif pending is not None:
                pending.expected.append(line)
        i += 1
    return out


def compared(expected):
    """The shown output lines that must appear in the real output."""
    return [e.rstrip() for e in expected
            if e.strip() and "..." not in e and not e.lstrip().startswith("wall time")]


def missing_lines(expected, actual):
    """Shown lines that the real output does not contain (as whole lines, trailing blanks
    ignored)."""
    have = {a.rstrip() for a in actual.splitlines()}
    return [e for e in compared(expected) if e not in have]


def test_parser_reads_commands_outputs_exit_codes_and_skips():
    text = ("```sh\nmake run\nmake test   # not run by the README test: recursive\n```\n"
            "```text\n$ tool --x \\\n$ tool two      # exit 3\nline a\n...\nwall time 1 s\n```\n"
            "```sh\ngcc a.c \\\n    -o a\nhead -1 f\n# first line\n```\n")
    cmds = commands(text)
    assert [c.text.split("#")[0].strip() for c in cmds] == [
        "make run", "make test", "tool --x \\", "tool two", "gcc a.c  -o a", "head -1 f"]
    assert [c.skipped for c in cmds] == [False, True, False, False, False, False]
    assert cmds[3].exit_code == 3 and compared(cmds[3].expected) == ["line a"]
    assert cmds[5].expected == ["first line"]


def test_a_wrong_shown_line_is_reported():
    assert missing_lines(["status 0: done", "x = (0.00, 0.00)"], "status 0: done\nx = (-0.00, 0.00)\n") \
        == ["x = (0.00, 0.00)"]
    assert missing_lines(["a", "wall time 9 s", "..."], "a\n") == []


def _fresh_copy(dest):
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for name in files:
        src = ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


@pytest.mark.skipif(shutil.which("make") is None or shutil.which("git") is None,
                    reason="needs make and git")
@pytest.mark.slow
def test_every_readme_command_works_as_written(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    _fresh_copy(repo)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHONPATH"))}
    # The interpreter the suite runs on is the one the fresh .venv is made from.
    from pvs_verify.runtime import cache

    env.update(PVS_VERIFY_CACHE=str(cache.root()),
               PYTHON=str(Path(sys.base_prefix) / "bin" / "python3"),
               PATH=os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                    if ".venv" not in p))
    failures, activated = [], False
    for cmd in commands((repo / "README.md").read_text(encoding="utf-8")):
        if cmd.skipped:
            continue
        if cmd.text.strip() == ACTIVATE:
            activated = True
            continue
        script = (f"{ACTIVATE} && " if activated else "") + cmd.text
        proc = subprocess.run(["bash", "-c", script], cwd=repo, env=env, capture_output=True,
                              text=True, timeout=900)
        where = f"README.md:{cmd.line}: {cmd.text}"
        if proc.returncode != cmd.exit_code:
            failures.append(f"{where}\n  exit {proc.returncode}, README says {cmd.exit_code}\n"
                            f"  stderr: {proc.stderr.strip()[-500:]}")
        missing = missing_lines(cmd.expected, proc.stdout + proc.stderr)
        if missing:
            failures.append(f"{where}\n  shown but not printed:\n    " + "\n    ".join(missing)
                            + "\n  printed:\n    " + "\n    ".join(
                                (proc.stdout + proc.stderr).splitlines()[:60]))
    assert not failures, "\n\n".join(failures)


def test_the_api_example_shown_is_the_file_that_runs():
    """The README shows examples/api.py verbatim (its output is checked with the commands)."""
    example = (ROOT / "examples" / "api.py").read_text(encoding="utf-8")
    assert "```python\n" + example + "```" in (ROOT / "README.md").read_text(encoding="utf-8")

