"""The offline site (famula_lib/artifact/site.py): built from the committed executed notebooks without executing
them, every expected page exists, every image, script and internal link resolves, MathJax is the local copy, and the
checker finds a broken image, a dead link and a page that loads from the network."""

from __future__ import annotations

import shutil

import pytest

from famula_lib.artifact.site import REPO_ROOT, SiteError, build_site, check_site, expected_pages


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site") / "site"
    return build_site(out)


def test_every_page_image_and_link_resolves(site):
    counts = check_site(site)
    pages = expected_pages()
    assert len(pages) == 3 + len(list((REPO_ROOT / "notebooks" / "executed").glob("[0-9][0-9]_*.ipynb"))) >= 12
    assert counts["images"] >= 15 and counts["links"] >= 50
    nb = (site / "notebooks" / "executed" / "03_q_network.html").read_text()
    assert "_static/mathjax/MathJax.js" in nb and 'class="math' in nb  # equations, typeset by the local MathJax
    assert (site / "_static" / "mathjax" / "MathJax.js").is_file()
    readme = (site / "README.html").read_text()
    assert "paper_results.html" in readme  # the README's link to the report became a page link


def test_the_checker_finds_what_is_broken(site, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(site, broken)
    page = broken / "notebooks" / "executed" / "01_scenario.html"
    text = page.read_text()
    img = next(p for p in (broken / "_images").iterdir() if p.name in text)
    img.unlink()
    page.write_text(text.replace("</body>", '<a href="nowhere.html">x</a><a href="../../README.html#no-such-id">y</a>'
                                             '<script src="https://cdn.example.org/x.js"></script></body>'))
    (broken / "paper_results.html").unlink()
    with pytest.raises(SiteError) as err:
        check_site(broken)
    msg = str(err.value)
    assert "missing page paper_results.html" in msg
    assert f"{img.name} does not resolve" in msg
    assert "link nowhere.html does not resolve" in msg and "no id 'no-such-id'" in msg
    assert "loads https://cdn.example.org/x.js from the network" in msg
