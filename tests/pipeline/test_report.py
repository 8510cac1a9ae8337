import html.parser
import shutil
import subprocess
from pathlib import Path

import pytest

from transpec3d.cli import main
from transpec3d.dataset.randomdot import write_random_dot_dataset
from transpec3d.pipeline.evaluate import evaluate_dataset
from transpec3d.pipeline.report import build_report

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)


class _Sources(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.sources, self.links = [], []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.sources.append(attrs["src"])
        if tag in ("a", "link") and "href" in attrs:
            self.links.append(attrs["href"])


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds")
    write_random_dot_dataset(root, n_scenes=3, size=(168, 130), lightings=2, seed=4)
    evaluate_dataset(root, method="sgbm")
    evaluate_dataset(root, method="bm", resolution="half")
    summary = build_report(root)
    return root, summary


def test_every_referenced_image_exists(report):
    root, summary = report
    page = Path(summary["page"])
    assert page == root / "report" / "index.html"
    parser = _Sources()
    parser.feed(page.read_text(encoding="utf-8"))
    assert len(parser.sources) >= 3 * 3 + 2  # gallery + statistics figures at least
    for src in parser.sources + parser.links:
        assert not src.startswith(("/", "http:", "https:", "file:")), src  # relative: opens from disk
        assert (page.parent / src).is_file(), src
    assert sorted({str(page.parent / s) for s in parser.sources}) == summary["images"]
    assert summary["n_methods"] == 2 and summary["n_scenes"] == 3


def test_page_shows_tables_with_policy_and_classes(report):
    text = Path(report[1]["page"]).read_text(encoding="utf-8")
    for expected in ("Data-set statistics", "Splits", "Gallery", "sgbm_full", "bm_half", "ToM", "other",
                     "missing predictions: bad", "By material class, pooled over pixels", "turbo", "inferno"):
        assert expected in text, expected


def test_report_without_results_and_cli(tmp_path, capsys):
    root = tmp_path / "ds"
    write_random_dot_dataset(root, n_scenes=1, size=(84, 65), seed=5)
    assert main(["report", str(root), "-o", str(tmp_path / "r")]) == 0
    assert "index.html" in capsys.readouterr().out
    assert "No evaluation results yet" in (tmp_path / "r" / "index.html").read_text(encoding="utf-8")
    assert main(["report", str(tmp_path / "nothing")]) == 2


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
def test_page_renders_in_headless_chromium(report, tmp_path):
    page = Path(report[1]["page"])
    shot = tmp_path / "report.png"
    command = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,2000"]
    result = subprocess.run(command + [f"--screenshot={shot}", page.as_uri()], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert shot.is_file() and shot.stat().st_size > 20_000
    # With logging on, Chromium prints every console message (script errors...) as "CONSOLE".
    dom = subprocess.run(command + ["--enable-logging=stderr", "--v=0", "--dump-dom", page.as_uri()],
                         capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0 and "transpec3d data set report" in dom.stdout and "By material class" in dom.stdout
    assert ":CONSOLE" not in dom.stderr, dom.stderr[-2000:]
