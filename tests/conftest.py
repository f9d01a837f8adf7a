import pytest


@pytest.fixture(scope="session")
def symbolic_verdicts():
    """Every symbolic verdict on the paper's printed forms, computed once per session."""
    from derivations.checks import run_all

    return {v.id: v for v in run_all()}


@pytest.fixture(scope="session")
def chromium():
    """Debian's chromium for the browser tests: found, or installed here with apt-get where the
    tests run as root with apt (as on the project's CI machine); else the test is skipped with
    the reason."""
    return debian_tool(("chromium", "chromium-browser"), ("chromium",))


@pytest.fixture(scope="session")
def arm_gcc():
    """Debian's arm-none-eabi-gcc (with newlib's math.h) for the embedded build of the generated
    C: found, or installed with apt-get as root; else the test is skipped with the reason."""
    return debian_tool(("arm-none-eabi-gcc",), ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi"))


@pytest.fixture(scope="session")
def stix_math():
    """Debian's fonts-stix (the OpenType math font STIX Math) for the browser's MathML: its
    file, or installed with apt-get as root; else the test is skipped with the reason."""
    return debian_tool(("/usr/share/fonts/opentype/stix-word/STIXMath-Regular.otf",),
                       ("fonts-stix",))


def debian_tool(commands, packages):
    """The path of the first of ``commands`` found (a command on PATH, or an absolute path of a
    file such as a JavaScript library), installing ``packages`` with apt-get first where the
    tests run as root with apt; else skip the test with the reason."""
    import os
    import shutil
    import subprocess

    def where(c):
        return c if os.path.isabs(c) and os.path.isfile(c) else shutil.which(c)

    def found():
        return next((where(c) for c in commands if where(c)), None)

    if found():
        return found()
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        pytest.skip(f"no {commands[0]}, and apt-get as root is not available to install it")
    try:
        proc = subprocess.run(["apt-get", "install", "-y", "--no-install-recommends", *packages],
                              capture_output=True, text=True, timeout=900,
                              env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"})
    except (OSError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"installing {' '.join(packages)} failed: {exc}")
    if proc.returncode != 0 or not found():
        pytest.skip(f"installing {' '.join(packages)} with apt-get failed: "
                    + (proc.stderr.strip().splitlines() or ["?"])[-1])
    return found()


def sigterm_after(cmd, journal, lines, timeout=120):
    """Start ``cmd`` (unbuffered), send it SIGTERM once ``journal`` has ``lines`` lines, and
    return (exit code, stderr)."""
    import os
    import signal
    import subprocess
    import time

    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and (
            not journal.exists() or len(journal.read_text().splitlines()) < lines):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=timeout)
    return proc.returncode, err
