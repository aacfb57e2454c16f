"""report.html in headless Chromium: the success plot and the rollout video must load."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest

pytestmark = pytest.mark.slow


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if shutil.os.path.exists("/usr/bin/chromium") else None


def test_report_plot_and_video_load_in_chromium(ppo_run, tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("no Chromium found (apt-get install -y chromium; .ci/run installs it)")
    report = ppo_run.report_path
    assert report is not None
    cmd = [
        browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
        "--allow-file-access-from-files", "--autoplay-policy=no-user-gesture-required",
        "--virtual-time-budget=15000", "--dump-dom", report.as_uri(),
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    m = re.search(r"<html[^>]*>", p.stdout)
    assert m, p.stdout[:500]
    root = m.group(0)
    # set by the report's own script from img.naturalWidth and video.readyState
    images = re.search(r'data-images="(\d+):(\d+)"', root)
    videos = re.search(r'data-videos="(\d+):(\d+)"', root)
    assert images and videos, root
    assert images.group(1) == images.group(2) == "1", root  # the success plot, naturalWidth > 0
    # the final rollout and the one recorded during training, readyState >= HAVE_CURRENT_DATA
    assert videos.group(1) == videos.group(2) == "2", root
    assert 'data-media-ok="true"' in root, root
    # and the page shows what a reader needs
    dom = p.stdout
    for text in ("Instruction:", "Reward code", "Validation", "Prompt", "Success rate"):
        assert text in dom, text
