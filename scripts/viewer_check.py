#!/usr/bin/env python3
"""Real-viewer check: a recording in Rerun's bundled web viewer, in headless Chromium.

    python scripts/viewer_check.py [--rrd FILE] [--out logs/viewer.png] [--copy-to docs/viewer.png]

1. Writes a recording of every controller on the circle R = 10 mm, as
   ``twin reproduce`` does (unless ``--rrd`` names one).
2. Serves it on localhost with Rerun's bundled web viewer
   (:func:`twin.recording.viewer.serve_web_viewer`: the viewer's page from
   ``rerun.serve_web_viewer``, the file from a small HTTP server; the page
   loads the file through ``?url=``).
3. Starts headless Chromium (Debian's ``chromium``; software WebGL through
   SwiftShader, no display needed) and drives it through the DevTools
   protocol over ``--remote-debugging-pipe`` (file descriptors 3 and 4: no
   websocket client, no extra dependency).
4. Waits until the viewer's canvas is shown and the screenshot both passes
   the checks below and stops changing, then saves it (default
   ``logs/viewer.png``).

Checks on the screenshot (1600 x 900 CSS px):

- not blank: grey-level standard deviation and number of distinct colours
  above a floor;
- the blueprint's views are drawn: the colour of every run appears in the
  left column (the XY path view; runs whose path is a dot, a carriage that
  never broke away, are exempt there), in the middle column (the position
  and error time series) and in the right column (the 3-D gantry and the
  command views), and the 3-D gantry's base and carriage colours appear in
  the right column.

Exit code 0 when the checks pass, 1 when they fail (the last screenshot is
still saved, for diagnosis), 2 when Chromium is missing. The run takes
about 15-40 s on two cores (software rendering of the Wasm viewer).
"""

from __future__ import annotations

import argparse
import base64
import fcntl
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
WIDTH, HEIGHT = 1600, 900  # the window, px (--size)

# Chromium in a container: software GL (SwiftShader through ANGLE), no
# sandbox when root, /dev/shm may be small, nothing of a first-run UI.
CHROMIUM_FLAGS = [
    "--headless=new",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--enable-webgl",
    "--ignore-gpu-blocklist",
    "--disable-dev-shm-usage",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-extensions",
    "--disable-background-networking",
    "--mute-audio",
    "--hide-scrollbars",
]


class CheckFailed(Exception):
    """The viewer did not draw what was expected."""


# ------------------------------------------------------------------ DevTools over a pipe


class DevTools:
    """A minimal Chrome DevTools protocol client over ``--remote-debugging-pipe``.

    Chromium reads NUL-terminated JSON commands from its fd 3 and writes
    responses and events to its fd 4.
    """

    def __init__(self, chromium: str, extra_flags: list[str], stderr_path: Path) -> None:
        to_child_r, to_child_w = os.pipe()
        from_child_r, from_child_w = os.pipe()
        # Park the child's ends above fd 10 so that dup2 onto 3 and 4 cannot
        # clobber one with the other.
        hi_r = fcntl.fcntl(to_child_r, fcntl.F_DUPFD_CLOEXEC, 10)
        hi_w = fcntl.fcntl(from_child_w, fcntl.F_DUPFD_CLOEXEC, 10)

        def child_fds() -> None:
            os.dup2(hi_r, 3)
            os.dup2(hi_w, 4)

        self._stderr = open(stderr_path, "wb")
        self.proc = subprocess.Popen(
            [chromium, *CHROMIUM_FLAGS, f"--window-size={WIDTH},{HEIGHT}", *extra_flags, "--remote-debugging-pipe",
             "about:blank"],
            preexec_fn=child_fds,
            close_fds=False,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=self._stderr,
            start_new_session=True,
        )
        for fd in (to_child_r, from_child_w, hi_r, hi_w):
            os.close(fd)
        self._w = os.fdopen(to_child_w, "wb", buffering=0)
        self._r = os.fdopen(from_child_r, "rb", buffering=0)
        self._buf = b""
        self._id = 0
        self.session: str | None = None

    def _recv(self) -> dict:
        while b"\0" not in self._buf:
            chunk = self._r.read(1 << 20)
            if not chunk:
                raise CheckFailed("Chromium closed the DevTools pipe (it crashed or exited); see its stderr log")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method: str, params: dict | None = None, *, session: bool = True) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session and self.session:
            msg["sessionId"] = self.session
        self._w.write(json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._recv()
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise CheckFailed(f"DevTools {method} failed: {reply['error']}")
                return reply.get("result", {})

    def attach_page(self) -> None:
        targets = self.call("Target.getTargets", session=False)["targetInfos"]
        pages = [t for t in targets if t["type"] == "page"]
        if not pages:
            raise CheckFailed("Chromium opened no page")
        res = self.call("Target.attachToTarget", {"targetId": pages[0]["targetId"], "flatten": True}, session=False)
        self.session = res["sessionId"]
        self.call("Page.enable")
        self.call("Runtime.enable")
        self.call(
            "Emulation.setDeviceMetricsOverride",
            {"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False},
        )

    def evaluate(self, expression: str):
        res = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True})
        return res.get("result", {}).get("value")

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"})["data"])

    def close(self) -> None:
        try:
            self.call("Browser.close", session=False)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for f in (self._w, self._r, self._stderr):
            try:
                f.close()
            except OSError:
                pass


# ------------------------------------------------------------------ the recording


def make_demo_recording(path: Path) -> tuple[Path, list[str]]:
    """Every controller on the circle R = 10 mm at the default feed, in one file (as ``twin reproduce`` writes it)."""
    import twin
    from twin.api import DEFAULT_FEED_MM_S, build_path
    from twin.loop.recording import write_recording
    from twin.loop.registry import CONTROLLERS, Design
    from twin.machine.params import GantryParams

    params = GantryParams()
    designs = Design.of(None, params)
    circle = build_path(params, "circle", 10.0)
    trajs, summaries = [], {}
    for c in CONTROLLERS:
        r = twin.run(twin.Machine(params), designs.controller(c), circle)
        traj, summaries[c] = r.trajectory, r.to_dict()
        trajs.append(traj)
    title = f"circle 10 mm at {DEFAULT_FEED_MM_S:g} mm/s"
    write_recording(path, trajs, title=title, params=params, metrics=summaries)
    return path, [t.controller for t in trajs]


def run_info(path: Path) -> dict[str, tuple[tuple[int, int, int], bool]]:
    """Per run in a recording: its colour, and whether its XY path is long enough to be seen."""
    from twin.recording.reader import read_back

    data = read_back(path)
    ref = np.asarray(data["xy/reference"]["Points2D:positions"], dtype=float)
    ref_span = float(np.max(np.ptp(ref, axis=0)))
    out = {}
    for entity, cols in data.items():
        if entity.startswith("x/position/") and not entity.endswith("/reference"):
            run = entity.split("/", 2)[2]
            rgba = int(np.asarray(cols["SeriesLines:colors"]).ravel()[0])
            xy = np.asarray(data[f"xy/{run}"]["Points2D:positions"], dtype=float)
            moved = float(np.max(np.ptp(xy, axis=0))) > 0.2 * ref_span
            out[run] = (((rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255), moved)
    return out


# ------------------------------------------------------------------ image checks


def _near(img: np.ndarray, rgb, tol: int = 40) -> np.ndarray:
    return np.all(np.abs(img.astype(int) - np.array(rgb)) <= tol, axis=-1)


def analyse(png: bytes, runs: dict[str, tuple[tuple[int, int, int], bool]]) -> tuple[bool, list[str], np.ndarray]:
    """Check a screenshot; return (passed, findings, image as (H, W, 3) uint8)."""
    from PIL import Image

    from twin.loop import gantry as recording_gantry

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    findings: list[str] = []
    ok = True
    grey = img.mean(axis=2)
    std = float(grey.std())
    n_colours = int(np.unique(img.reshape(-1, 3)[::7] @ np.array([65536, 256, 1]), return_counts=False).size)
    blank = std < 8.0 or n_colours < 64
    findings.append(f"grey-level std {std:.1f}, {n_colours} distinct colours (sampled): {'BLANK' if blank else 'not blank'}")
    ok &= not blank

    h, w, _ = img.shape
    body = img[int(0.06 * h) : int(0.93 * h)]  # below the top bar, above the time panel
    thirds = {"left (XY path)": body[:, : int(0.37 * w)], "middle (time series)": body[:, int(0.40 * w) : int(0.70 * w)],
              "right (3-D, commands)": body[:, int(0.74 * w) :]}
    for region, sub in thirds.items():
        for name, (rgb, moved) in runs.items():
            count = int(_near(sub, rgb).sum())
            if region.startswith("left") and not moved:
                findings.append(f"{region}: {name} colour {rgb}: {count} px (not required: its path is a dot)")
                continue
            seen = count >= 30
            ok &= seen
            findings.append(f"{region}: {name} colour {rgb}: {count} px {'ok' if seen else 'MISSING'}")
    carriage = int(_near(thirds["right (3-D, commands)"], recording_gantry._X_CARRIAGE_COLOR, 30).sum())
    base = int(_near(thirds["right (3-D, commands)"], recording_gantry._BASE_COLOR, 20).sum())
    seen3d = carriage + base >= 200
    ok &= seen3d
    findings.append(f"right: 3-D gantry base/carriage colours: {base}/{carriage} px {'ok' if seen3d else 'MISSING'}")
    return bool(ok), findings, img


# ------------------------------------------------------------------ main


def find_chromium(explicit: str | None) -> str | None:
    if explicit:
        return explicit if shutil.which(explicit) or Path(explicit).is_file() else None
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    return None


def main(argv: list[str] | None = None) -> int:
    global WIDTH, HEIGHT
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rrd", type=Path, help="recording to show (default: write a demo recording under logs/)")
    ap.add_argument("--out", type=Path, default=ROOT / "logs" / "viewer.png", help="screenshot path")
    ap.add_argument("--copy-to", type=Path, help="also copy the screenshot here when the check passes")
    ap.add_argument("--timeout", type=float, default=120.0, help="give up after this many seconds")
    ap.add_argument("--size", default=f"{WIDTH}x{HEIGHT}", help="the window, WIDTHxHEIGHT px (software rendering"
                    " costs in proportion to its area)")
    ap.add_argument("--until", choices=("stable", "pass"), default="stable",
                    help="stop once every check passes on a screenshot that no longer changes (stable, for a"
                         " clean screenshot), or on the first screenshot where every check passes (pass)")
    ap.add_argument("--chromium", help="Chromium executable (default: chromium on PATH)")
    args = ap.parse_args(argv)
    try:
        WIDTH, HEIGHT = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        ap.error(f"--size must be WIDTHxHEIGHT in px, e.g. 1600x900; got {args.size!r}")

    chromium = find_chromium(args.chromium)
    if chromium is None:
        print("viewer_check: chromium not found; install it (Debian: apt-get install -y chromium)", file=sys.stderr)
        return 2
    t_start = time.monotonic()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    # No sandbox: the page is our own, on localhost, and CI containers (root,
    # or without user namespaces) cannot start Chromium's sandbox.
    profile_dir = tempfile.TemporaryDirectory(prefix="viewer-check-")
    extra = ["--no-sandbox", f"--user-data-dir={profile_dir.name}"]
    stderr_log = args.out.with_suffix(".chromium.log")
    cdp = DevTools(chromium, extra, stderr_log)  # Chromium starts up while the recording is made
    try:
        return _check_viewer(args, cdp, stderr_log, t_start)
    finally:
        cdp.close()
        profile_dir.cleanup()


def _check_viewer(args: argparse.Namespace, cdp: DevTools, stderr_log: Path, t_start: float) -> int:
    if args.rrd is None:
        rrd, names = make_demo_recording(args.out.parent / "viewer_check.rrd")
        print(f"viewer_check: wrote {rrd} ({', '.join(names)})", flush=True)
    else:
        rrd = args.rrd
    runs = run_info(rrd)
    if not runs:
        print(f"viewer_check: {rrd} holds no runs (no x/position/<run> entities)", file=sys.stderr)
        return 1

    from twin.recording.viewer import serve_web_viewer

    viewer = serve_web_viewer(rrd)
    print(f"viewer_check: serving {viewer.url}", flush=True)
    passed, findings, last_png, previous = False, [], None, None
    try:
        cdp.attach_page()
        cdp.call("Page.navigate", {"url": viewer.url})
        deadline = time.monotonic() + args.timeout
        drawn_at = None
        while time.monotonic() < deadline:
            time.sleep(0.5)
            state = cdp.evaluate(
                "(() => { const c = document.getElementById('the_canvas_id');"
                " const t = document.getElementById('center_text');"
                " return [c ? c.className : 'none', t ? t.innerText : '']; })()"
            )
            if not state or "visible" not in str(state[0]):
                continue  # the Wasm bundle is still loading
            if drawn_at is None:
                drawn_at = time.monotonic()
                print(f"viewer_check: viewer canvas shown after {drawn_at - t_start:.1f} s", flush=True)
            last_png = cdp.screenshot()
            passed, findings, img = analyse(last_png, runs)
            change = None if previous is None else float(np.mean(np.any(img != previous, axis=-1)))
            stable = change is not None and change < 0.002
            previous = img
            print(
                f"viewer_check: {time.monotonic() - t_start:5.1f} s: checks {'pass' if passed else 'fail'}, "
                f"changed pixels {'-' if change is None else f'{100 * change:.2f} %'}",
                flush=True,
            )
            if passed and (stable or args.until == "pass"):
                break
        else:
            passed = False
    except CheckFailed as exc:
        passed = False
        findings.append(f"DevTools: {exc}")
    finally:
        viewer.close()
    if last_png is not None:
        args.out.write_bytes(last_png)
    for line in findings:
        print(f"viewer_check:   {line}", flush=True)
    elapsed = time.monotonic() - t_start
    if not passed:
        what = "no screenshot was taken (the viewer never showed its canvas)" if last_png is None else f"see {args.out}"
        print(f"viewer_check: FAILED after {elapsed:.1f} s: {what}; Chromium's log: {stderr_log}", file=sys.stderr)
        return 1
    if args.copy_to is not None:
        args.copy_to.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(args.out, args.copy_to)
    print(f"viewer_check: passed in {elapsed:.1f} s; screenshot {args.out}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
