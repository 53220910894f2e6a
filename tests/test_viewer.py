"""Real-viewer check: a recording drawn by Rerun's web viewer in headless Chromium.

Runs ``scripts/viewer_check.py`` (in its own process, so that the web
viewer's server ends with it): it writes every controller's run on a circle
to ``logs/viewer_check.rrd``, serves it with Rerun's bundled web viewer,
waits through the DevTools protocol until the viewer has drawn, and checks
the screenshot (kept as ``logs/viewer.png``), stopping at the first screenshot where every check passes. Takes 20-40 s (software
rendering), hence ``slow``; skipped only when no Chromium is installed.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = next((c for c in ("chromium", "chromium-browser", "google-chrome") if shutil.which(c)), None)


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian: apt-get install -y chromium)")
def test_recording_is_drawn_by_the_web_viewer():
    out = ROOT / "logs" / "viewer.png"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "viewer_check.py"), "--out", str(out), "--chromium", CHROMIUM,
         "--timeout", "240", "--until", "pass", "--size", "1200x675"],
        capture_output=True, text=True, timeout=300, cwd=ROOT,
    )
    report = proc.stdout + proc.stderr
    assert proc.returncode == 0, report
    assert "not blank" in report and "MISSING" not in report
    assert out.stat().st_size > 50_000
