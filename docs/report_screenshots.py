"""The screenshots of ``leaderboard.html`` in docs/leaderboard.md, taken in headless Chromium.

    python docs/report_screenshots.py BOARD_DIR OUT_DIR [SECTION_ID ...]

writes ``OUT_DIR/top.png`` (the first screen, 1280 x 900) and, for each section id given
(``ranking-section``, ``stats-section``, ``anytime-section``, ``robust-section``,
``s-<scenario id>``), a 1280 x 900 screenshot that starts at that section's heading. It
prints the page's ids and its height. Needs Playwright (the ``test`` extra) and Debian's
``chromium`` (or the path in ``$UA_CHROMIUM``), as the browser test does.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from playwright.sync_api import sync_playwright

VIEWPORT = {"width": 1280, "height": 900}
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run"]


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    board, out, sections = Path(argv[0]), Path(argv[1]), argv[2:]
    executable = os.environ.get("UA_CHROMIUM") or shutil.which("chromium")
    if executable is None:
        print("no chromium: apt-get install -y chromium", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.goto((board / "leaderboard.html").resolve().as_uri())
            page.wait_for_load_state("load")
            page.screenshot(path=str(out / "top.png"))
            print("ids:", " ".join(page.eval_on_selector_all("[id]", "es => es.map(e => e.id)")))
            for section in sections:
                if not page.evaluate("id => !!document.getElementById(id)", section):
                    print(f"no section {section!r} on the page", file=sys.stderr)
                    return 2
                page.evaluate("id => document.getElementById(id).scrollIntoView()", section)
                page.screenshot(path=str(out / f"{section}.png"))
            print("height:", page.evaluate("document.body.scrollHeight"), "px")
        finally:
            browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
