"""A team in real browser tabs: one server with a page per annotator, two viewers sharing one project, and
an adjudication page adopting an annotator's labels into the consensus."""

from __future__ import annotations

import json
import re
import subprocess
import time

import pytest

from annotators.human.sqlite_file import history, saved_frames
from dante import load_dataset

from browser_support import browser, needs_browser, open_page, panel_tab, running, wait_for
from conftest import script
from helpers import found

pytestmark = [pytest.mark.browser, needs_browser]
SCENE = "synthetic:people=12,frames=20,seed=1"


def accept(page):
    panel_tab(page, "Review")
    page.get_by_role("button", name="Accept suggestion", exact=True).click()


def reviewed_shown(page):
    return page.get_by_text(re.compile(r"people · reviewed")).count() > 0


def test_one_server_serves_each_annotator_their_own_page_and_labels(tmp_path):
    """`--annotators ann,bob` on an independent project: two addresses and tokens; each page saves to its
    annotator's labels and never shows the other's; the Team tab names the assigned frames."""
    project = tmp_path / "team.sqlite"
    with running("--dataset", SCENE, "--annotations", str(project), "--mode", "independent", "--annotators",
                 "ann,bob", "--assign", "ann=1-12", "--assign", "bob=9-20", pages=2) as viewer:
        assert len(set(viewer.urls)) == 2
        assert len({found(r"token=(\S+)", u) for u in viewer.urls}) == 2
        assert "ann's page" in viewer.output and "bob's page" in viewer.output
        with browser() as context:
            ann, bob = (open_page(context, url) for url in viewer.urls)
            panel_tab(ann, "Team")
            ann.get_by_text("your frames: 1–12").wait_for(timeout=5000)
            accept(ann)
            wait_for(lambda: saved_frames(project, "ann"))
            time.sleep(1.5)  # more than the page's poll
            assert not reviewed_shown(bob) and saved_frames(project, "bob") == {}
            panel_tab(bob, "Team")
            bob.get_by_text("your frames: 9–20").wait_for(timeout=5000)
            bob.get_by_role("button", name="Next unreviewed of my frames").click()
            bob.get_by_text(re.compile(r"Frame 9 / 20")).wait_for(timeout=5000)
    assert {a["by"] for a in history(project)} == {"ann"}


def test_two_viewers_of_one_project_see_each_others_actions(tmp_path):
    """Two processes on one shared project: an accept in one page shows as reviewed in the other (it polls
    the project every half second; how soon is measured by benchmarks/, not here)."""
    project = tmp_path / "shared.sqlite"
    with running("--dataset", SCENE, "--annotations", str(project), "--user", "ann") as first, \
            running("--dataset", SCENE, "--annotations", str(project), "--user", "bob") as second:
        with browser() as context:
            a, b = open_page(context, first.url), open_page(context, second.url)
            assert not reviewed_shown(b)
            accept(a)
            wait_for(lambda: saved_frames(project))
            wait_for(lambda: reviewed_shown(b), timeout=15.0, every=0.05)


def test_adjudication_adopts_an_annotators_labels_and_exports_the_consensus(tmp_path):
    """On frames two annotators labelled differently, the adjudication page's key 1 adopts the first one's
    labels into the consensus, which `dante export --label-set consensus` writes."""
    from annotators.human.labels import ProjectLabels

    scene = load_dataset(SCENE)
    project = tmp_path / "team.sqlite"
    f = scene.frames[0]
    ann = ProjectLabels(project, scene, user="ann", mode="independent")
    ann.set(f, tuple((p,) for p in f.ids))
    ProjectLabels(project, scene, user="bob").set(f, f.truth)
    with running("--dataset", SCENE, "--annotations", str(project), "--adjudicate", "--user", "carol") as viewer:
        wait_for(lambda: "the consensus" in viewer.output)  # the line after the address
        with browser() as context:
            page = open_page(context, viewer.url)
            panel_tab(page, "Team")
            page.get_by_text(re.compile(r"1 frames differ, 1 not yet settled")).wait_for(timeout=10000)
            page.get_by_role("button", name="Adopt ann's labels").click()
            consensus = wait_for(lambda: saved_frames(project, "consensus").get(f.key))
    assert sorted(map(tuple, consensus["groups"])) == sorted((p,) for p in f.ids) and consensus["by"] == "carol"
    out = tmp_path / "consensus.json"
    run = subprocess.run([script("dante"), "export", "--dataset", SCENE, "--annotations", str(project), "--label-set",
                          "consensus", "--format", "json", "--out", str(out), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert json.loads(out.read_text())["frames"][0]["groups"] == [[p] for p in f.ids]


SCRIPTED_NAMES = ('<iframe srcdoc="<script>parent.__pwned=1</script>"></iframe>',
                  '<img src="http://127.0.0.1:9/x.png" onerror="window.__pwned=2">',
                  'https://evil.example/next')  # Markdown would make a link of it


def as_shown(text: str) -> re.Pattern:
    """The text as the page shows it, which may hold invisible word joiners where a link would be found
    (app/logic/text.py)."""
    return re.compile("^" + "\u2060?".join(map(re.escape, text)) + "$")


def test_annotator_names_that_are_markup_are_shown_as_text_and_run_nothing(tmp_path):
    """Annotators named with HTML (a scripted iframe, an image with a remote address) or a URL are adjudicated
    and coloured by: their names show as written, no element or link is made of them, no request leaves for
    another address."""
    from annotators.human.labels import ProjectLabels

    scene = load_dataset(SCENE)
    project = tmp_path / "team.sqlite"
    f = scene.frames[0]
    ProjectLabels(project, scene, user=SCRIPTED_NAMES[0], mode="independent").set(f, tuple((p,) for p in f.ids))
    ProjectLabels(project, scene, user=SCRIPTED_NAMES[1]).set(f, f.truth)
    ProjectLabels(project, scene, user=SCRIPTED_NAMES[2]).set(f, f.truth)
    with running("--dataset", SCENE, "--annotations", str(project), "--adjudicate", "--user", "carol") as viewer:
        wait_for(lambda: "the consensus" in viewer.output)
        with browser() as context:
            requests: list[str] = []
            context.on("request", lambda r: requests.append(r.url))
            page = open_page(context, viewer.url)
            panel_tab(page, "Team")
            page.get_by_text(re.compile(r"1 frames differ")).wait_for(timeout=10000)
            for name in SCRIPTED_NAMES:
                panel_tab(page, "Layers")
                page.get_by_label("Colour by").first.click()
                page.get_by_role("option", name=name, exact=True).click()
                panel_tab(page, "Review")
                page.get_by_text(as_shown(f"{name} vs the labels")).wait_for(timeout=10000)
            panel_tab(page, "Team")
            assert page.get_by_text(SCRIPTED_NAMES[0], exact=False).count() > 0  # shown as written
            injected = page.evaluate("""() => ({pwned: window.__pwned ?? null,
                iframes: document.querySelectorAll('iframe').length,
                images: [...document.querySelectorAll('img')].filter(i => i.src.includes(':9/')).length,
                links: [...document.querySelectorAll('a')].filter(a => a.href.includes('evil.example')).length})""")
    assert injected == {"pwned": None, "iframes": 0, "images": 0, "links": 0}
    origin = viewer.url.split("/?")[0]
    assert [u for u in requests if not u.startswith((origin, f"blob:{origin}", "data:"))] == []
