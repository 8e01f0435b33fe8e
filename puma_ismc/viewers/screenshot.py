"""A PNG of a Meshcat replay (a served URL or a ``replay.html``) from headless Chromium.

``python -m puma_ismc.viewers.screenshot replay.html --out shot.png [--time T]`` loads the page
in Chromium through Playwright (``pip install playwright``; the browser is the system's
``/usr/bin/chromium``, WebGL in software), waits until the viewer has the animation, pauses it at
``T`` s (default: its end), and writes the PNG (colours quantised to a palette when Pillow is
installed, which keeps it small).
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

#: Chromium with WebGL in software (SwiftShader) and no background traffic.
CHROMIUM_ARGS = (
    "--no-sandbox",
    "--enable-unsafe-swiftshader",  # never --disable-software-rasterizer: no WebGL then
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
CHROMIUM = "/usr/bin/chromium"

_LOADED_JS = "() => typeof viewer !== 'undefined' && viewer.animator.actions.length > 0"
_SEEK_JS = """(t) => {
  const a = viewer.animator;
  a.pause();
  a.seek(t === null ? a.duration : Math.min(t, a.duration));
  a.display_progress(t === null ? a.duration : Math.min(t, a.duration));
}"""


def _url(page: str | Path) -> str:
    s = str(page)
    if s.startswith(("http://", "https://", "file://")):
        return s
    return Path(s).resolve().as_uri()


def screenshot(
    page: str | Path,
    out: str | Path,
    *,
    time: float | None = None,
    width: int = 1000,
    height: int = 640,
    colors: int | None = 256,
    browser=None,
    timeout_ms: float = 30_000,
) -> Path:
    """Write a PNG of the replay ``page`` (URL or HTML path) at animation time ``time`` s
    (None: the end) to ``out``; ``colors`` quantises it (None: full colour). ``browser`` reuses
    a Playwright Chromium; else one is launched from :data:`CHROMIUM`. Returns ``out``."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if browser is None:
        from playwright.sync_api import sync_playwright

        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
            try:
                return screenshot(page, out, time=time, width=width, height=height,
                                  colors=colors, browser=b, timeout_ms=timeout_ms)  # fmt: skip
            finally:
                b.close()
    tab = browser.new_page(viewport={"width": width, "height": height})
    try:
        tab.goto(_url(page))
        tab.wait_for_function(_LOADED_JS, timeout=timeout_ms)
        tab.evaluate(_SEEK_JS, time)
        tab.wait_for_timeout(500)  # a few render frames
        png = tab.screenshot()
    finally:
        tab.close()
    if colors:
        try:
            from PIL import Image
        except ImportError:  # pragma: no cover - Pillow comes with matplotlib
            pass
        else:
            img = Image.open(io.BytesIO(png)).convert("RGB").quantize(colors=colors)
            buf = io.BytesIO()
            img.save(buf, format="PNG", optimize=True)
            png = buf.getvalue()
    out.write_bytes(png)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m puma_ismc.viewers.screenshot",
        description="Write a PNG of a Meshcat replay (HTML file or URL) from headless Chromium.",
    )
    ap.add_argument("page", help="replay.html or http://127.0.0.1:PORT/static/")
    ap.add_argument("--out", type=Path, required=True, help="PNG to write")
    ap.add_argument("--time", type=float, default=None, help="animation time, s (default: end)")
    ap.add_argument("--size", default="1000x640", help="viewport WIDTHxHEIGHT in pixels")
    args = ap.parse_args(argv)
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        ap.error(f"--size must be WIDTHxHEIGHT, got {args.size!r}")
    try:
        out = screenshot(args.page, args.out, time=args.time, width=w, height=h)
    except Exception as exc:  # playwright missing, no browser, page never loaded
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
