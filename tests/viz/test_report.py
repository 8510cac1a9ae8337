import math

from transpec3d.viz import report


def _context(**changes):
    context = {
        "title": "report <of> & data", "subtitle": "s", "summary": [["scenes", 2]],
        "categories": {"headers": ["top", "scenes"], "rows": [["transparent", 2]]},
        "splits": {"headers": ["split", "scenes"], "rows": [["train", 2]]},
        "figures": [{"src": "img/h.png", "alt": "histogram", "caption": "c"}],
        "colour_note": "turbo", "gallery": [], "methods": [],
    }
    context.update(changes)
    return context


def test_text_is_escaped_and_numbers_formatted():
    page = report.render_report(_context(summary=[["<script>", math.inf], ["nan", math.nan], ["x", 1.23456]]))
    assert page.startswith("<!DOCTYPE html>")
    assert "<script>" not in page and "&lt;script&gt;" in page
    assert "report &lt;of&gt; &amp; data" in page
    assert ">inf<" in page and ">–<" in page and ">1.23<" in page
    assert 'src="img/h.png"' in page


def test_no_results_note_and_method_section():
    assert "No evaluation results yet" in report.render_report(_context())
    method = {"name": "sgbm_half", "note": "missing predictions: bad",
              "tables": [{"title": "By material class", "headers": ["group", "region", "bad-2"],
                          "rows": [["all", "ToM", 12.5]], "caption": "missing predictions: bad"}],
              "figures": [], "error_maps": [{"src": "img/sgbm/e.png", "alt": "error", "caption": "error map"}]}
    page = report.render_report(_context(methods=[method]))
    assert "sgbm_half" in page and ">12.50<" in page and 'src="img/sgbm/e.png"' in page
    assert "No evaluation results yet" not in page
