import contextlib

import pytest

#: Markers a test gets from the fixtures it uses (the fixture is what needs the tool, or what
#: takes the time: the default run's whole report, some 100-170 s, makes each of its tests slow).
_MARKED_BY_FIXTURE = {"chromium": "browser", "arm_gcc": "needs_arm", "default_report": "slow"}
#: Fixtures computed once per test process, whose tests pytest-xdist keeps on one worker
#: (``--dist loadgroup``) so that each is computed once in a parallel run too.
_GROUPED_BY_FIXTURE = ("default_report", "symbolic_verdicts")


def pytest_collection_modifyitems(config, items):
    """Markers from the fixtures a test uses (:data:`_MARKED_BY_FIXTURE`), the notebook tests
    marked ``notebook`` and ``slow``, the tests of one expensive fixture in one xdist group, and
    the slow tests first (so that a parallel run starts its longest work first and does not end
    on one long test)."""
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        for fixture, marker in _MARKED_BY_FIXTURE.items():
            if fixture in names:
                item.add_marker(marker)
        if item.path.name == "test_notebooks.py":
            item.add_marker("notebook")
            item.add_marker("slow")
        for fixture in _GROUPED_BY_FIXTURE:
            if fixture in names:
                item.add_marker(pytest.mark.xdist_group(fixture))
                break
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(scope="session")
def symbolic_verdicts():
    """Every symbolic verdict on the paper's printed forms, once per session, as the commands
    decide them (kept in the cache once decided: tests/test_cache_trust.py shows a kept verdict
    is the derived one)."""
    from pvs_verify.studies.commands import symbolic_verdicts as decided

    return {v.id: v for v in decided()}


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
        # Two test workers may install at once (chromium on one, the ARM compiler on the
        # other): apt-get waits for the other's dpkg lock instead of failing at once.
        proc = subprocess.run(["apt-get", "-o", "DPkg::Lock::Timeout=600", "install", "-y",
                               "--no-install-recommends", *packages],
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


@contextlib.contextmanager
def sigterm_in_write(marker, when):
    """While it is open: the command line's SIGTERM handler installed, and a real SIGTERM sent
    to this process just ``"before"`` or just ``"after"`` ``os.write`` writes bytes holding
    ``marker`` (a journal's line); on leaving, the handler, ``os.write`` and the stop request
    are as they were."""
    import os
    import signal

    from pvs_verify import cli
    from pvs_verify.runtime import stopping

    real = os.write

    def write(fd, data):
        hit = marker in bytes(data)
        if hit and when == "before":
            os.kill(os.getpid(), signal.SIGTERM)
        n = real(fd, data)
        if hit and when == "after":
            os.kill(os.getpid(), signal.SIGTERM)
        return n

    os.write = write
    previous = signal.signal(signal.SIGTERM, cli._stop_on_signal)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        os.write = real
        stopping.clear_stop()
