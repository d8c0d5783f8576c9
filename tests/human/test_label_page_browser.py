"""The labelling page in real headless Chromium (Debian's chromium + chromium-driver, installed
by `make test`): a worker clicks and types through a round; the CSV it wrote imports cleanly."""

from __future__ import annotations

import shutil
import threading
from pathlib import Path

import pandas as pd
import pytest

from prefpipe.human.hits import clip_filename, write_hit_input_csv
from prefpipe.human.label_server import make_server
from prefpipe.human.mturk import import_answers
from prefpipe.human.published import Published, hit_input_name, read_published

webdriver = pytest.importorskip("selenium.webdriver")
pytestmark = pytest.mark.skipif(
    not (shutil.which("chromium") and shutil.which("chromedriver")),
    reason="needs Debian's chromium and chromium-driver (make system-deps)",
)

TASK = "lunar"


def publish(queries: pd.DataFrame, rnd: int, folder: Path) -> Published:
    """What export_hits publishes for round ``rnd``, read back as the import reads it."""
    hits = folder / "hits"
    write_hit_input_csv(queries, "https://example.com/clips", TASK, rnd, hits / hit_input_name(rnd))
    return read_published(hits)


def _browser():
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = shutil.which("chromium")
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-quic",
    ):
        opts.add_argument(flag)
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)


def test_click_through_a_round_and_import_the_csv(tmp_path: Path) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    queries = pd.DataFrame(
        {
            "query_id": [0, 1, 2, 3],
            "round": [0, 0, 0, 1],
            "episode_a": 0,
            "start_a": 0,
            "episode_b": 1,
            "start_b": 0,
        }
    )
    clips = tmp_path / "clips"
    clips.mkdir()
    for q in range(4):
        for side in ("a", "b"):
            (clips / clip_filename(TASK, q, side)).write_bytes(b"\x00\x00\x00\x18ftypmp42")
    out = tmp_path / "answers.csv"
    server = make_server(TASK, 0, queries, clips, out, port=0, quiet=True)
    thread = threading.Thread(target=server.serve_forever, args=(0.05,), daemon=True)
    thread.start()
    driver = _browser()
    driver.implicitly_wait(20)  # the next page's elements, on a loaded machine
    try:
        from selenium.common.exceptions import WebDriverException
        from selenium.webdriver.support.ui import WebDriverWait

        def after_reload(action) -> None:
            old = driver.find_element(By.TAG_NAME, "html")
            action()

            def gone(_driver) -> bool:
                # Selenium's staleness_of catches only StaleElementReferenceException; while the
                # page navigates, Chromium can instead answer "Node with given id does not belong
                # to the document" (a plain WebDriverException, seen in CI). Both mean the old
                # page is gone.
                try:
                    old.is_enabled()
                except WebDriverException:
                    return True
                return False

            WebDriverWait(driver, 20).until(gone)

        driver.get(server.url)
        name = driver.find_element(By.ID, "worker")
        name.send_keys("<b>Ada</b>")  # shown escaped, never as markup
        after_reload(driver.find_element(By.ID, "btn-continue").click)
        after_reload(driver.find_element(By.ID, "btn-left").click)
        after_reload(driver.find_element(By.ID, "btn-cant-tell").click)
        body = driver.find_element(By.TAG_NAME, "body")
        after_reload(lambda: body.send_keys(Keys.ARROW_RIGHT))  # the keyboard shortcut
        done = driver.find_element(By.ID, "done").text
        assert "All queries of this round are answered" in done
        assert "<b>Ada</b>" in driver.find_element(By.TAG_NAME, "body").text
        assert not driver.find_elements(By.CSS_SELECTOR, "p b") or all(
            e.text != "Ada" for e in driver.find_elements(By.CSS_SELECTOR, "p b")
        )
    finally:
        driver.quit()
        server.shutdown()
        server.server_close()
        thread.join(5)
    res = import_answers([out], queries, TASK, published=publish(queries, 0, tmp_path))
    assert len(res.rejects) == 0
    got = res.answers.set_index("query_id")["choice"].to_dict()
    assert got == {0: "left", 1: "cant_tell", 2: "right"}
    assert set(res.answers["WorkerId"]) == {"<b>Ada</b>"}
